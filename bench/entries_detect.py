"""Bench entry of the whole per-frame detection (seed 3.3-3.4): RGB-D in, frames out.

The peer is the whole Open3D pipeline of ``camproj.perception.baselines.detect_open3d``
(crop, voxel grid, ``segment_plane``, ``cluster_dbscan``, oriented boxes) on the same frame
and table plane, when the ``[baselines]`` extra is installed. Beside the times, the note
gives each pipeline's accuracy on this frame, graded against the simulator's truth by the
studies' own scoring (``camproj.trials.detection_study.arm_scores``, every detection taken
as shown): objects detected under the strict and the lenient criterion, false positives.
"""

from __future__ import annotations

from harness import Case, entry


def _accuracy(det, name: str, T_table_w, truth: dict) -> str:
    from camproj.perception.figures import detections_dict
    from camproj.trials.detection_study import arm_scores, mark_shown

    dets = detections_dict(det, name, T_table_w=T_table_w)
    dets = mark_shown(dets, [o.number for o in det.objects])
    s = arm_scores(dets, truth)
    n = len(truth["objects"])
    return (
        f"{s['detected_strict']}/{n} strict, {s['detected']}/{n} lenient, {s['false_positives']} FP"
    )


@entry("detection_per_frame_640x480")
def _detection() -> Case:
    """The default scene's Kinect frame (projector blanked) and a calibration of the rig:
    detect() on the C++ kernels against detect() on their numpy twins and against the
    Open3D pipeline."""
    from camproj.app.setup import calibrate_sim
    from camproj.eval.detection import truth_dict
    from camproj.perception.baselines import detect_open3d, open3d_available
    from camproj.perception.detect import TablePlane, detect, reference_kernels
    from camproj.perception.live import capture_blanked
    from camproj.scenes import default_scene_path
    from camproj.sim.rig import SimRig
    from camproj.sim.scene import load_scene, parse_scene

    with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
        cal = calibrate_sim(rig, views=8)
    scene = load_scene(default_scene_path())
    with SimRig(scene) as rig:
        frame = capture_blanked(rig)
        truth, T_table_w = truth_dict(rig.truth), rig.truth.T_table_w()
    ref = reference_kernels()
    table = TablePlane.from_calibration(cal)
    ours = detect(frame, cal)
    acc = _accuracy(ours, scene.name, T_table_w, truth)
    note = f"default scene, {len(truth['objects'])} objects; ours {acc}"
    peers = {}
    if open3d_available():
        peers["open3d"] = lambda: detect_open3d(frame, table)
        o3d = detect_open3d(frame, table)
        note += f"; open3d pipeline {_accuracy(o3d, scene.name, T_table_w, truth)}"
    else:
        note += "; open3d absent (pip install camproj[baselines])"
    return Case(
        cpp=lambda: detect(frame, cal),
        reference=lambda: detect(frame, cal, kernels=ref),
        peer=None,
        peers=peers,
        note=note + "; the reference runs detect() on the numpy twins",
        input_bytes=frame.rgb.nbytes + frame.depth_m.nbytes,
    )
