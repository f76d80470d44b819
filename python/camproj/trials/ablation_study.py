"""What each cue earns: the detector's ablations on the scene families (issue #20).

Every trial is one scene of a family (:mod:`camproj.sim.families`) with its seed; one
blanked Kinect frame (undistorted with the study's calibration) goes to every *arm*:

- the detector variants of :data:`camproj.perception.detect.VARIANTS` (full; without
  intensity / colour / orientation / disparity; equal weights; depth only; saliency
  only), all at the study's saliency threshold;
- the baselines of :mod:`camproj.perception.baselines`: ``trivial`` and, where Open3D is
  installed, ``open3d``.

Each arm's detections get patterns designed as ours are (:func:`camproj.feedback.design.
design`, not projected: a pattern is "shown" where one was placed) and are scored by the
strict criterion (:func:`camproj.eval.detection.score_scene_strict`) against the true
objects *and* the flat distractors: a graspable object counts as detected as the criterion
says; a distractor is *numbered* when a shown detection is its candidate (p_π inside its
footprint or within 3 cm of its centre); a shown detection matching nothing (on the cloth,
the table, the arm) is a false positive. A scene is a success for an arm when every
graspable object is detected, no distractor numbered and no false positive shown — what
the family asks of a grasping assistant (:data:`camproj.sim.families.EXPECTED`).

Tuning mode (``thresholds``): only the full and saliency-only variants, each at every
threshold given (arms ``full@0.15`` ...), for choosing the threshold on tuning seeds
(docs/parameters.md). Each trial also records the full detector's weights W(M), how much of
the map lies above each threshold (``coverage``) and how much of that lies on the
pre-processed (object-only) disparity (``on_objects``): the seed's Fig. 3 (f) isolates the
objects, a map above threshold over the whole table does not.
"""

from __future__ import annotations

import numpy as np

from camproj.errors import InputError
from camproj.perception.detect import FEATURES, VARIANTS, DetectionParams
from camproj.sim.families import FAMILIES, family_scene, is_distractor
from camproj.sim.scene import parse_scene, scene_to_dict
from camproj.trials.runner import Study, TrialSpec, WorkerState, study_context

# scene seeds: tuning and test families never share a scene
TUNE_SEED0 = 20000
TEST_SEED0 = 30000
BASELINES = ("open3d", "trivial")
# the saliency threshold chosen on the tuning scenes (docs/parameters.md); the study's default
THRESHOLD = 0.25


def arms(
    thresholds: list[float] | None,
    threshold: float,
    gate: dict | None = None,
    fractions: list[float] | None = None,
) -> list[list]:
    """The study's arms: ``[name, variant or baseline, saliency threshold, DetectionParams
    overrides]``. ``gate``: the overrides of every variant (``saliency_gate``,
    ``region_salient_fraction``); ``fractions`` (tuning): the region gate at each."""
    g = dict(gate or {})
    if thresholds:
        out = [
            [f"{v}@{t:g}", v, float(t), g] for v in ("full", "saliency_only") for t in thresholds
        ]
        for f in fractions or []:
            o = {"saliency_gate": "regions", "region_salient_fraction": float(f)}
            out += [[f"full@{t:g}/regions@{f:g}", "full", float(t), o] for t in thresholds]
        if fractions:
            out.append(["depth_only", "depth_only", float(threshold), g])
        return out
    return [[v, v, float(threshold), g] for v in VARIANTS] + [
        [b, b, float(threshold), {}] for b in BASELINES
    ]


def plan(families: list[str], scenes: int, tune: bool, seed: int = 0) -> list[TrialSpec]:
    bad = [f for f in families if f not in FAMILIES]
    if bad or not families:
        raise InputError("--families", f"unknown {bad} (known: {', '.join(FAMILIES)})")
    if scenes < 1:
        raise InputError("--scenes", f"must be 1 or more, got {scenes}")
    base = (TUNE_SEED0 if tune else TEST_SEED0) + 1000 * seed
    specs = []
    for i in range(scenes):  # interleaved: a cut study still covers every family
        for f in families:
            scene = family_scene(f, base + i)
            specs.append(
                TrialSpec(
                    f"{f}/{base + i}", base + i, 0, {"family": f, "scene": scene_to_dict(scene)}
                )
            )
    return specs


def _score(dets: dict, truth: dict, distractors: set[int]) -> dict:
    from camproj.eval.detection import score_scene_strict

    s = score_scene_strict(dets, truth)
    targets = [o for o in s.objects if o.index not in distractors]
    numbered = [o for o in s.objects if o.index in distractors and o.matches > 0]
    detected = sum(o.detected for o in targets)
    return {
        "objects": len(targets),
        "detected": detected,
        "distractors": len(distractors),
        "distractors_numbered": len(numbered),
        "false_positives": len(s.false_positives),
        "success": detected == len(targets) and not numbered and not s.false_positives,
        "reasons": [o.reason for o in targets if not o.detected],
    }


def ablation_trial(state: WorkerState, spec: TrialSpec) -> dict:
    """One scene, every arm on the same blanked frame (module doc)."""
    from camproj.eval.detection import truth_dict
    from camproj.feedback.bitmap import design_limits
    from camproj.feedback.design import TableCoords, design
    from camproj.frames import inv_T
    from camproj.perception.baselines import detect_open3d, detect_trivial, open3d_available
    from camproj.perception.detect import TablePlane, detect
    from camproj.perception.figures import detections_dict
    from camproj.perception.live import capture_blanked
    from camproj.trials.detection_study import mark_shown

    scene = parse_scene(spec.spec["scene"])
    rig = state.rig_for(scene, int(spec.scene_seed) * 1000)
    cal = state.calibration
    frame = cal.undistort_frame(capture_blanked(rig))
    T_table_w = rig.truth.T_table_w()
    truth = truth_dict(rig.truth)
    distractors = {i for i, o in enumerate(scene.objects) if is_distractor(o)}
    table = TablePlane.from_calibration(cal)
    coords = TableCoords(inv_T(cal.T_w_table))
    limits = design_limits(cal, frame.depth_m)
    results, timings, extra = {}, {}, {}
    for name, kind, thr, *more in state.context["arms"]:
        overrides = more[0] if more else {}
        if kind == "trivial":
            det = detect_trivial(frame, table)
        elif kind == "open3d":
            if not open3d_available():
                continue
            det = detect_open3d(frame, table)
        else:
            params = DetectionParams(saliency_threshold=thr, variant=VARIANTS[kind], **overrides)
            det = detect(frame, cal, params)
            if kind == "full" and not overrides.get("saliency_gate") == "regions":
                sal, obj = det.saliency, det.disparity_background_removed
                on = obj.reshape(sal.shape[0], 4, sal.shape[1], 4).max(axis=(1, 3)) > 0
                above = det.saliency_thresholded
                extra[name] = {
                    "coverage": round(float(above.mean()), 4),
                    "on_objects": round(float((above & on).sum() / max(above.sum(), 1)), 4),
                }
                extra["weights"] = dict(zip(FEATURES, (round(float(w), 4) for w in det.weights)))
        shown = [p.number for p in design(det.objects, coords, limits) if p.shown]
        dets = mark_shown(detections_dict(det, scene.name, T_table_w=T_table_w), shown)
        results[name] = _score(dets, truth, distractors)
        timings[f"arm_{name}_ms"] = det.timing_ms.get("total")
    full = results.get("full") or next(iter(results.values()))
    return {
        "success": full["success"],
        "failure_reason": "; ".join(full["reasons"]) or None,
        "result": {
            "family": spec.spec["family"],
            "objects": [o.name for o in scene.objects],
            "arms": results,
            **extra,
        },
        "timings": {k: v for k, v in timings.items() if v is not None},
        "tally": (full["detected"], full["objects"]),
    }


def ablation_study(
    calibration: object,
    *,
    families: list[str] | None = None,
    scenes: int = 30,
    thresholds: list[float] | None = None,
    threshold: float | None = None,
    seed: int = 0,
    gate: dict | None = None,
    fractions: list[float] | None = None,
) -> Study:
    fams = list(families or FAMILIES)
    thr = THRESHOLD if threshold is None else threshold
    specs = plan(fams, scenes, tune=bool(thresholds), seed=seed)
    name = "ablation-tune" if thresholds else "ablation"
    return Study(
        name,
        specs,
        ablation_trial,
        study_context(calibration, arms=arms(thresholds, thr, gate, fractions)),
    )


def summary(rows: list[dict]) -> dict:
    """Per family and arm: scenes, objects detected, distractors numbered, false
    positives and successful scenes; per family the mean weights W."""
    out: dict = {}
    for r in rows:
        res = r["result"] or {}
        fam = out.setdefault(res.get("family", "?"), {"arms": {}, "weights": [], "cover": {}})
        if "weights" in res:
            fam["weights"].append([res["weights"][f] for f in FEATURES])
        for name, a in res.get("arms", {}).items():
            t = fam["arms"].setdefault(
                name,
                dict.fromkeys(
                    ("scenes", "objects", "detected", "distractors", "numbered", "fp", "success"), 0
                ),
            )
            t["scenes"] += 1
            t["objects"] += a["objects"]
            t["detected"] += a["detected"]
            t["distractors"] += a["distractors"]
            t["numbered"] += a["distractors_numbered"] > 0
            t["fp"] += a["false_positives"]
            t["success"] += a["success"]
            if name in res and isinstance(res[name], dict):
                fam["cover"].setdefault(name, []).append(
                    (res[name]["coverage"], res[name]["on_objects"])
                )
    return out


def ablation_md(rows: list[dict]) -> list[str]:
    """The ablation table per family (for ``camproj report``)."""
    s = summary(rows)
    lines = []
    for fam in [f for f in FAMILIES if f in s] + [f for f in s if f not in FAMILIES]:
        d = s[fam]
        lines += [f"### {fam}", ""]
        if d["weights"]:
            w = np.mean(d["weights"], axis=0)
            lines += [
                "Mean weights W = −ln p(M) of the full detector: "
                + ", ".join(f"{f} {v:.2f}" for f, v in zip(FEATURES, w))
                + ".",
                "",
            ]
        if d["cover"]:
            lines += [
                "Thresholded map (full detector): "
                + "; ".join(
                    f"{k}: {100 * np.mean([c for c, _ in v]):.0f} % of the map above "
                    f"threshold, {100 * np.mean([o for _, o in v]):.0f} % of that on "
                    "the object-only disparity"
                    for k, v in d["cover"].items()
                )
                + ".",
                "",
            ]
        lines += [
            "| arm | scenes | objects detected | distractor scenes numbered | false positives "
            "| successful scenes |",
            "|---|---|---|---|---|---|",
        ]
        order = [*VARIANTS, *BASELINES]
        names = sorted(d["arms"], key=lambda k: (order.index(k.split("@")[0]), k))
        for name in names:
            t = d["arms"][name]
            rate = 100 * t["detected"] / max(t["objects"], 1)
            det = f"{t['detected']}/{t['objects']} ({rate:.1f} %)"
            num = f"{t['numbered']}/{t['scenes']}" if t["distractors"] else "–"
            ok = f"{t['success']}/{t['scenes']} ({100 * t['success'] / t['scenes']:.0f} %)"
            lines.append(f"| {name} | {t['scenes']} | {det} | {num} | {t['fp']} | {ok} |")
        lines.append("")
    return lines
