"""The patterns study (beyond the seed's 3.1 % of overlapping patterns).

Over generated multi-object scenes: detect, number, design and project the patterns
(:func:`camproj.feedback.round.feedback_round`), then check in the true table frame
that no two shown patterns overlap and none lies on an object's true footprint, and
measure where they land (:mod:`camproj.eval.landing`). A trial succeeds when no two
shown patterns overlap and none lies on an object. Runs on :mod:`camproj.trials.runner`
like the detection studies; ``camproj report`` summarises it.
"""

from __future__ import annotations

import numpy as np

from camproj.calib.calibration import Calibration
from camproj.eval.detection import truth_dict
from camproj.eval.landing import landing_error, lit_table_points
from camproj.feedback.design import widened_hull
from camproj.feedback.round import feedback_round
from camproj.feedback.tracking import NumberKeeper
from camproj.frames import transform_points
from camproj.geometry import convex_polygons_overlap
from camproj.rig.protocols import Rig
from camproj.rig.truth import Truth
from camproj.sim.generator import generate_scene
from camproj.sim.scene import parse_scene, scene_to_dict
from camproj.trials.runner import Study, TrialSpec, WorkerState, study_context


def shown_hulls(shown: object, T_table_w: np.ndarray) -> list[tuple[object, np.ndarray]]:
    """(pattern, its table-frame outline widened by half the stroke) of each shown pattern."""
    out = []
    for p in shown.patterns:
        if p.shown:
            segs_t = transform_points(T_table_w, p.segments_w.reshape(-1, 3))[:, :2]
            out.append((p, widened_hull(segs_t, p.stroke_m / 2)))
    return out


def overlapping_pairs(hulls: list[np.ndarray]) -> int:
    """How many pairs of the patterns' outlines overlap on the table."""
    return int(
        sum(
            convex_polygons_overlap(hulls[i], hulls[j], tol_m=0.0)
            for i in range(len(hulls))
            for j in range(i + 1, len(hulls))
        )
    )


def pattern_scene_result(rig: Rig, truth: Truth, cal: Calibration) -> dict:
    shown = feedback_round(rig, cal, NumberKeeper())
    T = truth.T_table_w()
    truth_json = truth_dict(truth)
    feet = [np.asarray(o["footprint_table"]) for o in truth_json["objects"]]
    lit = lit_table_points(rig, truth, shown.bitmap)
    hulls = dict((p.number, h) for p, h in shown_hulls(shown, T))
    pats = []
    for p in shown.patterns:
        row = {"number": p.number, "kind": p.kind, "shown": p.shown, "adjustment": p.adjustment}
        if p.shown:
            segs_t = transform_points(T, p.segments_w.reshape(-1, 3)).reshape(-1, 2, 3)[:, :, :2]
            hull = hulls[p.number]
            row["on_object"] = any(convex_polygons_overlap(hull, f, tol_m=0.0) for f in feet)
            row["landing"] = landing_error(segs_t, lit)
        pats.append(row)
    return {"patterns": pats, "overlapping_pairs": overlapping_pairs(list(hulls.values()))}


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


def pattern_plan(n_scenes: int = 60, seed: int = 0) -> list[TrialSpec]:
    """Generated multi-object scenes, every other one with an occluding pair."""
    specs = []
    for i in range(n_scenes):
        occ = i % 2 == 1
        scene = generate_scene(seed * 1000 + 5000 + i, kind="multi", occlusion=occ)
        spec = {"occlusion": occ, "scene": scene_to_dict(scene)}
        specs.append(TrialSpec(scene.name, int(scene.seed), 0, spec))
    return specs


def pattern_trial(state: WorkerState, spec: TrialSpec) -> dict:
    """One scene: its patterns shown, checked and measured (:func:`pattern_scene_result`)."""
    scene = parse_scene(spec.spec["scene"])
    rig = state.rig_for(scene, int(scene.seed))
    res = pattern_scene_result(rig, rig.truth, state.calibration)
    shown = [p for p in res["patterns"] if p["shown"]]
    on_obj = sum(bool(p.get("on_object")) for p in shown)
    reasons = []
    if res["overlapping_pairs"]:
        reasons.append(f"{res['overlapping_pairs']} overlapping pair(s)")
    if on_obj:
        reasons.append(f"{on_obj} pattern(s) on an object")
    return {
        "success": not reasons,
        "failure_reason": "; ".join(reasons) or None,
        "scores": res["patterns"],
        "result": {"n_objects": len(scene.objects), "overlapping_pairs": res["overlapping_pairs"]},
    }


def pattern_study(calibration: object, n_scenes: int = 60, seed: int = 0) -> Study:
    return Study("patterns", pattern_plan(n_scenes, seed), pattern_trial,
                 study_context(calibration))  # fmt: skip


def pattern_summary(rows: list[dict]) -> dict:
    """The patterns study's figures over its rows (:func:`camproj.trials.store.load_trials`)."""
    pats = [p for r in rows for p in r["scores"]]
    shown = [p for p in pats if p["shown"]]
    land = [p["landing"] for p in shown if p.get("landing")]
    return {
        "scenes": len(rows),
        "patterns": len(pats),
        "shown": len(shown),
        "not_shown": len(pats) - len(shown),
        "adjusted": sum(bool(p["adjustment"]) for p in shown),
        "scenes_with_overlap": sum(r["result"]["overlapping_pairs"] > 0 for r in rows),
        "patterns_on_objects": sum(bool(p.get("on_object")) for p in shown),
        "landing_measured": len(land),
        **_stats("vertex_error_mm", [1e3 * x["vertex_error_m"] for x in land]),
        **_stats("orientation_error_deg", [x["orientation_error_deg"] for x in land]),
    }
