"""``camproj trials grasp``: the grasping experiment of the seed's Sec. 5.3 as a study.

Scenes from the generator (multi-object, objects kept apart; ``--scenes`` of them); in
each, the object a user would pick for a grasp: the lowest-numbered detection the
gripper can hold (narrower across the fingers than ``GRASPABLE_M``, from the detection,
not the truth). Each scene is tried from ``--starts`` start poses
(:func:`camproj.servo.loop.approach_start` 1 … starts: perturbations of the goal backed
off) with each controller of ``--controllers``. A trial is a deterministic function of
(scene, start, controller) and the study's calibrations: the system calibration of the
folder, and the hand–eye calibration, made on each worker from the same views (so the
same on every worker). The runner (:mod:`camproj.trials.runner`) stores one row per
trial; the row's ``result`` is ``grasp.json``'s dict plus the per-step image error.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from camproj.sim.generator import generate_scene
from camproj.sim.scene import parse_scene, scene_to_dict
from camproj.trials.runner import Study, TrialSpec, WorkerState, study_context

GRASPABLE_M = 0.07  # across the fingers; the gripper opens 0.08 m
CONTROLLERS = ("sipvs", "ibvs", "pbvs")
GOAL_SUCCESS = 0.90  # the grasping issue's goal for SIPVS
SCENE_SEED0 = 7000  # the grasp study's scenes: generator seeds 7000 + 1000 * seed + i


def pick_target(objects: list) -> int | None:
    """The lowest-numbered detected object narrow enough for the gripper, or None."""
    for o in sorted(objects, key=lambda o: o.number):
        if float(o.extent_m[1]) <= GRASPABLE_M:
            return int(o.number)
    return None


def grasp_plan(scenes: int = 10, starts: int = 3, controllers: tuple = CONTROLLERS,
               seed: int = 0) -> list[TrialSpec]:  # fmt: skip
    specs = []
    for i in range(scenes):
        scene = generate_scene(SCENE_SEED0 + 1000 * seed + i, kind="multi", occlusion=False)
        for p in range(1, starts + 1):
            for c in controllers:
                spec = {"scene": scene_to_dict(scene), "start": p, "controller": c}
                specs.append(TrialSpec(f"{scene.name}-p{p}-{c}", int(scene.seed), p, spec))
    return specs


_HAND_EYE: dict[str, object] = {}


def _hand_eye(state: WorkerState, scene: object) -> object:
    """The hand–eye calibration for this worker's study context (made once per worker,
    on an empty table, from the same arm poses: every worker gets the same one)."""
    import hashlib
    import json

    from camproj.app.setup import hand_eye_for

    key = hashlib.sha1(json.dumps(state.context, sort_keys=True).encode()).hexdigest()
    if key not in _HAND_EYE:
        _HAND_EYE[key] = hand_eye_for(
            scene, state.calibration, sensors=state.context.get("sensors")
        )
    return _HAND_EYE[key]


def grasp_trial(state: WorkerState, spec: TrialSpec) -> dict:
    """One grasp: detect, number, pick the target, servo from the start, grasp, deliver."""
    from camproj.app.grasp import GraspOptions, grasp_selected
    from camproj.feedback.round import feedback_round
    from camproj.feedback.tracking import NumberKeeper

    scene = parse_scene(spec.spec["scene"])
    he = _hand_eye(state, scene)
    rig = state.rig_for(scene, int(scene.seed))
    cal = state.calibration
    shown = feedback_round(rig, cal, NumberKeeper())
    target = pick_target(shown.detection.objects)
    if target is None:
        return {"success": False, "failure_reason": "no graspable object detected",
                "result": {"detected": len(shown.detection.objects)}}  # fmt: skip
    opts = GraspOptions(spec.spec["controller"], int(spec.spec["start"]), record=False)
    res = grasp_selected(rig, rig.truth, cal, he, shown, target, opts, None)
    failure = res["failure"] or (None if res["success"] else _why_not(res))
    return {
        "success": res["success"],
        "failure_reason": failure,
        "result": {**res, "detected": len(shown.detection.objects)},
        "timings": {"servo_s": res["servo_wall_s"]},
    }


def _why_not(res: dict) -> str:
    if not res["converged"]:
        return "not within the goal bounds"
    return "not grasped" if not res["grasped"] else "not delivered"


def grasp_study(calibration: object, scenes: int = 10, starts: int = 3,
                controllers: tuple = CONTROLLERS, seed: int = 0) -> Study:  # fmt: skip
    return Study("grasp", grasp_plan(scenes, starts, controllers, seed), grasp_trial,
                 study_context(calibration))  # fmt: skip


def _mp(v: list) -> str:
    return "–" if not v else f"{np.percentile(v, 50):.2f} / {np.percentile(v, 90):.2f}"


def grasp_md(rows: list[dict]) -> list[str]:
    """The report's table: per controller, success and its parts, final errors (median /
    90th percentile, over the trials that servoed), steps, failure reasons."""
    lines = [
        "| controller | trials | success | within bounds | grasped | delivered "
        "| image px (median / p90) | translation mm | rotation deg | steps (median) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    reasons = []
    for c in CONTROLLERS:
        rs = [r for r in rows if r["spec"].get("controller") == c]
        if not rs:
            continue
        res = [r["result"] for r in rs]
        ran = [x for x in res if x.get("final_image_error_px") is not None]

        def rate(k: str, res: list = res) -> str:
            m = sum(bool(x.get(k)) for x in res)
            return f"{m}/{len(res)} ({100 * m / len(res):.0f} %)"

        lines.append(
            f"| {c} | {len(rs)} | {rate('success')} | {rate('converged')} | {rate('grasped')} "
            f"| {rate('delivered')} | {_mp([x['final_image_error_px'] for x in ran])} "
            f"| {_mp([1e3 * x['final_translation_error_m'] for x in ran])} "
            f"| {_mp([x['final_rotation_error_deg'] for x in ran])} "
            f"| {int(np.median([x['steps'] for x in ran])) if ran else '–'} |"
        )
        why = Counter((r["failure_reason"] or "").split(":")[0] for r in rs if not r["success"])
        reasons.append(f"{c}: " + (", ".join(f"{k} ×{n}" for k, n in why.most_common()) or "none"))
    sip = [r for r in rows if r["spec"].get("controller") == "sipvs"]
    if sip:
        rate = sum(r["success"] for r in sip) / len(sip)
        verdict = "met" if rate >= GOAL_SUCCESS else (
            f"**missed by {100 * (GOAL_SUCCESS - rate):.1f} points**")  # fmt: skip
        lines += ["", f"Goal: SIPVS within 2 px, 5 mm and 1° and the object grasped and "
                  f"delivered in {100 * GOAL_SUCCESS:.0f} % of trials: {100 * rate:.1f} %, "
                  f"{verdict}."]  # fmt: skip
    peak = [r["result"].get("peak_tool_speed_near_person_m_s") for r in rows]
    peak = [p for p in peak if p is not None]
    lines += ["", "Failure reasons: " + "; ".join(reasons) + "."]
    if peak:
        lines.append(f"Peak tool speed within 0.5 m of the person: {max(peak):.3f} m/s "
                     "(ISO 10218-1 reduced speed 0.25 m/s).")  # fmt: skip
    return lines
