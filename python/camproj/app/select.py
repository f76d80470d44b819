"""``camproj select``: detect, number, project, and ask which object to grasp.

While it waits for the answer it re-detects every ``redetect_s`` seconds, so numbers and
patterns follow the scene (:mod:`camproj.feedback.tracking`). Detection captures with
the projector blanked for that one frame, so the patterns never look like objects.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from camproj.calib.calibration import Calibration
from camproj.feedback.bitmap import design_limits, render_bitmap
from camproj.feedback.choice import PENDING, ChoiceSource
from camproj.feedback.design import PatternSpec, TablePlane, design
from camproj.feedback.tracking import NumberKeeper
from camproj.frames import inv_T, transform_points
from camproj.perception.detect import Detection, DetectionParams
from camproj.perception.pipeline import detect_on_rig, save_detection
from camproj.rig.interfaces import RGBDFrame
from camproj.sim.rig import SimRig
from camproj.sim.scene import Scene


@dataclass
class Shown:
    """One round of feedback: the detection, its numbered patterns and the bitmap."""

    frame: RGBDFrame
    detection: Detection
    patterns: list[PatternSpec]
    bitmap: np.ndarray
    segments_px: dict

    @property
    def numbers(self) -> list[int]:
        return [p.number for p in self.patterns if p.shown]


def feedback_round(
    rig: SimRig, cal: Calibration, keeper: NumberKeeper, params: DetectionParams | None = None,
    force_kind: str | None = None,
) -> Shown:  # fmt: skip
    """Detect (projector blanked), keep numbers, design the patterns and show them."""
    frame, det = detect_on_rig(rig, cal, params)
    det.objects = keeper.assign(det.objects, frame.rgb, det.labels)
    plane = TablePlane(inv_T(cal.T_w_table))
    limits = design_limits(cal, frame.depth_m)
    patterns = design(det.objects, plane, limits, force_kind=force_kind)
    bitmap, px = render_bitmap(patterns, cal)
    rig.projector.show(bitmap)
    return Shown(frame, det, patterns, bitmap, px)


def pattern_dict(shown: Shown, T_table_w: np.ndarray, selected: int | None) -> dict:
    objects = []
    for p in shown.patterns:
        segs_t = transform_points(T_table_w, p.segments_w.reshape(-1, 3)).reshape(-1, 2, 3)
        px = shown.segments_px.get(p.number)
        objects.append(
            {
                "number": p.number,
                "kind": p.kind,
                "shown": p.shown,
                "stroke_m": round(p.stroke_m, 4),
                "segments_table": np.round(segs_t, 5).tolist(),
                "segments_camera": np.round(p.segments_w, 5).tolist(),
                "segments_projector_px": [] if px is None else np.round(px, 2).tolist(),
                "adjustment": p.adjustment,
            }
        )
    return {"objects": objects, "selected": selected}


def run_select(
    scene: Scene,
    cal: Calibration,
    out: Path,
    source: ChoiceSource,
    *,
    redetect_s: float = 2.0,
    timeout_s: float | None = None,
    then: object = None,
) -> int | None:
    """Show the numbers, wait for the answer, write the outputs; returns the choice.
    ``then(rig, shown, answer)``, if given, runs next on the same rig (the grasp)."""
    keeper = NumberKeeper()
    t0 = time.monotonic()
    with SimRig(scene) as rig:
        shown = feedback_round(rig, cal, keeper)
        answer = source.poll(shown.numbers, redetect_s)
        while answer == PENDING:
            if timeout_s is not None and time.monotonic() - t0 > timeout_s:
                answer = None
                break
            shown = feedback_round(rig, cal, keeper)
            answer = source.poll(shown.numbers, redetect_s)
        write_outputs(out, scene, rig, shown, answer)
        if then is not None:
            then(rig, shown, answer)
    return answer


def write_outputs(out: Path, scene: Scene, rig: SimRig, shown: Shown, selected: int | None) -> None:
    """``detections.json``, ``truth.json``, ``pattern.json``, ``projector.png`` and
    ``scene_with_patterns.png`` (the Kinect view with the patterns lit)."""
    out.mkdir(parents=True, exist_ok=True)
    save_detection(out, scene, rig, shown.frame, shown.detection)
    T_table_w = rig.world.rig.kinect.T_table_view
    (out / "pattern.json").write_text(
        json.dumps(pattern_dict(shown, T_table_w, selected), indent=1) + "\n"
    )
    cv2.imwrite(str(out / "projector.png"), shown.bitmap)
    rig.projector.show(shown.bitmap)
    lit = rig.kinect.capture().rgb
    cv2.imwrite(str(out / "scene_with_patterns.png"), cv2.cvtColor(lit, cv2.COLOR_RGB2BGR))
