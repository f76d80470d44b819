"""``camproj trials grasp``: the grasping experiment of the seed's Sec. 5.3 as a study.

Scenes from the generator (multi-object, ``--scenes`` of them; objects kept 3 cm apart,
or with ``--clutter`` an occluding pair 2–8 mm apart and the others 3 cm); in each, the
lowest-numbered detection is the target, whatever its size: every detected object is a
candidate, and one the gripper cannot hold ends in a named refusal that counts. Each
scene is tried from each start mode of ``--starts``: ``ready`` (the arm at its ready
pose, a gross motion to a viewpoint if needed, then the servo) once, and ``random``
(hard starts, :mod:`camproj.servo.starts`) from ``--hard-starts`` start seeds; each with
each controller of ``--controllers``. A trial is a deterministic function of (scene,
start, start seed, controller) and the study's calibrations: the system calibration of
the folder and the hand–eye calibration of the rig's cache
(:func:`camproj.app.setup.hand_eye_cached`, the same for every worker). The runner
(:mod:`camproj.trials.runner`) stores one row per trial; the row's ``result`` is
``grasp.json``'s dict plus the per-step image error.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from camproj.sim.generator import generate_scene
from camproj.sim.scene import parse_scene, scene_to_dict
from camproj.trials.runner import Study, TrialSpec, WorkerState, study_context

CONTROLLERS = ("sipvs", "ibvs", "pbvs")
START_MODES = ("ready", "random")
GOAL_SUCCESS = 0.95  # issue 12: SIPVS from the ready pose, graspable targets
SCENE_SEED0 = 7000  # the grasp study's scenes: generator seeds 7000 + 1000 * seed + i


def pick_target(objects: list) -> int | None:
    """The lowest-numbered detected object (any size: a refusal is named later), or None."""
    return min((int(o.number) for o in objects), default=None)


def object_pool(objects: list[str] | None) -> list[str] | None:
    """The scenes' object names: None (the library), a set name of
    :data:`camproj.sim.library.OBJECT_SETS` (``novel``: random_urdfs 600-699, the report
    split; ``novel-tune``: 700-999) or a list of names."""
    from camproj.errors import InputError
    from camproj.sim.library import OBJECT_SETS, known_name, object_set

    if not objects:
        return None
    if len(objects) == 1 and objects[0] in OBJECT_SETS:
        return None if objects[0] == "library" else object_set(objects[0])
    unknown = sorted(n for n in set(objects) if not known_name(n))
    if unknown:
        raise InputError("--objects", f"not in the library: {', '.join(unknown)}")
    return list(objects)


def grasp_plan(
    scenes: int = 10, starts: tuple = ("ready",), controllers: tuple = CONTROLLERS,
    seed: int = 0, hard_starts: int = 3, clutter: bool = False, objects: list | None = None,
) -> list[TrialSpec]:  # fmt: skip
    """The trials, scene by scene (so a worker's rig keeps one scene for its trials).
    With ``clutter`` and a pool of meshes only (novel objects cannot hide one another
    by the generator's rule), the occluding pair is drawn from the library as well, as
    in the detection study."""
    from camproj.sim.library import library_names
    from camproj.trials.detection_study import _can_pair

    specs = []
    pool = object_pool(objects)
    if clutter and pool is not None and not _can_pair(pool):
        pool = library_names() + list(pool)
    for i in range(scenes):
        scene = generate_scene(SCENE_SEED0 + 1000 * seed + i, kind="multi", occlusion=clutter,
                               object_names=pool)  # fmt: skip
        for mode in starts:
            for k in range(1 if mode == "ready" else hard_starts):
                for c in controllers:
                    # a different hard start in every scene (the draw's seed), the same
                    # for every controller; k % 5 == 4 still picks the 150-180 deg set
                    spec = {"scene": scene_to_dict(scene), "start": mode,
                            "start_seed": 0 if mode == "ready" else 100 * i + k,
                            "controller": c, "clutter": bool(clutter),
                            "objects": ",".join(objects) if objects else "library"}  # fmt: skip
                    key = f"{scene.name}-{mode}{k}-{c}"
                    specs.append(TrialSpec(key, int(scene.seed), k, spec))
    return specs


_HAND_EYE: dict[str, object] = {}


def _hand_eye(state: WorkerState, scene: object) -> object:
    """The hand–eye calibration made with the study's calibration: the rig's cached one
    (:func:`camproj.app.setup.hand_eye_cached`; made on an empty table by the first
    worker that needs it, from the same arm poses, so the same for every worker)."""
    import hashlib
    import json

    from camproj.app.setup import hand_eye_cached

    key = hashlib.sha1(json.dumps(state.context, sort_keys=True).encode()).hexdigest()
    if key not in _HAND_EYE:
        _HAND_EYE[key] = hand_eye_cached(
            scene, state.calibration, sensors=state.context.get("sensors")
        )
    return _HAND_EYE[key]


def grasp_trial(state: WorkerState, spec: TrialSpec, rec: object = None) -> dict:
    """One grasp: detect, number, pick the target, servo from the start, grasp, deliver;
    ``rec``: a :class:`camproj.app.recording.Recording` it logs the whole trial into."""
    scene = parse_scene(spec.spec["scene"])
    he = _hand_eye(state, scene)
    return grasp_on_rig(state, state.rig_for(scene, int(scene.seed)), he, spec, rec)


def grasp_on_rig(state: WorkerState, rig: object, he: object, spec: TrialSpec,
                 rec: object = None) -> dict:  # fmt: skip
    """The trial's row from a rig already built for its scene: start the arm at its ready
    pose, number the objects, pick the target and grasp it as ``spec`` says (controller,
    start mode and seed); shared by the grasp and residual studies."""
    from camproj.app.grasp import GraspOptions, grasp_selected, start_trial
    from camproj.feedback.round import feedback_round
    from camproj.feedback.tracking import NumberKeeper

    start_trial(rig)
    cal = state.calibration
    shown = feedback_round(rig, cal, NumberKeeper())
    if rec is not None:
        from camproj.app.select import record_shown

        record_shown(rec, cal, shown)
    target = pick_target(shown.detection.objects)
    if target is None:
        return {"success": False, "failure_reason": "nothing detected",
                "result": {"detected": len(shown.detection.objects)}}  # fmt: skip
    opts = GraspOptions(spec.spec["controller"], spec.spec["start"], int(spec.spec["start_seed"]),
                        record=False)  # fmt: skip
    res = grasp_selected(rig, rig.truth, cal, he, shown, target, opts, None, rec=rec)
    failure = res["failure"] or res["refusal"] or (None if res["success"] else _why_not(res))
    return {
        "success": res["success"],
        "failure_reason": failure,
        "result": {**res, "detected": len(shown.detection.objects), "target": target},
        "timings": {"servo_s": res.get("servo_wall_s", 0.0)},
    }


def _why_not(res: dict) -> str:
    if not res["converged"]:
        return "not within the goal bounds"
    return "not grasped" if not res["grasped"] else "not delivered"


def grasp_study(calibration: object, scenes: int = 10, starts: tuple = ("ready",),
                controllers: tuple = CONTROLLERS, seed: int = 0, hard_starts: int = 3,
                clutter: bool = False, objects: list | None = None) -> Study:  # fmt: skip
    plan = grasp_plan(scenes, starts, controllers, seed, hard_starts, clutter, objects)
    return Study("grasp", plan, grasp_trial, study_context(calibration))


def _mp(v: list) -> str:
    return "–" if not v else f"{np.percentile(v, 50):.2f} / {np.percentile(v, 90):.2f}"


def grasp_md(rows: list[dict]) -> list[str]:
    """The report's tables: per start mode and controller, success and its parts, named
    refusals, the camera's initial error, final servo-convergence errors and true grasp
    errors (median / 90th percentile, over the trials that servoed, or that closed the
    fingers), neighbours moved, features kept in view; failure reasons; the issue's
    goals met or missed."""
    lines = [
        "| start | controller | trials | success | refused | within bounds | grasped | delivered "
        "| initial cm / deg (median) | image px | servo mm | servo deg | true grasp mm "
        "| true yaw deg | neighbours moved | features in view |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    reasons = []
    modes = sorted({_mode(r["spec"]) for r in rows}, key=str)
    for mode in modes:
        for c in CONTROLLERS:
            rs = [r for r in rows if r["spec"].get("controller") == c
                  and _mode(r["spec"]) == mode]  # fmt: skip
            if not rs:
                continue
            res = [r["result"] for r in rs]
            ran = [x for x in res if x.get("final_image_error_px") is not None]
            closed = [x for x in res if x.get("true_grasp_translation_error_m") is not None]
            yaws = [x["true_grasp_yaw_error_deg"] for x in closed
                    if x.get("true_grasp_yaw_error_deg") is not None]  # fmt: skip

            def rate(k: str, res: list = res) -> str:
                m = sum(bool(x.get(k)) for x in res)
                return f"{m}/{len(res)} ({100 * m / len(res):.0f} %)"

            init = [(100 * x["initial_translation_error_m"], x["initial_rotation_error_deg"])
                    for x in ran if x.get("initial_translation_error_m") is not None]  # fmt: skip
            init_s = (f"{np.median([a for a, _ in init]):.0f} / "
                      f"{np.median([b for _, b in init]):.0f}") if init else "–"  # fmt: skip
            moved = sum(1 for x in res if (x.get("neighbours_moved") or 0) > 0)
            lines.append(
                f"| {mode} | {c} | {len(rs)} | {rate('success')} | {rate('refusal')} "
                f"| {rate('converged')} | {rate('grasped')} | {rate('delivered')} | {init_s} "
                f"| {_mp([x['final_image_error_px'] for x in ran])} "
                f"| {_mp([1e3 * x['final_translation_error_m'] for x in ran])} "
                f"| {_mp([x['final_rotation_error_deg'] for x in ran])} "
                f"| {_mp([1e3 * x['true_grasp_translation_error_m'] for x in closed])} "
                f"| {_mp(yaws)} | {moved}/{len(res)} | {rate('features_stayed_in_view')} |"
            )
            why = Counter((r["failure_reason"] or "").split(":")[0] for r in rs if not r["success"])
            named = ", ".join(f"{k} ×{n}" for k, n in why.most_common()) or "none"
            reasons.append(f"{mode} {c}: {named}")
    sip = [r for r in rows if r["spec"].get("controller") == "sipvs"]
    if sip:
        cand = [r for r in sip if not r["result"].get("refusal")]
        rate = sum(r["success"] for r in cand) / max(1, len(cand))
        verdict = "met" if rate >= GOAL_SUCCESS else (
            f"**missed by {100 * (GOAL_SUCCESS - rate):.1f} points**")  # fmt: skip
        lines += ["", f"Goal: SIPVS within 2 px, 5 mm and 1° and the object grasped and "
                  f"delivered in {100 * GOAL_SUCCESS:.0f} % of the graspable targets (refusals "
                  f"apart): {100 * rate:.1f} % of {len(cand)}, {verdict}."]  # fmt: skip
    peak = [r["result"].get("measured_peak_tool_speed_near_person_m_s") for r in rows]
    peak = [p for p in peak if p is not None]
    lines += ["", "Failure reasons: " + "; ".join(reasons) + "."]
    if peak:
        lines.append(f"Peak true tool speed within 0.5 m of the person (tool.csv): {max(peak):.3f} "
                     "m/s (ISO 10218-1 reduced speed 0.25 m/s).")  # fmt: skip
    lines.append(
        "Servo columns: the camera against the servo's own goal; true columns: the "
        "tool when the fingers close against the true object (docs/grasping.md)."
    )
    lines.append(
        "Seed 000 (Sec. 5.3, Figs. 17-19) beside ours: one SIPVS grasp per figure, from "
        "a start the seed does not state, final image error about 5 px, pose error "
        "converging with it (no success rate, true grasp error or clutter figure given); "
        "the issue's goals: image median <= 2 px, servo <= 5 mm and 1 deg, true grasp "
        "median <= 5 mm."
    )
    return lines


def _mode(spec: dict) -> str:
    """A table row's start mode, with the scenes' kind: ``ready``, ``random``, plus
    ``clutter`` and the object set where they are not the default."""
    mode = str(spec.get("start", "ready"))
    if spec.get("clutter"):
        mode += " clutter"
    if spec.get("objects", "library") != "library":
        mode += f" {spec['objects']}"
    return mode
