"""``camproj detect`` on a simulated scene, and the files a detection leaves.

The system sees the Kinect frame and the calibration only. The ``*_table`` fields of
``detections.json`` and the whole of ``truth.json`` come from the simulator's truth,
for evaluators (:mod:`camproj.eval.detection`).
"""

from __future__ import annotations

import json
from pathlib import Path

from camproj.app.recording import Recording
from camproj.calib.calibration import Calibration
from camproj.eval.detection import truth_dict
from camproj.perception.detect import Detection
from camproj.perception.figures import detections_dict, write_figures
from camproj.perception.live import capture_blanked, detect_live
from camproj.perception.support import SupportParams, detect_depth_only
from camproj.recorded.io import as_recorded, write_frame
from camproj.rig.protocols import RGBDFrame
from camproj.rig.truth import Truth
from camproj.sim.rig import SimRig
from camproj.sim.scene import Scene


def save_detection(
    out: Path,
    name: str,
    truth: Truth,
    frame: RGBDFrame,
    det: Detection,
    figures: bool = True,
    sensors: str | None = None,
) -> tuple[dict, dict]:
    """Write ``detections.json`` (with the rig's sensor mode ``sensors``), ``truth.json``
    and (optionally) the Fig. 3 pictures."""
    out.mkdir(parents=True, exist_ok=True)
    dets = {**detections_dict(det, name, T_table_w=truth.T_table_w()), "sensors": sensors}
    truth_json = truth_dict(truth)
    (out / "detections.json").write_text(json.dumps(dets, indent=1) + "\n")
    (out / "truth.json").write_text(json.dumps(truth_json, indent=1) + "\n")
    if figures:
        write_figures(det, frame.rgb, frame.intrinsics, out)
    return dets, truth_json


def record_detection(rec: Recording, frame: RGBDFrame, det: Detection, T_w_table: object) -> None:
    """One moment of a recording: the Kinect frame, the table plane and the objects."""
    rec.tick()
    rec.kinect(frame)
    rec.table(T_w_table)
    rec.detections(det)


def detect_scene(
    scene: Scene, cal: Calibration | None, out: Path, sp: SupportParams | None = None,
    record: str | None = None, sensors: str | None = None, rerun: str | None = None,
) -> tuple[Detection, dict]:  # fmt: skip
    """``camproj detect --scene``: open the scene's rig, detect with the calibration (or,
    with ``sp``, by the depth-only path of recorded data on the frame taken as recorded),
    save; ``record``: also write the frame as a recorded-frame directory; ``sensors``:
    the sensor mode (None: the scene's); ``rerun``: a FILE.rrd to record into
    (:mod:`camproj.app.recording`)."""
    with Recording(rerun, "detect") as rec, SimRig(scene, sensors=sensors) as rig:
        if sp is not None:
            frame = as_recorded(capture_blanked(rig))
            det, support = detect_depth_only(frame, sp=sp)
            T_w_table = support.table.T_w_table
        else:
            frame, det = detect_live(rig, cal)
            T_w_table = cal.T_w_table
        dets, _ = save_detection(out, scene.name, rig.truth, frame, det, sensors=rig.sensors)
        record_detection(rec, frame, det, T_w_table)
    if record:
        write_frame(record, 0, frame)
    return det, dets
