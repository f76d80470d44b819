"""The ``camproj`` command.

Bad input (a malformed scene file, an unreadable pattern) prints one line naming the
field at fault and exits with status 2; nothing is written in that case.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import sys
from pathlib import Path

from camproj.errors import CamprojError, InputError

EXIT_INPUT = 2
CAL_HELP = (
    "calibration.json or a folder of `camproj calibrate` (default: the rig's cache, "
    "calibrated on the empty table first if empty)"
)


def cmd_render(args: argparse.Namespace) -> int:
    from camproj.app.render import render_scene

    meta = render_scene(
        args.scene, Path(args.out), args.pattern, record=args.record, sensors=args.sensors
    )
    print(f"rendered {meta['scene']} with {meta['renderer']} renderer, {meta['sensors']} "
          f"sensors, into {args.out}")  # fmt: skip
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job on the built-in default scene (:func:`camproj.app.demo.run_demo`)."""
    from camproj.app.demo import run_demo

    return run_demo(Path(args.out), args.scene, args.select, sensors=args.sensors)


def _load_scene_arg(path: str | None) -> object:
    from camproj.scenes import default_scene_path
    from camproj.sim.scene import load_scene

    return load_scene(path or default_scene_path())


def _setup(args: argparse.Namespace, scene: object, hand_eye: bool = False) -> object:
    """The rig's set-up (:func:`camproj.app.setup.rig_setup`): ``--calibration PATH`` (a
    calibration.json or a folder), else the rig's cache, calibrating on the empty table
    first if there is none."""
    from camproj.app.setup import rig_setup

    return rig_setup(scene, args.calibration or None, hand_eye=hand_eye, sensors=args.sensors)


def _calibration(args: argparse.Namespace, scene: object) -> object:
    return _setup(args, scene).calibration


def cmd_calibrate(args: argparse.Namespace) -> int:
    from camproj.app.setup import calibrate_command

    folder, errors = calibrate_command(
        _load_scene_arg(args.scene), Path(args.out) if args.out else None, views=args.views,
        seed=args.seed, keep_objects=args.keep_objects, sensors=args.sensors,
    )  # fmt: skip
    print(f"wrote {folder / 'calibration.json'}")
    for k, v in errors.items():
        print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
    return 0


def _recorded_input(args: argparse.Namespace) -> str | None:
    """Which recorded input ``detect`` got (``pair``, ``pcd``, ``frames``), None for a
    scene; one line naming the option at fault for a mix or a missing part."""
    pair = [args.rgb, args.depth, args.intrinsics]
    modes = [m for m, on in (("pair", any(pair)), ("pcd", args.pcd), ("frames", args.frames),
                             ("bag", args.bag), ("realsense", args.realsense)) if on]  # fmt: skip
    if args.serial and not args.realsense:
        raise InputError("--serial", "picks the camera of --realsense: only with it")
    if len(modes) > 1 or (modes and args.scene):
        field = "--" + (modes[1] if len(modes) > 1 else "scene")
        raise InputError(
            field,
            "give one input: --scene, --rgb/--depth/--intrinsics, --pcd, --frames, "
            "--bag or --realsense",
        )
    if modes and args.record:
        raise InputError("--record", "records a simulated scene's frame: only with --scene")
    if args.depth_only and args.calibration:
        raise InputError("--depth-only", "finds the plane in the depth: not with --calibration")
    if modes == ["pair"] and not all(pair):
        missing = [n for n, v in zip(("--rgb", "--depth", "--intrinsics"), pair) if not v]
        raise InputError(missing[0], "required with --rgb/--depth/--intrinsics")
    return modes[0] if modes else None


def _support_params(args: argparse.Namespace) -> object:
    from camproj.perception.support import SupportParams

    if not args.range_m > 0:
        raise InputError("--range-m", f"must be > 0, got {args.range_m}")
    return SupportParams(max_workspace_half_m=args.range_m)


def _print_objects(name: str, det: object, dets: dict) -> None:
    print(f"{name}: {len(det.objects)} objects detected in {det.timing_ms['total']:.1f} ms")
    for o in dets["objects"]:
        cut = ", cut by the image border" if o["truncated"] else ""
        if "reference_point_table" in o:
            x, y, _ = o["reference_point_table"]
            print(f"  {o['number']}: at ({x:+.3f}, {y:+.3f}) m on the table, {o['pixels']} px{cut}")
        else:
            x, y, z = o["reference_point_camera"]
            print(f"  {o['number']}: at ({x:+.3f}, {y:+.3f}, {z:+.3f}) m from the camera, "
                  f"{o['pixels']} px{cut}")  # fmt: skip


def cmd_detect(args: argparse.Namespace) -> int:
    mode = _recorded_input(args)
    if mode is not None:
        from camproj.app.recorded import detect_recorded

        for name, det, dets in detect_recorded(
            mode, args, Path(args.out), _support_params(args), rerun=args.rerun
        ):
            _print_objects(name, det, dets)
        return 0
    from camproj.app.detect import detect_scene

    scene = _load_scene_arg(args.scene)
    sp = _support_params(args) if args.depth_only else None
    cal = None if args.depth_only else _calibration(args, scene)
    det, dets = detect_scene(
        scene, cal, Path(args.out), sp, record=args.record, sensors=args.sensors,
        rerun=args.rerun,
    )  # fmt: skip
    _print_objects(scene.name, det, dets)
    return 0


def cmd_select(args: argparse.Namespace) -> int:
    from camproj.app.select import run_select
    from camproj.feedback.choice import FixedChoice, TerminalChoice

    scene = _load_scene_arg(args.scene)
    cal = _calibration(args, scene)
    source = FixedChoice(args.select) if args.select is not None else TerminalChoice()
    choice = run_select(
        scene, cal, Path(args.out), source, redetect_s=args.redetect_s, sensors=args.sensors,
        rerun=args.rerun,
    )  # fmt: skip
    if choice is None:
        print("nothing selected")
    else:
        print(f"selected {choice}")
    return 0


def cmd_grasp(args: argparse.Namespace) -> int:
    from camproj.app.grasp import GraspOptions, run_grasp

    scene = _load_scene_arg(args.scene)
    setup = _setup(args, scene, hand_eye=True)
    cal, he = setup.calibration, setup.hand_eye
    out = Path(args.out)
    opts = GraspOptions(controller=args.controller, start=args.start, start_seed=args.start_seed,
                        record=not args.no_pictures)  # fmt: skip
    if args.fault is not None:
        if not (0.0 <= args.fault_at < 1e4):
            raise InputError("--fault-at", f"must be in [0, 10000) s, got {args.fault_at}")
        opts.fault, opts.fault_at_s, opts.fault_seed = args.fault, args.fault_at, args.fault_seed
    result = run_grasp(scene, cal, he, out, args.select, opts, sensors=args.sensors,
                       rerun=args.rerun)  # fmt: skip
    if result is None:
        print("nothing selected")
        return 0
    print(json.dumps(result, indent=1))
    print(f"wrote {out / 'grasp.json'}")
    return 0 if result["success"] else 1


def _coersu_trials(args: argparse.Namespace) -> int:
    """The COERSU studies (seed 002) on the runner (trials/coersu_studies.py): resumable
    rows in ``DIR/trials.db``; ``--repeats`` is the pick study's seeds per level."""
    from camproj.app.coersu import TUNED_PARAMS
    from camproj.coersu.feature_sets import DEFAULT_FEATURE_SET
    from camproj.trials import coersu_studies as cs
    from camproj.trials.report import study_markdown
    from camproj.trials.runner import run

    out = Path(args.out)
    if args.repeats < 1:
        raise InputError("--repeats", f"must be 1 or more, got {args.repeats}")
    build = {"coersu-recognition": cs.recognition_study, "coersu-pose": cs.pose_study}
    feats = getattr(args, "coersu_features", DEFAULT_FEATURE_SET)
    if args.study == "coersu-pick":
        plan = getattr(args, "coersu_pick_plan", "full")
        study = cs.pick_study(out, dict(TUNED_PARAMS), args.seed, args.repeats, plan, feats)
    else:
        study = build[args.study](out, dict(TUNED_PARAMS), args.seed, features=feats)
    if args.limit is not None:
        study.specs = study.specs[: args.limit]
    stats = run(study, out, workers=args.workers or 1, command=_trials_command(args))
    print(study_markdown(out, args.study))
    print(f"{stats.ran} trials run, {stats.skipped} already done, in {stats.elapsed_s:.1f} s "
          f"-> {out / 'trials.db'}")  # fmt: skip
    return 0


def cmd_trials(args: argparse.Namespace) -> int:
    import os

    if args.rerun and args.study.startswith(("coersu-", "g2f-")):
        raise InputError("--rerun", f"records a trial of single, multi or grasp, not {args.study}"
                         " (record one pick with `coersu pick` / `g2f pick --rerun`)")  # fmt: skip
    if args.study.startswith("coersu-"):
        return _coersu_trials(args)
    if args.study == "faults":
        from camproj.trials.fault_study import run_fault_study

        return run_fault_study(Path(args.out), args.repeats, args.calibration)

    from camproj.trials.report import study_markdown
    from camproj.trials.studies import Options, run_named

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", f"must be at least 1, got {args.workers}")
    if args.study.startswith("g2f-"):
        return _g2f_trials(args)
    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://")):
        raise InputError("--scheduler", f"expected tcp://HOST:PORT, got {args.scheduler!r}")
    options = Options(
        repeats=args.repeats,
        objects=args.objects.split(",") if args.objects else None,
        seed=args.seed,
        limit=args.limit,
        controllers=tuple(args.controllers.split(",")),
        scenes=args.scenes,
        starts=tuple(m for m in args.starts.split(",") if m),
        hard_starts=args.hard_starts,
        clutter=args.clutter,
        sensors=args.sensors or "realistic",
        noise_levels=_noise_levels(args.noise_levels),
        ideal_components=tuple(c for c in (args.ideal_components or "").split(",") if c),
    )
    options = _ablation_options(args, options)
    if args.rerun:
        from camproj.trials.one import record_trial

        res = record_trial(args.study, Path(args.out), options, args.calibration,
                           args.rerun_trial, args.rerun)  # fmt: skip
        print(json.dumps({k: res.get(k) for k in ("key", "index", "success", "failure_reason")}))
        print(f"wrote {args.rerun} (trial {res['index']} of {args.study}; not in trials.db)")
        return 0
    stats = run_named(
        args.study,
        Path(args.out),
        options,
        calibration=args.calibration,
        workers=args.workers or os.cpu_count() or 1,
        scheduler=args.scheduler,
        command=_trials_command(args),
    )
    print(study_markdown(Path(args.out), args.study))
    print(f"{stats.ran} trials run, {stats.skipped} already done, in {stats.elapsed_s:.1f} s "
          f"-> {Path(args.out) / 'trials.db'}")  # fmt: skip
    return 0


def _ablation_options(args: argparse.Namespace, options: object) -> object:
    """``--families``, ``--thresholds`` and ``--saliency-threshold`` of the ablation study."""
    import dataclasses

    def floats(text: str | None, flag: str) -> list[float] | None:
        if not text:
            return None
        try:
            return [float(v) for v in text.split(",")]
        except ValueError:
            raise InputError(flag, f"expected comma-separated numbers, got {text!r}") from None

    gate = {}
    if args.gate:
        if args.gate not in ("pixels", "regions", "grow"):
            raise InputError("--gate", f"expected pixels, regions or grow, got {args.gate!r}")
        gate["saliency_gate"] = args.gate
    if args.salient_fraction is not None:
        if not 0 <= args.salient_fraction <= 1:
            raise InputError("--salient-fraction", f"expected [0, 1], got {args.salient_fraction}")
        gate["region_salient_fraction"] = args.salient_fraction
    return dataclasses.replace(
        options,
        families=args.families.split(",") if args.families else None,
        thresholds=floats(args.thresholds, "--thresholds"),
        saliency_threshold=args.saliency_threshold,
        gate=gate or None,
        fractions=floats(args.fractions, "--fractions"),
    )


def _noise_levels(text: str) -> tuple:
    """``--noise-levels``: comma-separated numbers >= 0."""
    import math

    try:
        levels = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise InputError("--noise-levels", f"expected numbers like 0,1,2,4, got {text!r}") from None
    if not levels or any(not (math.isfinite(x) and x >= 0) for x in levels):
        raise InputError("--noise-levels", f"expected numbers >= 0, got {text!r}")
    return levels


def _g2f_trials(args: argparse.Namespace) -> int:
    """``camproj trials g2f-pick``: the seed-003 end-to-end study (trials/g2f_study.py);
    ``g2f-stereo``, ``g2f-recognition``: its vision studies (trials/g2f_studies.py)."""
    from camproj.trials.g2f_study import g2f_pick_study
    from camproj.trials.report import study_markdown
    from camproj.trials.runner import run

    if args.study == "g2f-stereo":
        from camproj.trials.g2f_studies import g2f_stereo_study

        study = g2f_stereo_study(Path(args.out), repeats=args.repeats, seed=args.seed,
                                 frames=args.g2f_frames,
                                 stereo_error_scale=args.g2f_stereo_error)  # fmt: skip
    elif args.study == "g2f-recognition":
        from camproj.trials.g2f_studies import g2f_recognition_study

        study = g2f_recognition_study(Path(args.out), objects=args.g2f_db_objects,
                                      distractors=args.g2f_distractors, views=args.g2f_views,
                                      unknown=args.g2f_unknown, seed=args.seed)  # fmt: skip
    else:
        study = g2f_pick_study(Path(args.out), objects=args.g2f_objects, starts=args.g2f_starts,
                               seed=args.seed,
                               fov_switching=not args.g2f_no_fov_switching)  # fmt: skip
    if args.limit:
        study.specs = study.specs[: args.limit]
    stats = run(study, Path(args.out), workers=args.workers or 1, command=_trials_command(args))
    print(study_markdown(Path(args.out), args.study))
    print(f"{stats.ran} trials run, {stats.skipped} already done, in {stats.elapsed_s:.1f} s")
    return 0


def _trials_command(args: argparse.Namespace) -> str:
    """The ``camproj trials`` command line that ``args`` stands for (kept in ``runs``)."""
    opts = [
        f"--{k.replace('_', '-')} {v}"
        for k, v in sorted(vars(args).items())
        if k not in ("func", "command", "verbose", "quiet", "study") and v is not None
    ]
    return " ".join(["camproj trials", args.study, *opts])


def cmd_report(args: argparse.Namespace) -> int:
    from camproj.trials.report import write_report

    print(f"wrote {write_report(Path(args.dir))}")
    return 0


def cmd_defects(args: argparse.Namespace) -> int:
    from camproj.trials.defect_study import run_defect_study

    if args.scenes < 1:
        raise InputError("--scenes", f"must be >= 1, got {args.scenes}")
    print(run_defect_study(
        Path(args.out), n_scenes=args.scenes, seed=args.seed, sensors=args.sensors
    ))  # fmt: skip
    return 0


def cmd_scene(args: argparse.Namespace) -> int:
    from camproj.sim.generator import generate_scene
    from camproj.sim.scene import save_scene

    scene = generate_scene(args.seed, kind=args.kind, occlusion=args.occlusion)
    if args.out == "-":
        from camproj.sim.scene import scene_to_dict

        print(json.dumps(scene_to_dict(scene), indent=1))
    else:
        save_scene(scene, args.out)
        print(f"wrote {args.out}: {scene.name}, {len(scene.objects)} objects")
    return 0


def cmd_check_scene(args: argparse.Namespace) -> int:
    from camproj.sim.scene import load_scene

    scene = load_scene(args.scene)
    print(f"{args.scene}: ok ({scene.name}, {len(scene.objects)} objects)")
    return 0


def _sensors_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--sensors", choices=["realistic", "ideal"],
        help="the simulated rig's sensor and actuator models (docs/rig.md): realistic "
        "(noise, distortion, latency, lag) or ideal (exact) [the scene's, else realistic]",
    )  # fmt: skip


def _rerun_arg(parser: argparse.ArgumentParser, what: str = "the run") -> None:
    parser.add_argument("--rerun", metavar="FILE.rrd",
                        help=f"also write a 3-D recording of {what} (open it with "
                        "`rerun FILE.rrd`; needs camproj[rerun])")  # fmt: skip


def cmd_coersu(args: argparse.Namespace) -> int:
    """``camproj coersu tune|train|classify|pick`` (seed 002; docs/coersu.md)."""
    from camproj.app import coersu as ac

    out = Path(args.out)
    if args.action == "tune":
        res = ac.run_tune(out, pop=args.pop, gens=args.gens, images=args.images, seed=args.seed)
        print(json.dumps(res, indent=1))
        return 0
    params = ac.load_params(args.params)
    if args.action == "train":
        out.mkdir(parents=True, exist_ok=True)
        store = ac.train_prototypes(params, seed=args.seed, features=args.coersu_features)
        store.save(out / "prototypes.json")
        print(f"wrote {out / 'prototypes.json'} ({len(store.names)} prototypes)")
        return 0
    scene = args.scene or str(ac.DEFAULT_SCENE)
    ac.load_coersu_scene(scene)  # bad input exits 2 before any work
    err = ac.parse_camera_error(args.camera_error)
    if args.action == "pick":
        target = ac.parse_target(args.target)
    store = ac.load_store(args.prototypes, params, args.coersu_features)
    if args.action == "classify":
        res = ac.classify_scene(scene, out, store, params, err, args.seed, rerun=args.rerun)
        for o in res["objects"]:
            print(f"{o['label']:>9} at {o['centroid_px'][0]:.0f},{o['centroid_px'][1]:.0f} px")
        return 0
    res = ac.run_pick(scene, target, out, store, params, err, args.seed, rerun=args.rerun)
    print(json.dumps({k: res[k] for k in ("success", "label", "true_label", "xy_error_m",
                                          "yaw_error_deg", "frames", "failure")}))  # fmt: skip
    print(f"wrote {out / 'pick.json'}")
    return 0 if res["success"] else 1


def cmd_g2f(args: argparse.Namespace) -> int:
    """Seed 003 (gross-to-fine stereo servoing): ``build-db`` and ``pick``."""
    from camproj.app import g2f

    if args.g2f_command == "build-db":
        info = g2f.build_db(
            Path(args.out), n_objects=args.objects, n_distractors=args.distractors, k=args.k,
            levels=args.levels,
        )  # fmt: skip
        print(f"wrote {args.out}: {info['n_templates']} templates, {info['tree_nodes']} tree "
              f"nodes, tree built in {info['tree_build_s']:.1f} s")  # fmt: skip
        return 0
    rec = g2f.pick(args.scene, Path(args.out), poi=args.poi, select=args.select,
                   db_dir=Path(args.db) if args.db else None, rerun=args.rerun)  # fmt: skip
    print(f"g2f pick: success={rec['success']} recognised={rec.get('recognised')} "
          f"true_label={rec.get('true_label')} failure={rec.get('failure')} -> "
          f"{Path(args.out) / 'g2f.json'}")  # fmt: skip
    return 0


def build_parser() -> argparse.ArgumentParser:
    from camproj.coersu.feature_sets import DEFAULT_FEATURE_SET, FEATURE_SETS

    p = argparse.ArgumentParser(
        prog="camproj",
        description="RGB-D camera-projector feedback and SIPVS grasping on a simulated rig.",
    )
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="log what runs (renderer, timings); -vv: debug detail")  # fmt: skip
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print errors only (no summaries, no progress bars)")  # fmt: skip
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "render", help="render a scene's Kinect and wrist views with a projected pattern"
    )
    r.add_argument("--scene", help="scene JSON file (default: the built-in default scene)")
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument(
        "--pattern", default="checkerboard",
        help="checkerboard | white | none | FILE.png (resized to the projector) [checkerboard]",
    )  # fmt: skip
    r.add_argument("--record", metavar="DIR",
                   help="also write the Kinect frame as DIR/0000_rgb.png, 0000_depth.png, "
                   "intrinsics.json (the layout detect --frames reads)")  # fmt: skip
    _sensors_arg(r)
    r.set_defaults(func=cmd_render)

    d = sub.add_parser("demo", help="run the main job on the built-in default scene")
    d.add_argument("--out", default="out/demo", help="output directory [out/demo]")
    d.add_argument("--scene", help="another scene file instead of the default")
    d.add_argument(
        "--select",
        type=int,
        default=4,
        help="the object to select [4; 1, the mug, is refused as too wide]",
    )
    _sensors_arg(d)
    d.set_defaults(func=cmd_demo)

    s = sub.add_parser("scene", help="generate a valid scene file from an integer seed")
    s.add_argument("--seed", type=int, required=True, help="integer seed")
    s.add_argument("--kind", choices=["single", "multi"], default="multi", help="[multi]")
    occ = s.add_mutually_exclusive_group()
    occ.add_argument("--occlusion", dest="occlusion", action="store_true", default=None,
                     help="multi: at least one pair of objects hides one another")  # fmt: skip
    occ.add_argument("--no-occlusion", dest="occlusion", action="store_false",
                     help="multi: objects kept apart")  # fmt: skip
    s.add_argument("--out", default="-", help="output file, - for standard output [-]")
    s.set_defaults(func=cmd_scene)

    cal = sub.add_parser(
        "calibrate", help="calibrate the Kinect, the projector and the table plane"
    )
    cal.add_argument(
        "--out",
        help="output directory (calibration.json, hand_eye_*.json) "
        "[the rig's cache: $CAMPROJ_CACHE or ~/.cache/camproj, per rig]",
    )
    cal.add_argument("--scene", help="scene whose rig to calibrate (its objects are removed)")
    cal.add_argument("--keep-objects", action="store_true", help="calibrate with the objects there")
    cal.add_argument("--views", type=int, default=12, help="board views for the Kinect [12]")
    cal.add_argument("--seed", type=int, default=0, help="seed of the board poses [0]")
    _sensors_arg(cal)
    cal.set_defaults(func=cmd_calibrate)

    det = sub.add_parser(
        "detect", help="detect the salient objects of a scene or a recording (seed Sec. 3.3-3.4)"
    )
    det.add_argument("--scene", help="scene JSON file (default: the built-in default scene)")
    det.add_argument("--out", required=True, help="output directory")
    det.add_argument("--calibration", help=CAL_HELP)
    det.add_argument("--rgb", help="recorded colour PNG (8-bit)")
    det.add_argument("--depth", help="recorded registered depth PNG (16-bit mm, 0 = no reading)")
    det.add_argument("--intrinsics", help="intrinsics JSON of --rgb/--depth")
    det.add_argument("--pcd", help="organized PCD cloud with colour (ascii/binary/compressed)")
    det.add_argument("--frames", help="directory of NNNN_rgb.png/NNNN_depth.png + intrinsics.json")
    det.add_argument("--bag", help="RealSense recording (.bag or .db3): depth aligned to colour")
    det.add_argument("--realsense", action="store_true", help="a live Intel RealSense camera")
    det.add_argument("--serial", help="--realsense: the camera's serial number [the first]")
    det.add_argument(
        "--count",
        type=int,
        default=1,
        help="--bag, --realsense: frames to detect (more than 1: OUT/NNNN/) [1]",
    )
    det.add_argument("--depth-only", action="store_true",
                     help="scene: the support plane from depth, as for recordings")  # fmt: skip
    det.add_argument("--range-m", type=float, default=0.35,
                     help="recordings: the workspace's half-size on the support plane, "
                     "beyond it is background [0.35]")  # fmt: skip
    det.add_argument("--record", metavar="DIR", help="scene: also record the frame into DIR")
    _rerun_arg(det)
    _sensors_arg(det)
    det.set_defaults(func=cmd_detect)

    sel = sub.add_parser("select", help="project numbers and ask which object to grasp")
    sel.add_argument("--scene", help="scene JSON file (default: the built-in default scene)")
    sel.add_argument("--out", required=True, help="output directory")
    sel.add_argument("--calibration", help=CAL_HELP)
    sel.add_argument("--select", type=int, help="answer N without asking")
    sel.add_argument(
        "--redetect-s", type=float, default=2.0, help="re-detect every S seconds while waiting [2]"
    )
    _sensors_arg(sel)
    _rerun_arg(sel)
    sel.set_defaults(func=cmd_select)

    g = sub.add_parser("grasp", help="select an object and grasp it by visual servoing (Sec. 4)")
    g.add_argument("--scene", help="scene JSON file (default: the built-in default scene)")
    g.add_argument("--out", required=True, help="output directory")
    g.add_argument("--select", type=int, required=True, help="the object's number")
    g.add_argument("--controller", choices=["sipvs", "ibvs", "pbvs"], default="sipvs",
                   help="control law [sipvs]")  # fmt: skip
    g.add_argument(
        "--start", choices=["ready", "random", "backoff"], default="ready",
        help="ready: from the arm's ready pose (a gross motion to a viewpoint, then the "
        "servo); random: a hard start around the goal drawn from --start-seed; backoff: the "
        "goal backed off 12 cm (perturbed by --start-seed > 0) [ready]",
    )  # fmt: skip
    g.add_argument("--start-seed", type=int, default=0, help="which hard start [0]")
    g.add_argument("--calibration", help=CAL_HELP)
    g.add_argument("--no-pictures", action="store_true", help="grasp.json and servo.csv only")
    g.add_argument(
        "--fault",
        choices=["person", "object-moved", "kinect-blocked", "wrist-black", "wrist-frozen",
                 "encoder-jump"],
        help="inject a fault into the simulated grasp (docs/reliability.md)",
    )  # fmt: skip
    g.add_argument("--fault-at", type=float, default=3.0,
                   help="when the fault starts, s after the trial starts [3]")  # fmt: skip
    g.add_argument("--fault-seed", type=int, default=0, help="the fault's draw [0]")
    _sensors_arg(g)
    _rerun_arg(g)
    g.set_defaults(func=cmd_grasp)

    tr = sub.add_parser("trials", help="run a study of the seed's Sec. 5 (resumable)")
    tr.add_argument(
        "study",
        choices=["single", "multi", "patterns", "grasp", "residual", "coersu-recognition",
                 "coersu-pose", "coersu-pick", "g2f-stereo", "g2f-recognition", "g2f-pick",
                 "faults", "ablation", "ablation-tune"],
        help="single- or multi-object detection (Sec. 5.2), the patterns' placement, or "
        "grasping (Sec. 5.3); faults: each fault of docs/reliability.md injected into "
        "--repeats grasps (fault seeds 0..)",
    )  # fmt: skip
    tr.add_argument("--out", required=True, help="study folder (trials.db; a rerun resumes)")
    tr.add_argument("--limit", type=int, help="run at most the first N trials of the plan")
    tr.add_argument("--repeats", type=int, default=3, help="repeats per pose or scene [3]")
    tr.add_argument(
        "--objects",
        help="single, multi, grasp: library, novel (random_urdfs 600-699), novel-tune (700-999), "
        "all, or comma-separated names [single: the 20 default; multi: the library]",
    )
    tr.add_argument("--seed", type=int, default=0, help="study seed [0]")
    tr.add_argument("--coersu-features", choices=list(FEATURE_SETS), default=DEFAULT_FEATURE_SET,
                    help="coersu-recognition/-pose/-pick: the seed's 7 features, solidity, Hu's "
                    "phi3 and the head's width ratio (width), the same without the ratio "
                    "(extended), or seed 002's 7 alone (seed) "
                    f"[{DEFAULT_FEATURE_SET}]")  # fmt: skip
    tr.add_argument("--coersu-pick-plan", choices=["full", "rvs5"], default="full",
                    help="coersu-pick: every level, mode and verification (full), or only "
                    "the relative-servoing picks up to 5 cm / 5 degrees, distinct (rvs5) "
                    "[full]")  # fmt: skip
    tr.add_argument("--calibration", help=CAL_HELP)
    tr.add_argument("--controllers", default="sipvs,ibvs,pbvs",
                    help="grasp: control laws to compare [sipvs,ibvs,pbvs]")  # fmt: skip
    tr.add_argument("--scenes", type=int, default=10, help="grasp: generated scenes [10]")
    tr.add_argument("--starts", default="ready",
                    help="grasp: start modes, ready (the arm's ready pose) and/or random "
                    "(hard starts around the goal) [ready]")  # fmt: skip
    tr.add_argument(
        "--hard-starts",
        type=int,
        default=3,
        help="grasp: hard starts per scene with --starts random [3]",
    )
    tr.add_argument(
        "--clutter", action="store_true", help="grasp: scenes with an occluding pair (2-8 mm apart)"
    )
    tr.add_argument(
        "--noise-levels",
        default="0,1,2,4",
        help="residual: colour noise levels, x the default cameras' [0,1,2,4]",
    )
    tr.add_argument("--ideal-components",
                    help="residual: instead of the noise levels, each of these realistic models "
                    "made ideal one at a time (latency, motion_blur, wrist_distortion, "
                    "joint_lag, joint_offsets, encoder_noise), beside the realistic rig",
                    )  # fmt: skip
    tr.add_argument("--g2f-objects", type=int, default=4, help="g2f-pick: labelled boxes [4]")
    tr.add_argument("--g2f-starts", type=int, default=1, help="g2f-pick: start poses [1]")
    tr.add_argument("--g2f-frames", type=int, default=2,
                    help="g2f-stereo: decomposition views per trial [2]")  # fmt: skip
    tr.add_argument("--g2f-stereo-error", type=float, default=1.0,
                    help="g2f-stereo: x the injected stereo-extrinsic error [1]")  # fmt: skip
    tr.add_argument("--g2f-db-objects", type=int, default=50,
                    help="g2f-recognition: boxes in the database [50]")  # fmt: skip
    tr.add_argument("--g2f-distractors", type=int, default=1000,
                    help="g2f-recognition: distractor templates [1000]")  # fmt: skip
    tr.add_argument("--g2f-views", type=int, default=2,
                    help="g2f-recognition: query views per object [2]")  # fmt: skip
    tr.add_argument("--g2f-unknown", type=int, default=25,
                    help="g2f-recognition: boxes in no template [25]")  # fmt: skip
    tr.add_argument("--g2f-no-fov-switching", action="store_true",
                    help="g2f-pick: the trials without the field-of-view switching")  # fmt: skip
    tr.add_argument("--families", help="ablation: scene families, comma-separated [all]")
    tr.add_argument("--thresholds", help="ablation-tune: saliency thresholds to compare")
    tr.add_argument("--fractions", help="ablation-tune: region-gate salient fractions to compare")
    tr.add_argument("--gate", help="ablation: pixels or regions [DetectionParams.saliency_gate]")
    tr.add_argument("--salient-fraction", type=float, help="ablation: region-gate fraction")
    tr.add_argument(
        "--saliency-threshold", type=float, help="ablation: the detector's saliency threshold"
    )
    tr.add_argument("--workers", type=int, help="local worker processes [all cores]")
    tr.add_argument("--scheduler", help="tcp://HOST:PORT of a Dask distributed scheduler")
    _sensors_arg(tr)
    _rerun_arg(tr, "one trial instead of the study (single, multi, grasp)")
    tr.add_argument("--rerun-trial", type=int, default=0, metavar="N",
                    help="with --rerun: which trial of the plan, from 0 [0]")  # fmt: skip
    tr.set_defaults(func=cmd_trials)

    df = sub.add_parser(
        "defects", help="detection on clean vs defective recorded depth (docs/recorded.md)"
    )
    df.add_argument("--out", required=True, help="output directory")
    df.add_argument("--scenes", type=int, default=20, help="generated scenes [20]")
    df.add_argument("--seed", type=int, default=0, help="study seed [0]")
    _sensors_arg(df)
    df.set_defaults(func=cmd_defects)

    rep = sub.add_parser("report", help="write DIR/report.md and plots from a study folder")
    rep.add_argument("dir", help="study folder (with trials.db)")
    rep.set_defaults(func=cmd_report)

    cs = sub.add_parser("coersu", help="seed 002's COERSU system: tune, train, classify, pick")
    cs.add_argument("action", choices=["tune", "train", "classify", "pick"])
    cs.add_argument("--out", required=True, help="output directory")
    cs.add_argument("--scene", help="COERSU scene JSON [scenes/coersu.json]")
    cs.add_argument("--target", default="0", help="pick: class name or region index N [0]")
    cs.add_argument("--camera-error", default="3,3", help="rough camera pose error CM,DEG [3,3]")
    cs.add_argument("--params", help="segmentation params.json [the shipped tuned ones]")
    cs.add_argument("--prototypes", help="prototypes.json of train [train first]")
    cs.add_argument("--pop", type=int, default=20, help="tune: population [20]")
    cs.add_argument("--gens", type=int, default=30, help="tune: generations [30]")
    cs.add_argument("--images", type=int, default=10, help="tune: ground-truth views [10]")
    cs.add_argument("--seed", type=int, default=0, help="seed (tuner, camera error) [0]")
    cs.add_argument("--coersu-features", "--features", dest="coersu_features",
                    choices=list(FEATURE_SETS), default=DEFAULT_FEATURE_SET,
                    help="train: the features of the prototypes; classify, pick: those the "
                    "--prototypes must hold: width (the seed's 7, solidity, Hu's phi3, the "
                    "head's width ratio), extended (without the ratio) or seed (seed 002's 7) "
                    f"[{DEFAULT_FEATURE_SET}]")  # fmt: skip
    _rerun_arg(cs, "classify or pick")
    cs.set_defaults(func=cmd_coersu)

    gf = sub.add_parser("g2f", help="seed 003: gross-to-fine stereo servoing (docs/g2f.md)")
    gsub = gf.add_subparsers(dest="g2f_command", required=True, metavar="G2F_COMMAND")
    bd = gsub.add_parser("build-db", help="render templates, add distractors, build the tree")
    bd.add_argument("--out", required=True, help="database folder")
    bd.add_argument("--objects", type=int, default=4, help="labelled boxes [4]")
    bd.add_argument("--distractors", type=int, default=100, help="distractor images [100]")
    bd.add_argument("--k", type=int, default=10, help="tree branching [10]")
    bd.add_argument("--levels", type=int, default=4, help="tree depth [4]")
    pk = gsub.add_parser("pick", help="point at an object; gross motion, recognition, fine "
                         "motion, grasp")  # fmt: skip
    pk.add_argument("--scene", default=None,
                    help="g2f scene JSON [camproj/scenes/g2f-default.json]")  # fmt: skip
    sel_g = pk.add_mutually_exclusive_group(required=True)
    sel_g.add_argument("--poi", help="U,V: the point of interest in the left image (px)")
    sel_g.add_argument("--select", type=int, help="N: the N-th proposed object, left to right")
    pk.add_argument("--db", help="database folder (default: build one into OUT/db)")
    pk.add_argument("--out", required=True, help="output directory")
    _rerun_arg(pk)
    gf.set_defaults(func=cmd_g2f)

    c = sub.add_parser("check-scene", help="validate a scene file (exit 2 with the field at fault)")
    c.add_argument("scene", help="scene JSON file")
    c.set_defaults(func=cmd_check_scene)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.quiet and args.verbose:
        parser.error("--quiet and --verbose: give one of them")
    level = logging.ERROR if args.quiet else (logging.WARNING, logging.INFO)[min(args.verbose, 1)]
    logging.basicConfig(level=logging.DEBUG if args.verbose > 1 else level,
                        format="%(name)s: %(message)s")  # fmt: skip
    if args.quiet and not (args.command == "scene" and args.out == "-"):  # data, not chatter
        with open(os.devnull, "w") as null, contextlib.redirect_stdout(null):
            return _run(args)
    return _run(args)


def _run(args: argparse.Namespace) -> int:
    """The command, its bad input as one line on stderr and exit status 2."""
    try:
        if getattr(args, "rerun", None):
            from camproj.app.recording import check_path

            check_path(args.rerun)
        return int(args.func(args) or 0)
    except InputError as e:
        print(f"camproj {args.command}: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except CamprojError as e:  # a named failure (calibration not possible, ...)
        print(f"camproj {args.command}: failed: {e}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())
