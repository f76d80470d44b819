"""Bench entry of the whole per-frame detection (seed 3.3-3.4): RGB-D in, frames out."""

from __future__ import annotations

from harness import Case, entry


@entry("detection_per_frame_640x480")
def _detection() -> Case:
    """The default scene's Kinect frame (projector blanked) and a calibration of the rig:
    detect() on the C++ kernels against detect() on their numpy twins."""
    from camproj.app.setup import calibrate_sim
    from camproj.perception.detect import detect, reference_kernels
    from camproj.perception.live import capture_blanked
    from camproj.scenes import default_scene_path
    from camproj.sim.rig import SimRig
    from camproj.sim.scene import load_scene, parse_scene

    with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
        cal = calibrate_sim(rig, views=8)
    with SimRig(load_scene(default_scene_path())) as rig:
        frame = capture_blanked(rig)
    ref = reference_kernels()
    n = len(detect(frame, cal).objects)
    return Case(
        cpp=lambda: detect(frame, cal),
        reference=lambda: detect(frame, cal, kernels=ref),
        peer=None,
        note=f"default scene, {n} objects; the reference runs detect() on the numpy twins",
    )
