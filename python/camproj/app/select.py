"""``camproj select``: detect, number, project, and ask which object to grasp.

While it waits for the answer it re-detects every ``redetect_s`` seconds, so numbers and
patterns follow the scene (:mod:`camproj.feedback.tracking`). Detection captures with
the projector blanked for that one frame, so the patterns never look like objects.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from camproj.app.detect import record_detection, save_detection
from camproj.app.recording import Recording
from camproj.calib.calibration import Calibration
from camproj.feedback.choice import PENDING, ChoiceSource
from camproj.feedback.round import Shown, feedback_round
from camproj.feedback.tracking import NumberKeeper
from camproj.frames import transform_points
from camproj.rig.protocols import Rig
from camproj.rig.truth import Truth
from camproj.sim.rig import SimRig
from camproj.sim.scene import Scene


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


def ask(
    rig: Rig, cal: Calibration, source: ChoiceSource, *, redetect_s: float = 2.0,
    timeout_s: float | None = None, on_round: Callable[[Shown], None] | None = None,
) -> tuple[Shown, int | None]:  # fmt: skip
    """Show the numbers and wait for the answer, re-detecting every ``redetect_s``;
    the last round shown and the choice (None: nothing selected). ``on_round`` sees each
    round shown (the recorder's hook; nothing reads it back)."""
    keeper = NumberKeeper()
    t0 = time.monotonic()
    shown = feedback_round(rig, cal, keeper)
    if on_round is not None:
        on_round(shown)
    answer = source.poll(shown.numbers, redetect_s)
    while answer == PENDING:
        if timeout_s is not None and time.monotonic() - t0 > timeout_s:
            return shown, None
        shown = feedback_round(rig, cal, keeper)
        if on_round is not None:
            on_round(shown)
        answer = source.poll(shown.numbers, redetect_s)
    return shown, answer


def write_outputs(
    out: Path, name: str, rig: Rig, truth: Truth, shown: Shown, selected: int | None,
    sensors: str | None = None,
) -> None:  # fmt: skip
    """``detections.json``, ``truth.json``, ``pattern.json``, ``projector.png`` and
    ``scene_with_patterns.png`` (the Kinect view with the patterns lit)."""
    out.mkdir(parents=True, exist_ok=True)
    save_detection(out, name, truth, shown.frame, shown.detection, sensors=sensors)
    (out / "pattern.json").write_text(
        json.dumps(pattern_dict(shown, truth.T_table_w(), selected), indent=1) + "\n"
    )
    cv2.imwrite(str(out / "projector.png"), shown.bitmap)
    rig.projector.show(shown.bitmap)
    lit = rig.kinect.capture().rgb
    cv2.imwrite(str(out / "scene_with_patterns.png"), cv2.cvtColor(lit, cv2.COLOR_RGB2BGR))


def record_shown(rec: Recording, cal: Calibration, shown: Shown) -> None:
    """One moment of a recording: the round's frame and objects, its patterns on the
    table and the projector's bitmap."""
    record_detection(rec, shown.frame, shown.detection, cal.T_w_table)
    rec.patterns(shown, cal.T_w_p, cal.projector)


def run_select(
    scene: Scene, cal: Calibration, out: Path, source: ChoiceSource, *,
    redetect_s: float = 2.0, timeout_s: float | None = None, sensors: str | None = None,
    rerun: str | None = None,
) -> int | None:  # fmt: skip
    """Open the scene's rig (sensor mode ``sensors``, None: the scene's), ask, write the
    outputs (and with ``rerun``, a recording of each round shown: FILE.rrd); returns the
    choice."""
    with Recording(rerun, "select") as rec, SimRig(scene, sensors=sensors) as rig:
        shown, answer = ask(rig, cal, source, redetect_s=redetect_s, timeout_s=timeout_s,
                            on_round=lambda s: record_shown(rec, cal, s))  # fmt: skip
        write_outputs(out, scene.name, rig, rig.truth, shown, answer, sensors=rig.sensors)
    return answer
