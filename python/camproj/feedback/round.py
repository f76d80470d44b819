"""One round of feedback (seed Sec. 3.4): detect, keep the numbers, design, project.

``camproj select`` repeats it while it waits for the person's answer, so the numbers
follow the scene (:mod:`camproj.feedback.tracking`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from camproj.calib.calibration import Calibration
from camproj.feedback.bitmap import design_limits, render_bitmap
from camproj.feedback.design import PatternSpec, TableCoords, design
from camproj.feedback.tracking import NumberKeeper
from camproj.frames import inv_T
from camproj.perception.detect import Detection, DetectionParams
from camproj.perception.live import detect_live
from camproj.rig.protocols import RGBDFrame, Rig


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
    rig: Rig, cal: Calibration, keeper: NumberKeeper, params: DetectionParams | None = None,
    force_kind: str | None = None,
) -> Shown:  # fmt: skip
    """Detect (projector blanked), keep numbers, design the patterns and show them."""
    frame, det = detect_live(rig, cal, params)
    det.objects = keeper.assign(det.objects, frame.rgb, det.labels)
    plane = TableCoords(inv_T(cal.T_w_table))
    limits = design_limits(cal, frame.depth_m)
    patterns = design(det.objects, plane, limits, force_kind=force_kind)
    bitmap, px = render_bitmap(patterns, cal)
    rig.projector.show(bitmap)
    return Shown(frame, det, patterns, bitmap, px)
