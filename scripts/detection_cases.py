"""Cache the blanked Kinect frames of a detection study, then re-detect and score them.

A development tool for the perception issues (#14, #20): the simulator renders each
trial's frame once (``capture``), and the detector's changes are measured on the cached
frames in seconds (``score``), by the same strict criterion and the same pattern design
as the study (:mod:`camproj.trials.detection_study`). The figures reported in the docs
come from the studies themselves (``camproj trials single|multi``), not from here.

    python scripts/detection_cases.py capture --study single --objects novel-tune \
        --seed 2 --out CASES [--limit N]
    python scripts/detection_cases.py score CASES [--param name=value ...] [--verbose]
        [--baselines]

``--baselines`` also scores the study's other arms on the same frames (the trivial
detector, the Open3D pipeline and our depth-only path: ``detection_study.baseline_arms``)
and prints their strict tallies per group beside ours.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def capture(args: argparse.Namespace) -> None:
    from camproj.app.setup import rig_setup
    from camproj.eval.detection import truth_dict
    from camproj.perception.live import capture_blanked
    from camproj.sim.scene import parse_scene
    from camproj.trials.detection_study import plan, sensor_seed
    from camproj.trials.runner import WorkerState, study_context

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    objects = args.objects.split(",") if args.objects else None
    if args.study.startswith("family:"):  # the ablation study's scenes, e.g. family:clutter
        from camproj.trials import ablation_study

        fams = args.study.split(":", 1)[1].split(",")
        specs = ablation_study.plan(fams, args.scenes, args.tune, args.seed)[: args.limit]
    else:
        specs = plan(args.study, args.repeats, objects, args.seed)[: args.limit]
    first = parse_scene(specs[0].spec["scene"])
    cal_file = out / "calibration.json"
    if not cal_file.is_file():
        rig_setup(first, hand_eye=False, sensors="realistic").calibration.save(cal_file)
    from camproj.calib.calibration import Calibration

    cal = Calibration.load(cal_file)
    state = WorkerState({**study_context(cal), "sensors": "realistic"})
    for i, spec in enumerate(specs):
        f = out / f"{i:04d}.npz"
        if f.is_file():
            continue
        scene = parse_scene(spec.spec["scene"])
        rig = state.rig_for(scene, sensor_seed(spec))
        frame = cal.undistort_frame(capture_blanked(rig))
        meta = {
            "key": spec.key,
            "truth": truth_dict(rig.truth),
            "T_table_w": rig.truth.T_table_w().tolist(),
            "occlusion": spec.spec.get("occlusion"),
        }
        np.savez_compressed(f, rgb=frame.rgb, depth_m=frame.depth_m, meta=json.dumps(meta))
        print(i, spec.key, flush=True)
    state.close()


def _value(text: str) -> object:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def score(args: argparse.Namespace) -> None:
    from camproj.calib.calibration import Calibration
    from camproj.eval.detection import score_scene_strict
    from camproj.feedback.bitmap import design_limits
    from camproj.feedback.design import TableCoords, design
    from camproj.frames import inv_T
    from camproj.perception.detect import DetectionParams, detect
    from camproj.perception.figures import detections_dict
    from camproj.rig.protocols import RGBDFrame
    from camproj.trials.detection_study import mark_shown

    folder = Path(args.cases)
    cal = Calibration.load(folder / "calibration.json")
    kw = dict(p.split("=", 1) for p in args.param)
    from camproj.perception.colour_split import ColourSplitParams

    over = {k: _value(v) for k, v in kw.items()}
    if "colour_split" in over:  # a JSON object of ColourSplitParams fields, or null
        cs = over["colour_split"]
        over["colour_split"] = None if cs is None else ColourSplitParams(**cs)
    if "occlusion" in over:  # a JSON object of OcclusionParams fields, or null
        from camproj.perception.occlusion import OcclusionParams

        oc = over["occlusion"]
        over["occlusion"] = None if oc is None else OcclusionParams(**oc)
    params = DetectionParams(**over)
    plane = TableCoords(inv_T(cal.T_w_table))
    from camproj.sim.families import DISTRACTOR_NAMES

    total = found = fps = numbered = 0
    groups: dict[str, list[int]] = {}
    arms: dict[str, dict[str, list[int]]] = {}
    for f in sorted(folder.glob("*.npz")):
        z = np.load(f)
        meta = json.loads(str(z["meta"]))
        frame = RGBDFrame(rgb=z["rgb"], depth_m=z["depth_m"], intrinsics=cal.kinect)
        det = detect(frame, cal, params)
        shown = [p.number for p in design(det.objects, plane, design_limits(cal, frame.depth_m))
                 if p.shown]  # fmt: skip
        dets = mark_shown(
            detections_dict(det, meta["key"], T_table_w=np.asarray(meta["T_table_w"])), shown
        )
        s = score_scene_strict(dets, meta["truth"])
        flat = {t["index"] for t in meta["truth"]["objects"] if t["name"] in DISTRACTOR_NAMES}
        numbered += sum(o.index in flat and o.matches > 0 for o in s.objects)
        s.objects = [o for o in s.objects if o.index not in flat]
        total += len(s.objects)
        found += s.detected
        fps += len(s.false_positives)
        fam = meta["key"].split("/")[0]
        g = (
            fam
            if not fam.startswith(("single", "multi"))
            else ("occluded" if meta.get("occlusion") else "open")
        )
        groups.setdefault(g, [0, 0])
        groups[g][0] += s.detected
        groups[g][1] += len(s.objects)
        if args.baselines:
            from camproj.trials.detection_study import baseline_arms

            T = np.asarray(meta["T_table_w"])
            for arm, r in baseline_arms(frame, cal, T, meta["truth"], meta["key"], params).items():
                t = arms.setdefault(arm, {}).setdefault(g, [0, 0, 0])
                t[0] += r["detected_strict"]
                t[1] += len(meta["truth"]["objects"])
                t[2] += r["false_positives_strict"]
        if args.verbose:
            names = {t["index"]: t["name"] for t in meta["truth"]["objects"]}
            for o in s.objects:
                if not o.detected:
                    print(f"{f.stem} {meta['key']} {names[o.index]}: {o.reason}")
    print(json.dumps({"params": kw, "detected": found, "objects": total,
                      "rate": round(100 * found / max(total, 1), 1), "false_positives": fps,
                      "distractors_numbered": numbered,
                      "groups": groups, "arms": arms}))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("capture")
    c.add_argument("--study", default="single")
    c.add_argument("--objects")
    c.add_argument("--seed", type=int, default=2)
    c.add_argument("--repeats", type=int, default=1)
    c.add_argument("--limit", type=int)
    c.add_argument("--scenes", type=int, default=5, help="family: scenes per family")
    c.add_argument("--tune", action="store_true", help="family: the tuning scenes (20000...)")
    c.add_argument("--out", required=True)
    s = sub.add_parser("score")
    s.add_argument("cases")
    s.add_argument("--param", action="append", default=[], help="DetectionParams name=value")
    s.add_argument("--verbose", action="store_true")
    s.add_argument(
        "--baselines", action="store_true", help="also the trivial, Open3D, depth-only arms"
    )
    args = ap.parse_args()
    {"capture": capture, "score": score}[args.cmd](args)


if __name__ == "__main__":
    main()
