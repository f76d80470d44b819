"""The patterns study (beyond the seed's 3.1 % of overlapping patterns).

Over generated multi-object scenes: detect, number, design and project the patterns
(:func:`camproj.feedback.session.feedback_round`), then check in the true table frame
that no two shown patterns overlap and none lies on an object's true footprint, and
measure where they land (:mod:`camproj.feedback.landing`). Writes ``results.jsonl``,
``summary.json`` and ``summary.md``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from camproj.calib.calibration import Calibration
from camproj.feedback.design import widened_hull
from camproj.feedback.landing import landing_error, lit_table_points
from camproj.feedback.session import feedback_round
from camproj.feedback.tracking import NumberKeeper
from camproj.frames import transform_points
from camproj.perception.pipeline import calibrate_rig_for
from camproj.sim.generator import generate_scene
from camproj.sim.rig import SimRig
from camproj.sim.scene import convex_polygons_overlap
from camproj.sim.truth import truth_dict


def pattern_scene_result(rig: SimRig, cal: Calibration) -> dict:
    shown = feedback_round(rig, cal, NumberKeeper())
    T = rig.truth.T_table_kinect()
    truth = truth_dict(rig.truth)
    feet = [np.asarray(o["footprint_table"]) for o in truth["objects"]]
    lit = lit_table_points(rig, shown.bitmap)
    pats, hulls = [], []
    for p in shown.patterns:
        segs_t = transform_points(T, p.segments_w.reshape(-1, 3)).reshape(-1, 2, 3)[:, :, :2]
        row = {"number": p.number, "kind": p.kind, "shown": p.shown, "adjustment": p.adjustment}
        if p.shown:
            hull = widened_hull(segs_t.reshape(-1, 2), p.stroke_m / 2)
            hulls.append(hull)
            row["on_object"] = any(convex_polygons_overlap(hull, f, tol_m=0.0) for f in feet)
            row["landing"] = landing_error(segs_t, lit)
        pats.append(row)
    overlaps = sum(
        convex_polygons_overlap(hulls[i], hulls[j], tol_m=0.0)
        for i in range(len(hulls))
        for j in range(i + 1, len(hulls))
    )
    return {"patterns": pats, "overlapping_pairs": int(overlaps)}


def _stats(name: str, values: list[float]) -> dict:
    """Mean, 90th percentile and maximum of ``values`` as ``name_mean`` etc. (None if empty)."""
    if not values:
        return {f"{name}_{k}": None for k in ("mean", "p90", "max")}
    v = np.asarray(values, dtype=float)
    return {
        f"{name}_mean": float(v.mean()),
        f"{name}_p90": float(np.percentile(v, 90)),
        f"{name}_max": float(v.max()),
    }


def run_pattern_study(
    out: Path, n_scenes: int = 60, seed: int = 0, calibration: str | None = None
) -> str:
    out.mkdir(parents=True, exist_ok=True)
    scenes = [
        generate_scene(seed * 1000 + 5000 + i, kind="multi", occlusion=(i % 2 == 1))
        for i in range(n_scenes)
    ]
    cal = Calibration.load(calibration) if calibration else calibrate_rig_for(scenes[0])
    rows = []
    t0 = time.perf_counter()
    with (out / "results.jsonl").open("w") as f, SimRig(scenes[0]) as rig:
        for k, scene in enumerate(scenes):
            if k:
                rig.replace_scene(scene)
            row = {"scene": scene.name, "n_objects": len(scene.objects)}
            row.update(pattern_scene_result(rig, cal))
            rows.append(row)
            f.write(json.dumps(row) + "\n")
            f.flush()
            print(f"\r[{k + 1}/{len(scenes)}] {scene.name:<22}", end="", flush=True)
    print()
    shown = [p for r in rows for p in r["patterns"] if p["shown"]]
    land = [p["landing"] for p in shown if p.get("landing")]
    summary = {
        "scenes": len(rows),
        "patterns": sum(len(r["patterns"]) for r in rows),
        "shown": len(shown),
        "not_shown": sum(not p["shown"] for r in rows for p in r["patterns"]),
        "adjusted": sum(bool(p["adjustment"]) and p["shown"] for p in shown),
        "scenes_with_overlap": sum(r["overlapping_pairs"] > 0 for r in rows),
        "patterns_on_objects": sum(bool(p.get("on_object")) for p in shown),
        "landing_measured": len(land),
        **_stats("vertex_error_mm", [1e3 * x["vertex_error_m"] for x in land]),
        **_stats("orientation_error_deg", [x["orientation_error_deg"] for x in land]),
        "elapsed_s": round(time.perf_counter() - t0, 1),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    md = "\n".join(
        ["# Patterns study", "", "| measure | value |", "|---|---|"]
        + [
            f"| {k} | {v:.2f} |" if isinstance(v, float) else f"| {k} | {v} |"
            for k, v in summary.items()
        ]
        + ["", "Seed: 3.1 % of its multi-object scenes had overlapping patterns.", ""]
    )
    (out / "summary.md").write_text(md)
    return md
