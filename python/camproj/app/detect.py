"""Run detection on a simulated scene: calibrate (or load), capture blanked, detect, save.

Used by ``camproj detect`` and the studies. The pipeline sees the Kinect frame and the
calibration only; the ``*_table`` fields and ``truth.json`` come from the rig's mounting
pose and the simulator, for evaluators.
"""

from __future__ import annotations

import json
from pathlib import Path

from camproj.calib.calibration import Calibration
from camproj.perception.detect import Detection, DetectionParams, detect
from camproj.perception.figures import detections_dict, write_figures
from camproj.rig.interfaces import RGBDFrame
from camproj.sim.rig import SimRig
from camproj.sim.scene import Scene
from camproj.sim.truth import truth_dict


def empty_like(scene: Scene) -> Scene:
    """The same rig (device and lighting overrides) with nothing on the table."""
    return Scene(name=f"{scene.name}-empty", seed=scene.seed, objects=(), rig=dict(scene.rig))


def calibrate_rig_for(scene: Scene) -> Calibration:
    """Calibrate the scene's rig on an empty table (a setup step, as in the seed's 3.1)."""
    from camproj.calib.procedure import calibrate

    with SimRig(empty_like(scene)) as rig:
        return calibrate(rig, seed=scene.seed)


def capture_blanked(rig: SimRig) -> RGBDFrame:
    """A Kinect frame with the projector blanked: the system's own patterns never enter
    detection (the alternative, masking what it projects, is not needed here)."""
    shown = rig.projector.bitmap.copy()
    rig.projector.blank()
    try:
        return rig.kinect.capture()
    finally:
        rig.projector.show(shown)


def detect_on_rig(
    rig: SimRig, cal: Calibration, params: DetectionParams | None = None
) -> tuple[RGBDFrame, Detection]:
    frame = capture_blanked(rig)
    return frame, detect(frame, cal, params)


def save_detection(
    out: Path, scene: Scene, rig: SimRig, frame: RGBDFrame, det: Detection, figures: bool = True
) -> tuple[dict, dict]:
    """Write ``detections.json``, ``truth.json`` and (optionally) the Fig. 3 pictures."""
    out.mkdir(parents=True, exist_ok=True)
    dets = detections_dict(det, scene.name, T_table_w=rig.world.rig.kinect.T_table_view)
    truth = truth_dict(rig.truth)
    (out / "detections.json").write_text(json.dumps(dets, indent=1) + "\n")
    (out / "truth.json").write_text(json.dumps(truth, indent=1) + "\n")
    if figures:
        write_figures(det, frame.rgb, frame.intrinsics, out)
    return dets, truth
