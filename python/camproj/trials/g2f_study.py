"""Seed-003 studies on the runner: ``g2f-pick`` (end-to-end picks over objects, support
heights, upright/lying and start poses, with the injected errors).

Each trial builds its own seed-003 rig (:func:`camproj.app.g2f.pick`); the template
database is built once per study folder (``DIR/db``) and shared.
"""

from __future__ import annotations

from pathlib import Path

from camproj.trials.runner import Study, TrialSpec

SUPPORTS = ("high", "low", "floor")
POSES = ("upright", "lying")


def pick_specs(objects: int, starts: int, seed: int) -> list[TrialSpec]:
    specs = []
    for label in range(objects):
        for support in SUPPORTS:
            for pose in POSES:
                for start in range(starts):
                    key = f"obj{label}-{support}-{pose}-s{start}"
                    es = seed * 10000 + label * 100 + SUPPORTS.index(support) * 10 + start
                    specs.append(TrialSpec(key, es, start, {
                        "label": label, "support": support, "pose": pose, "start": start,
                        "error_seed": es,
                    }))  # fmt: skip
    return specs


def pick_trial(state: object, spec: TrialSpec) -> dict:
    """One end-to-end pick; the target alone on its support, facing the arm."""
    import tempfile

    from camproj.app.g2f import pick
    from camproj.sim.g2f_rig import G2FScene

    s = spec.spec
    scene = G2FScene.from_dict({
        "objects": [{"label": s["label"], "support": s["support"], "pose": s["pose"],
                     "xy_m": [0.0, 0.0], "yaw_deg": 180.0 + 8.0 * (s["start"] - 1)}],
        "target": 0, "start": s["start"], "error_seed": s["error_seed"],
    })  # fmt: skip
    db = Path(state.context["db"])
    with tempfile.TemporaryDirectory() as tmp:
        r = pick(None, Path(tmp), poi=None, select=0, db_dir=db, pictures=False, scene=scene)
    fine = r.get("fine", {})
    g = r.get("gross", {})
    return {
        "success": bool(r["success"]),
        "failure_reason": r.get("failure"),
        "scores": {
            "recognised_correctly": bool(r.get("recognised_correctly")),
            "final_translation_error_m": r.get("final_translation_error_m"),
            "final_rotation_error_deg": r.get("final_rotation_error_deg"),
            "gross_end_error_m": g.get("true_end_error_m"),
            "gross_end_error_deg": g.get("true_end_error_deg"),
            "features_stayed_in_view": bool(r.get("features_stayed_in_view")),
            "fine_ms": fine.get("per_frame_ms_median"),
        },
        "result": {k: r.get(k) for k in ("recognised", "true_label", "object_lift_m")},
        "timings": {"wall_s": r.get("wall_s")},
    }


def g2f_pick_study(out: Path, objects: int = 4, starts: int = 1, seed: int = 0) -> Study:
    from camproj.app.g2f import DB_META, build_db

    db = Path(out) / "db"
    if not (db / DB_META).is_file():
        build_db(db, n_objects=max(objects, 4), n_distractors=100, seed=seed)
    return Study(
        "g2f-pick",
        pick_specs(objects, starts, seed),
        pick_trial,
        {"db": str(db.resolve()), "objects": objects, "starts": starts, "seed": seed},
    )


def g2f_pick_md(rows: list[dict]) -> list[str]:
    """Success per support and pose, against the goal (>= 90 %)."""
    import json

    lines = ["| support | pose | success | trials |", "|---|---|---|---|"]
    groups: dict = {}
    for r in rows:
        spec = json.loads(r["spec"]) if isinstance(r.get("spec"), str) else r.get("spec", {})
        groups.setdefault((spec.get("support"), spec.get("pose")), []).append(r)
    for (sup, pose), rs in sorted(groups.items(), key=str):
        ok = sum(bool(x["success"]) for x in rs)
        lines.append(f"| {sup} | {pose} | {ok}/{len(rs)} | {len(rs)} |")
    n = len(rows)
    ok = sum(bool(x["success"]) for x in rows)
    rate = ok / n if n else 0.0
    verdict = "met" if rate >= 0.9 else f"missed by {100 * (0.9 - rate):.1f} points"
    lines += ["", f"End-to-end success {ok}/{n} ({100 * rate:.1f} %); goal >= 90 %: {verdict}."]
    reasons: dict = {}
    for r in rows:
        if not r["success"]:
            reasons[r.get("failure_reason")] = reasons.get(r.get("failure_reason"), 0) + 1
    lines += ["", f"Failure reasons: {reasons or 'none'}."]
    return lines
