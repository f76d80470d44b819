"""The defect study: detection on clean vs defective depth over generated scenes.

Each scene (``camproj scene``'s generator, multi-object, alternately with and without an
occluding pair) is captured once on the simulated rig with the projector blanked and
taken as recorded (whole millimetres). Three arms see the same frame, all through the
depth-only path (:func:`camproj.perception.support.detect_depth_only`, no calibration):

- ``clean``: the Kinect model's frame as it is;
- ``defects``: the same frame through :class:`camproj.sim.defects.RealDefects`, seeded
  by the scene's seed;
- ``defects, no flying-pixel filter``: the defective frame with the filter off
  (``min_support = 0``), to show what the filter buys.

Every arm is scored by the Sec. 5.2 criterion (:func:`camproj.eval.detection.score_scene`,
truth read by the evaluator alone). Writes ``results.jsonl`` (one row per scene and
arm), ``summary.json``, ``summary.md`` and ``defects.png`` (the first scene's overlays,
clean and defective, with the defective depth).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from camproj.app.rigs import open_sim_rig
from camproj.eval.detection import score_scene, truth_dict
from camproj.perception.figures import detections_dict, overlay
from camproj.perception.live import capture_blanked
from camproj.perception.support import SupportParams, detect_depth_only
from camproj.recorded.io import as_recorded
from camproj.sim.defects import RealDefects
from camproj.sim.generator import generate_scene
from camproj.sim.rig import SimRig

ARMS = ("clean", "defects", "defects, no flying-pixel filter")


def run_defect_study(
    out: Path, n_scenes: int = 20, seed: int = 0, sensors: str | None = None
) -> str:
    """Run the study into ``out`` on the rig in sensor mode ``sensors`` (None: the
    scenes', by default realistic); returns ``summary.md``."""
    out.mkdir(parents=True, exist_ok=True)
    sp = SupportParams()
    arms = {ARMS[0]: sp, ARMS[1]: sp, ARMS[2]: replace(sp, min_support=0)}
    defects = RealDefects()
    rows = []
    t0 = time.perf_counter()
    rig: SimRig | None = None
    with (out / "results.jsonl").open("w") as results:
        try:
            for i in range(n_scenes):
                scene = generate_scene(seed * 100 + 2000 + i, kind="multi", occlusion=i % 2 == 1)
                if rig is None:
                    rig = open_sim_rig(scene, sensors=sensors)
                else:
                    rig.replace_scene(scene)
                clean = as_recorded(capture_blanked(rig))
                bad = defects.apply(clean, np.random.default_rng([int(scene.seed), 7]))
                truth = truth_dict(rig.truth)
                T_table_w = rig.truth.T_table_w()
                views = []
                for arm, params in arms.items():
                    frame = clean if arm == ARMS[0] else bad
                    det, _ = detect_depth_only(frame, sp=params)
                    dets = detections_dict(det, scene.name, T_table_w=T_table_w)
                    score = score_scene(dets, truth)
                    errs = [o.position_error_m for o in score.objects if o.detected]
                    row = {
                        "scene": scene.name, "arm": arm, "n_objects": len(scene.objects),
                        "n_detections": len(det.objects), "detected": score.detected,
                        "false_positives": len(score.false_positives), "success": score.success,
                        "position_error_m": errs,
                        "truncated": sum(o.truncated for o in det.objects),
                    }  # fmt: skip
                    row["sensors"] = rig.sensors
                    rows.append(row)
                    results.write(json.dumps(row) + "\n")
                    views.append(overlay(det, frame.rgb, frame.intrinsics))
                if i == 0:
                    _figure(out / "defects.png", views, bad.depth_m)
                if sys.stdout.isatty():  # a progress line on a terminal only
                    print(f"\r[{i + 1}/{n_scenes}] {scene.name}", end="", flush=True)
            if sys.stdout.isatty():
                print()
        finally:
            if rig is not None:
                rig.close()
    summary = summarise(rows, n_scenes, time.perf_counter() - t0)
    summary["sensors"] = rows[0]["sensors"] if rows else sensors
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    md = summary_markdown(summary)
    (out / "summary.md").write_text(md)
    return md


def summarise(rows: list[dict], n_scenes: int, elapsed_s: float) -> dict:
    arms = {}
    for arm in ARMS:
        sel = [r for r in rows if r["arm"] == arm]
        n_obj = sum(r["n_objects"] for r in sel)
        errs = [e for r in sel for e in r["position_error_m"]]
        arms[arm] = {
            "objects_detected_pct": round(100 * sum(r["detected"] for r in sel) / max(n_obj, 1), 1),
            "scenes_success_pct": round(100 * sum(r["success"] for r in sel) / max(len(sel), 1), 1),
            "false_positives": sum(r["false_positives"] for r in sel),
            "median_position_error_mm": round(1000 * float(np.median(errs)), 1) if errs else None,
            "objects": n_obj,
        }
    return {"scenes": n_scenes, "arms": arms, "elapsed_s": round(elapsed_s, 1)}


def summary_markdown(s: dict) -> str:
    lines = [
        f"Defect study: {s['scenes']} generated scenes, depth-only detection ({s['elapsed_s']} s), "
        f"{s.get('sensors')} sensors",
        "",
        "| depth | objects detected | scenes all right | false positives | median p_π error |",
        "|---|---:|---:|---:|---:|",
    ]
    for arm, a in s["arms"].items():
        err = (
            "-" if a["median_position_error_mm"] is None else f"{a['median_position_error_mm']} mm"
        )
        lines.append(
            f"| {arm} | {a['objects_detected_pct']} % of {a['objects']} | "
            f"{a['scenes_success_pct']} % | {a['false_positives']} | {err} |"
        )
    return "\n".join(lines) + "\n"


def _figure(path: Path, views: list[np.ndarray], depth_m: np.ndarray) -> None:
    d = (np.clip(depth_m / 3.5, 0, 1) * 255).astype(np.uint8)
    top = np.concatenate([views[0], views[1]], axis=1)
    bottom = np.concatenate([cv2.cvtColor(d, cv2.COLOR_GRAY2RGB), views[2]], axis=1)
    img = np.concatenate([top, bottom], axis=0)
    img = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
