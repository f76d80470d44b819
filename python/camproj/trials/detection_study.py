"""Detection studies of the seed's Sec. 5.2 (single objects; multiple objects, Table I).

``single``: 20 library objects (:data:`SINGLE_OBJECTS`) at 5 poses × ``repeats`` (the
seed: 20 objects × 5 poses × 3 repeats = 300 trials); ``multi``: 20 generated scenes of
3–5 objects, 10 with an occluding pair and 10 without, × ``repeats``. Repeats differ in
the sensor-noise seed and the room lighting (room gain 1.0, 0.85, 1.15, ...). A trial is
a pure function of its scene seed and repeat number (and the study's calibration).

A trial is one round of the system's feedback (:func:`camproj.feedback.round.feedback_round`):
detect with the projector blanked, number and design the patterns, project them. The
detections are scored per object by :func:`camproj.eval.detection.score_scene`; the
shown patterns' outlines on the table are checked for overlaps (the seed's 3.1 % of
multi-object scenes with overlapping patterns). A failed trial leaves a gallery picture
like the seed's Figs. 15–16: the Kinect view with the patterns lit and the detections
drawn, beside the thresholded saliency.

One calibration (made first, on the empty table, unless given; kept in
``DIR/calibration.json`` for a resume) serves the whole study; each worker keeps one
rig and swaps each trial's objects in. Rows go to ``DIR/trials.db``
(:mod:`camproj.trials.store`) through :func:`camproj.trials.runner.run`.

**Arms** (issue #14). On the same blanked frame of every trial the study also runs the
baselines of :mod:`camproj.perception.baselines` — ``trivial`` and, where Open3D is
installed, ``open3d`` — and ``depth_only`` (our detector with the support plane from the
depth, :func:`camproj.perception.support.detect_depth_only`, as recorded data gets it).
Each arm's detections get patterns designed as ours are (:func:`camproj.feedback.design.
design`, not projected: ``pattern_shown`` is whether one was placed) and are scored by
both criteria (:func:`~camproj.eval.detection.score_scene`, the lenient one, and
:func:`~camproj.eval.detection.score_scene_strict`), into ``result["arms"]``. The trial's
``success`` stays ours under the lenient criterion, for continuity.

**Objects and seeds.** ``objects`` is a list of names, or one set name of
:data:`camproj.sim.library.OBJECT_SETS` (``library``, ``novel``, ``novel-tune``, ``all``).
``seed`` 0 keeps the single study's fixed poses; another seed draws each object's five
poses afresh (:func:`camproj.sim.generator.single_object_scene`), so seeds give disjoint
scenes in both studies. A multi pool without a primitive tall enough to hide another
(novel objects are meshes) draws its occluding pairs from the whole library and the rest
of the scene from the pool.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from camproj.errors import InputError
from camproj.perception.detect import DetectionParams
from camproj.perception.figures import detections_dict, overlay
from camproj.sim.generator import generate_scene, single_object_scene
from camproj.sim.library import OBJECT_SETS, known_name, library_names, object_set
from camproj.sim.scene import Scene, parse_scene, scene_to_dict
from camproj.trials.runner import Study, TrialSpec, WorkerState, study_context

ROOM_GAINS = (1.0, 0.85, 1.15)
N_POSES = 5
N_MULTI_SCENES = 20

# The seed tested 20 objects; the library has 24. Left out of the default: one of each
# pair of near-twins (tea_box ~ eraser/grey_case, tuna_can ~ soda_can, battery ~ marker,
# tennis_ball ~ orange), keeping both deliberately hard low-contrast cases and all meshes.
SINGLE_LEFT_OUT = ("tea_box", "tuna_can", "battery", "tennis_ball")
SINGLE_OBJECTS = tuple(n for n in library_names() if n not in SINGLE_LEFT_OUT)


def staged(scene: Scene, repeat: int) -> Scene:
    """The scene with repeat ``repeat``'s room lighting."""
    gain = ROOM_GAINS[repeat % len(ROOM_GAINS)]
    rig = dict(scene.rig)
    rig["lighting"] = {**rig.get("lighting", {}), "room_gain": gain}
    return Scene(scene.name, scene.seed, scene.objects, rig)


def sensor_seed(spec: TrialSpec) -> int:
    return int(spec.scene_seed) * 1000 + spec.repeat


def _spec(scene: Scene, repeat: int, **extra: object) -> TrialSpec:
    s = staged(scene, repeat)
    return TrialSpec(
        f"{scene.name}/r{repeat}", int(scene.seed), repeat, {**extra, "scene": scene_to_dict(s)}
    )


def plan(
    study: str, repeats: int = 3, objects: list[str] | None = None, seed: int = 0
) -> list[TrialSpec]:
    """The trials of a study, in a fixed order."""
    if repeats < 1:
        raise InputError("--repeats", f"must be at least 1, got {repeats}")
    specs = []
    if objects is not None and len(objects) == 1 and objects[0] in OBJECT_SETS:
        objects = object_set(objects[0])
    if objects is not None:
        unknown = sorted(n for n in set(objects) if not known_name(n))
        if unknown:
            raise InputError("--objects", f"not in the library: {', '.join(unknown)}")
    if study == "single":
        names = objects or list(SINGLE_OBJECTS)
        for name in names:
            for pose in range(N_POSES):
                scene = single_object_scene(name, pose, n_poses=N_POSES, seed=seed)
                specs += [_spec(scene, r, object=name, pose=pose) for r in range(repeats)]
    elif study == "multi":
        for i in range(N_MULTI_SCENES):
            occ = i % 2 == 1
            pool = objects
            if occ and pool is not None and not _can_pair(pool):
                pool = library_names() + list(pool)
            scene = generate_scene(
                seed * 100 + 1000 + i, kind="multi", occlusion=occ, object_names=pool
            )
            specs += [_spec(scene, r, occlusion=occ) for r in range(repeats)]
    else:
        raise ValueError(f"unknown study {study!r}")
    return specs


def _can_pair(pool: list[str]) -> bool:
    from camproj.sim.generator import can_be_occluded, can_occlude

    return any(can_occlude(n) for n in pool) and any(can_be_occluded(n) for n in pool)


def mark_shown(dets: dict, numbers: list[int]) -> dict:
    """``detections.json`` with each detection's ``pattern_shown``."""
    for d in dets["objects"]:
        d["pattern_shown"] = d["number"] in numbers
    return dets


def arm_scores(dets: dict, truth: dict) -> dict:
    """One arm's tallies under both criteria."""
    from camproj.eval.detection import score_scene, score_scene_strict

    old, new = score_scene(dets, truth), score_scene_strict(dets, truth)
    return {
        "detected": old.detected,
        "false_positives": len(old.false_positives),
        "detected_strict": new.detected,
        "false_positives_strict": len(new.false_positives),
        "strict_reasons": [o.reason for o in new.objects if not o.detected],
    }


def baseline_arms(frame: object, cal: object, T_table_w: np.ndarray, truth: dict, name: str,
                  params: DetectionParams | None = None) -> dict:  # fmt: skip
    """The baselines and the depth-only path on ``frame``, each scored (module doc)."""
    from camproj.feedback.bitmap import design_limits
    from camproj.feedback.design import TableCoords, design
    from camproj.frames import inv_T
    from camproj.perception.baselines import detect_open3d, detect_trivial, open3d_available
    from camproj.perception.detect import TablePlane
    from camproj.perception.support import detect_depth_only

    table = TablePlane.from_calibration(cal)
    plane = TableCoords(inv_T(cal.T_w_table))
    limits = design_limits(cal, frame.depth_m)
    runs = {"trivial": lambda: detect_trivial(frame, table)}
    if open3d_available():
        runs["open3d"] = lambda: detect_open3d(frame, table)
    runs["depth_only"] = lambda: detect_depth_only(frame, params)[0]
    out = {}
    for arm, run in runs.items():
        det = run()
        shown = [p.number for p in design(det.objects, plane, limits) if p.shown]
        dets = mark_shown(detections_dict(det, name, T_table_w=T_table_w), shown)
        out[arm] = arm_scores(dets, truth)
        out[arm]["ms"] = dets["timing_ms"].get("total")
    return out


def detection_trial(state: WorkerState, spec: TrialSpec, rec: object = None) -> dict:
    """One feedback round on the trial's scene, scored per object (see the module doc);
    ``rec``: a :class:`camproj.app.recording.Recording` it logs the round into."""
    from camproj.eval.detection import score_scene, truth_dict
    from camproj.feedback.round import feedback_round
    from camproj.feedback.tracking import NumberKeeper
    from camproj.trials.pattern_study import overlapping_pairs, shown_hulls

    scene = parse_scene(spec.spec["scene"])
    rig = state.rig_for(scene, sensor_seed(spec))
    p = state.context.get("params")
    params = DetectionParams(**p) if p else None
    shown = feedback_round(rig, state.calibration, NumberKeeper(), params)
    if rec is not None:
        from camproj.app.select import record_shown

        record_shown(rec, state.calibration, shown)
    det = shown.detection
    T_table_w = rig.truth.T_table_w()
    dets = mark_shown(detections_dict(det, scene.name, T_table_w=T_table_w), shown.numbers)
    truth = truth_dict(rig.truth)
    score = score_scene(dets, truth)
    arms = {"ours": {**arm_scores(dets, truth), "ms": det.timing_ms.get("total")}}
    arms.update(baseline_arms(shown.frame, state.calibration, T_table_w, truth, scene.name,
                              params))  # fmt: skip
    # timings vary from run to run: kept with the trial's timings, not in its result
    arm_ms = {f"arm_{k}_ms": a.pop("ms") for k, a in arms.items() if "ms" in a}
    hulls = [h for _, h in shown_hulls(shown, rig.truth.T_table_w())]
    scores = score.to_dict()["objects"]
    for s, o in zip(scores, truth["objects"]):
        s["name"] = o["name"]
    reasons = [f"{s['name']}: {s['reason']}" for s in scores if not s["detected"]]
    if score.false_positives:
        reasons.append(f"{len(score.false_positives)} false positive(s)")
    outcome = {
        "success": score.success,
        "failure_reason": "; ".join(reasons) or None,
        "scores": scores,
        "result": {
            "objects": [o.name for o in scene.objects],
            "occlusion": spec.spec.get("occlusion"),
            "room_gain": scene.rig["lighting"]["room_gain"],
            "n_objects": len(scene.objects),
            "n_detections": len(det.objects),
            "detected": score.detected,
            "false_positives": len(score.false_positives),
            "patterns_shown": len(hulls),
            "overlapping_pairs": overlapping_pairs(hulls),
            "detected_strict": arms["ours"]["detected_strict"],
            "false_positives_strict": arms["ours"]["false_positives_strict"],
            "arms": arms,
        },
        "timings": {**det.timing_ms, **{k: v for k, v in arm_ms.items() if v is not None}},
        "tally": (score.detected, len(scene.objects)),  # the progress bar counts objects
    }
    if not score.success:
        name = spec.key.replace("/", "_") + ".png"
        outcome["artifacts"] = {name: gallery_png(rig, det)}
    return outcome


def gallery_png(rig: object, det: object) -> bytes:
    """The Kinect view with the patterns lit and the detections drawn, beside the
    thresholded saliency (the seed's Figs. 15 and 16), as PNG bytes."""
    lit = rig.kinect.capture()
    pic = overlay(det, lit.rgb, lit.intrinsics)
    H, W = pic.shape[:2]
    thr = cv2.resize(
        det.saliency_thresholded.astype(np.uint8) * 255, (W, H), interpolation=cv2.INTER_NEAREST
    )
    both = np.concatenate([pic, np.repeat(thr[:, :, None], 3, axis=2)], axis=1)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(both, cv2.COLOR_RGB2BGR))
    if not ok:
        raise OSError("could not encode a gallery picture")
    return buf.tobytes()


def detection_study(
    study: str,
    calibration: object,
    *,
    repeats: int = 3,
    objects: list[str] | None = None,
    seed: int = 0,
    params: DetectionParams | None = None,
) -> Study:
    return Study(
        study,
        plan(study, repeats, objects, seed),
        detection_trial,
        study_context(calibration, params=dataclasses.asdict(params) if params else None),
    )
