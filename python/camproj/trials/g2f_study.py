"""Seed-003 studies on the runner: ``g2f-pick`` (end-to-end picks over objects, support
heights, upright/lying and start poses, with the injected errors).

Each trial builds its own seed-003 rig (:func:`camproj.app.g2f.pick`); the template
database is built once per study folder (``DIR/db``) and shared.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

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
    import json
    import tempfile

    from camproj.app.g2f import DB_META, pick
    from camproj.g2f.pick import PickParams
    from camproj.sim.g2f_rig import BASE_HEIGHT_M, FLOOR_BASE_M, G2FScene

    s = spec.spec
    scene = G2FScene.from_dict({
        "objects": [{"label": s["label"], "support": s["support"], "pose": s["pose"],
                     "xy_m": [0.0, 0.0], "yaw_deg": 180.0 + 8.0 * (s["start"] - 1)}],
        "target": 0, "start": s["start"], "error_seed": s["error_seed"],
        "base_m": FLOOR_BASE_M if s["support"] == "floor" else BASE_HEIGHT_M,  # the lift
    })  # fmt: skip
    db = Path(state.context["db"])
    info = json.loads((db / DB_META).read_text())
    params = PickParams(
        standoff_m=info["standoff_m"], fov_switching=state.context.get("fov_switching", True)
    )
    with tempfile.TemporaryDirectory() as tmp:
        r = pick(None, Path(tmp), poi=None, select=0, db_dir=db, pictures=False, scene=scene,
                 params=params)  # fmt: skip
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


def g2f_pick_study(
    out: Path, objects: int = 4, starts: int = 1, seed: int = 0, fov_switching: bool = True
) -> Study:
    """The g2f-pick study: ``objects`` boxes x 3 supports x upright/lying x ``starts``
    start poses, error seeds ``seed * 10000 + label * 100 + support * 10 + start``;
    ``fov_switching`` False runs the same trials without the field-of-view switching
    (seed 003 §III-B.1; the issue's comparison)."""
    from camproj.app.g2f import DB_META, build_db

    db = Path(out) / "db"
    if not (db / DB_META).is_file():
        build_db(db, n_objects=max(objects, 4), n_distractors=100, seed=seed)
    return Study(
        "g2f-pick",
        pick_specs(objects, starts, seed),
        pick_trial,
        {
            "db": str(db.resolve()),
            "objects": objects,
            "starts": starts,
            "seed": seed,
            "fov_switching": fov_switching,
        },  # fmt: skip
    )


def g2f_pick_md(rows: list[dict]) -> list[str]:
    """Success per support and pose against the goal (>= 90 %), the end of the gross motion
    against its setpoint (3 cm / 10°), the fine motion's final pose against the template
    view (5 mm / 1°) and the features staying in view (>= 95 %)."""
    import json

    def sc(r: dict) -> dict:
        v = r.get("scores", {})
        return json.loads(v) if isinstance(v, str) else (v or {})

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
    S = [sc(r) for r in rows]

    def within(key_m: str, key_deg: str, tol_m: float, tol_deg: float) -> tuple | None:
        """("k/n", "median x mm / y°.") over the trials that have the pose error, or None."""
        e = [(s[key_m], s[key_deg]) for s in S if s.get(key_m) is not None]
        if not e:
            return None
        k = sum(m <= tol_m and d <= tol_deg for m, d in e)
        med = np.median(np.array(e), axis=0)
        return f"{k}/{len(e)}", f"median {1e3 * med[0]:.1f} mm / {med[1]:.2f}°."

    ge = within("gross_end_error_m", "gross_end_error_deg", 0.03, 10.0)
    if ge:
        lines.append(f"End of gross motion within 3 cm / 10° of its setpoint (true camera): "
                     f"{ge[0]}; {ge[1]}")  # fmt: skip
    fe = within("final_translation_error_m", "final_rotation_error_deg", 0.005, 1.0)
    if fe:
        lines.append(f"Final pose against the template view within 5 mm / 1°: {fe[0]} "
                     f"fine motions; {fe[1]}")  # fmt: skip
    fine = [s for s in S if s.get("fine_ms") is not None]
    if fine:
        stay = sum(bool(s.get("features_stayed_in_view")) for s in fine)
        lines.append(f"Features stayed in view (no frame lost) in {stay}/{len(fine)} fine motions "
                     f"(goal >= 95 %); fine per frame median "
                     f"{np.median([s['fine_ms'] for s in fine]):.1f} ms.")  # fmt: skip
    reasons: dict = {}
    for r in rows:
        if not r["success"]:
            reasons[r.get("failure_reason")] = reasons.get(r.get("failure_reason"), 0) + 1
    lines += ["", f"Failure reasons: {reasons or 'none'}."]
    return lines
