"""Where one grasp trial spends its time: render, sensor models, perception, control,
physics, planning, grading (issue #18 item 5).

    python bench/grasp_profile.py [--scene-seed 7000] [--start ready|random]
                                  [--controller sipvs] [--start-seed 0] [--json FILE]
                                  [--record DIR]

Runs one trial of the grasp study (:func:`camproj.trials.grasp_study.grasp_trial`, the
rig's cached calibrations, realistic sensors) with the functions below wrapped by
timers; each wall-clock interval goes to the innermost wrapped function's category
(exclusive time), so the shares add up to the trial. The per-control-step figures divide
by the servo's steps plus the motion's ticks (both at the 20 Hz control rate). The
control law plus tracking (pose estimate, law, KLT, re-centring on the dots) is timed
per servo step on its own: the issue's bound is 1 ms. Timings are printed, never
asserted. ``--record DIR`` saves the inputs of the tracking step's two Python parts at
servo step ``RECORD_STEP`` (``servo_step.png``: the grey wrist view ``recentre_on_dots``
got; ``servo_step.json``: its points and radii, and the pose estimator's state and
arguments before its update): the recorded inputs of the bench entry
``servo_tracking_step`` (bench/entries_servo.py, bench/data/).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

# (module, attribute path, category)
TARGETS = [
    ("camproj.sim.render", "Renderer.render", "render (OpenGL)"),
    ("camproj.sim.render", "Renderer.render_depth", "render (OpenGL)"),
    ("camproj.sim.light", "ProjectorLight.composite", "projector light"),
    ("camproj.sim.light", "ProjectorLight.optical_bitmap", "projector optics"),
    ("camproj.sim.sensors", "ColourSensor.distort", "camera model"),
    ("camproj.sim.sensors", "ColourSensor.expose", "camera model"),
    ("camproj.sim.devices", "motion_blur", "camera model"),
    ("camproj.sim.world", "SimWorld.step", "physics"),
    ("camproj.sim.world", "SimWorld.hold_arm", "physics"),
    ("camproj.sim.sensors", "JointTracker.step", "physics"),
    ("camproj.sim.devices", "SimArm.joint_positions", "arm model (encoders, FK, J)"),
    ("camproj.sim.devices", "SimArm.hand_pose", "arm model (encoders, FK, J)"),
    ("camproj.sim.devices", "SimArm.jacobian", "arm model (encoders, FK, J)"),
    ("camproj.sim.devices", "SimArm.contact_links", "arm model (encoders, FK, J)"),
    ("camproj.sim.devices", "SimArm.inverse_kinematics", "planning (IK)"),
    ("camproj.feedback.round", "feedback_round", "detection + patterns (Kinect)"),
    ("camproj.servo.loop", "locate_arrow", "perception (arrow, dots)"),
    ("camproj.servo.loop", "find_dots", "perception (arrow, dots)"),
    ("camproj.servo.loop", "dots_fully_lit", "perception (arrow, dots)"),
    ("camproj.servo.loop", "fitted_arrows", "planning (goal, arrow)"),
    ("camproj.servo.loop", "recentre_on_dots", "tracking (KLT, dots)"),
    ("camproj._core", "klt_track", "tracking (KLT, dots)"),
    ("camproj.servo.pose", "PoseEstimator.update", "control law + pose"),
    ("camproj.servo.motion", "ArmMotion.apply", "control (twist to joints)"),
    ("camproj.servo.motion", "ArmMotion.move_joints", "control (twist to joints)"),
    ("camproj.servo.motion", "ArmMotion.tool_to", "control (twist to joints)"),
    ("camproj.servo.motion", "ArmMotion._ticked", "control (twist to joints)"),
    ("camproj.eval.grasp", "GraspTruth.on_step", "grading (truth)"),
    ("camproj.eval.grasp", "GraspTruth.on_tick", "grading (truth)"),
    ("camproj.eval.grasp", "GraspTruth.for_detection", "grading (truth)"),
]
# (module, attribute path, consumer): inclusive CPU time per consumer, beside the
# exclusive categories (who asked for the renders and sensor models above)
CONSUMERS = [
    ("camproj.sim.devices", "SimWristCamera.capture", "wrist camera frames"),
    ("camproj.sim.devices", "SimKinect.capture", "Kinect frames"),
    ("camproj.sim.devices", "SimKinect.capture_depth", "Kinect depth-only frames (the watch)"),
    ("camproj.servo.safety", "KinectWatch.check", "safety monitor (Kinect watch check)"),
    ("camproj.servo.safety", "FaultMonitor.wrist_frame", "safety monitor (wrist frames)"),
    ("camproj.servo.loop", "servo_to_goal", "servo_to_goal (plan, gross motion, servo)"),
    ("camproj.servo.motion", "ArmMotion.move_joints", "gross joint motions"),
    ("camproj.servo.deliver", "grasp_and_deliver", "grasp_and_deliver (after the servo)"),
    ("camproj.servo.approach", "choose_approach", "choose_approach"),
    ("camproj.feedback.round", "feedback_round", "feedback_round (detect, number)"),
    ("camproj.eval.grasp", "GraspTruth.for_detection", "grading set-up"),
]
TRACKING = ("recentre_on_dots", "klt_track", "PoseEstimator.update", "law")
RECORD_STEP = 20  # the servo step whose tracking inputs --record saves (0-based)


class Timers:
    def __init__(self) -> None:
        self.excl = defaultdict(float)
        self.cpu = defaultdict(float)  # exclusive process CPU time (all threads)
        self.calls = defaultdict(int)
        self.by_name = defaultdict(float)  # inclusive, per wrapped name
        self.consumers = defaultdict(float)  # inclusive CPU per consumer (CONSUMERS)
        self.consumer_calls = defaultdict(int)
        self.stack: list[list] = []  # [category, wall and CPU start of the exclusive span]

    def inclusive(self, fn, name: str):
        """``fn`` timed as a whole (CPU, outermost call only: no double count on recursion)."""
        depth = [0]

        def timed(*a, **k):
            depth[0] += 1
            c0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                depth[0] -= 1
                if depth[0] == 0:
                    self.consumers[name] += time.process_time() - c0
                    self.consumer_calls[name] += 1

        return timed

    def wrap(self, fn, category: str, name: str):
        def timed(*a, **k):
            now, cnow = time.perf_counter(), time.process_time()
            if self.stack:
                top = self.stack[-1]
                self.excl[top[0]] += now - top[1]
                self.cpu[top[0]] += cnow - top[2]
            self.stack.append([category, now, cnow])
            try:
                return fn(*a, **k)
            finally:
                end, cend = time.perf_counter(), time.process_time()
                cat, t0, c0 = self.stack.pop()
                self.excl[cat] += end - t0
                self.cpu[cat] += cend - c0
                self.calls[name] += 1
                self.by_name[name] += cend - cnow
                if self.stack:
                    self.stack[-1][1], self.stack[-1][2] = end, cend

        return timed


def _patch(mod_name: str, path: str, make) -> None:
    mod = importlib.import_module(mod_name)
    owner, attr = mod, path
    if "." in path:
        cls, attr = path.split(".")
        owner = getattr(mod, cls)
    if hasattr(owner, attr):  # an older tree (a before/after comparison) may lack it
        setattr(owner, attr, make(getattr(owner, attr)))


def install(timers: Timers) -> None:
    # the consumers first: the innermost wrapper is then the exclusive one
    for mod_name, path, name in CONSUMERS:
        _patch(mod_name, path, lambda fn, name=name: timers.inclusive(fn, name))
    for mod_name, path, cat in TARGETS:
        _patch(mod_name, path, lambda fn, cat=cat, path=path: timers.wrap(fn, cat, path))
    loop = importlib.import_module("camproj.servo.loop")
    make = loop._controller

    def controller(name, gain):
        return timers.wrap(make(name, gain), "control law + pose", "law")

    loop._controller = controller


def record(out_dir: Path) -> None:
    """Save the inputs of recentre_on_dots and PoseEstimator.update at RECORD_STEP (the
    module docstring): wraps both where the servo loop calls them."""
    import cv2
    import numpy as np

    loop = importlib.import_module("camproj.servo.loop")
    pose = importlib.import_module("camproj.servo.pose")
    calls = {"recentre": 0, "update": 0}
    saved: dict = {}
    recentre, update = loop.recentre_on_dots, pose.PoseEstimator.update

    def write() -> None:
        if "recentre" in saved and "update" in saved:
            out_dir.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(out_dir / "servo_step.png"), saved["recentre"].pop("img"))
            text = json.dumps({"step": RECORD_STEP, **saved}, indent=1)
            (out_dir / "servo_step.json").write_text(text + "\n")

    def rec_recentre(img, px, radius_px, params=None, **kw):
        if calls["recentre"] == RECORD_STEP:
            saved["recentre"] = {"img": np.array(img), "px": np.asarray(px).tolist(),
                                 "radius_px": np.asarray(radius_px).tolist(),
                                 "min_peak": params.arrow.hough_threshold / 2}  # fmt: skip
            write()
        calls["recentre"] += 1
        return recentre(img, px, radius_px, params, **kw)

    def rec_update(self, px, T_a_c):
        if calls["update"] == RECORD_STEP:
            state = {k: None if v is None else np.asarray(v).tolist()
                     for k, v in vars(self).items()}  # fmt: skip
            saved["update"] = {"state": state, "px": np.asarray(px).tolist(),
                               "T_a_c": np.asarray(T_a_c).tolist()}  # fmt: skip
            write()
        calls["update"] += 1
        return update(self, px, T_a_c)

    loop.recentre_on_dots = rec_recentre
    pose.PoseEstimator.update = rec_update


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene-seed", type=int, default=7000)
    ap.add_argument("--start", default="ready")
    ap.add_argument("--start-seed", type=int, default=0)
    ap.add_argument("--controller", default="sipvs")
    ap.add_argument("--clutter", action="store_true")
    ap.add_argument(
        "--objects",
        default=None,
        help="the scene's object set, as the study's --objects (default: library)",
    )
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--record", type=Path, help="save one tracking step's inputs here")
    args = ap.parse_args()
    timers = Timers()
    if args.record:
        record(args.record)
    install(timers)
    from camproj.app.setup import rig_setup
    from camproj.sim.generator import generate_scene
    from camproj.sim.scene import scene_to_dict
    from camproj.trials.grasp_study import grasp_trial, object_pool
    from camproj.trials.runner import TrialSpec, WorkerState, study_context

    pool = object_pool(args.objects.split(",")) if args.objects else None
    if args.clutter and pool is not None:  # as the study's plan: a pair from the library
        from camproj.sim.library import library_names
        from camproj.trials.detection_study import _can_pair

        pool = pool if _can_pair(pool) else library_names() + list(pool)
    scene = generate_scene(args.scene_seed, kind="multi", occlusion=args.clutter,
                           object_names=pool)  # fmt: skip
    setup = rig_setup(scene, hand_eye=True, sensors="realistic")
    state = WorkerState(study_context(setup.calibration, sensors="realistic"))
    spec = TrialSpec("profile", args.scene_seed, 0, {
        "scene": scene_to_dict(scene), "start": args.start, "start_seed": args.start_seed,
        "controller": args.controller})  # fmt: skip
    state.rig_for(scene, args.scene_seed)  # the worker's rig, built once per study
    timers.excl.clear()
    timers.cpu.clear()
    t0, c0 = time.perf_counter(), time.process_time()
    out = grasp_trial(state, spec)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    res = out["result"]
    servo_steps = int(res.get("steps") or 0)
    physics = int(timers.calls["SimWorld.step"])
    control_steps = max(1, int(timers.calls["ArmMotion._ticked"]))  # every 50 ms period
    shares = dict(sorted(timers.cpu.items(), key=lambda kv: -kv[1]))
    shares["other (numpy glue, bookkeeping)"] = cpu - sum(timers.cpu.values())
    wall = dict(timers.excl)
    wall["other (numpy glue, bookkeeping)"] = total - sum(timers.excl.values())
    renders = timers.calls["Renderer.render"] + timers.calls["Renderer.render_depth"]
    print(f"trial: {total:.2f} s wall, {cpu:.2f} s CPU, success {out['success']} "
          f"({out['failure_reason']}), {servo_steps} servo steps, {control_steps} control "
          f"periods, {physics} physics step calls, {renders} renders")  # fmt: skip
    print(f"{'category (CPU time)':<34} {'s':>7} {'share':>6} {'ms/period':>9} {'wall s':>7}")
    for k, v in shares.items():
        print(
            f"{k:<34} {v:7.2f} {100 * v / cpu:5.1f}% {1e3 * v / control_steps:9.2f} "
            f"{wall.get(k, 0.0):7.2f}"
        )
    print(f"{'consumer (inclusive CPU)':<44} {'s':>7} {'share':>6} {'calls':>6}")
    for k, v in sorted(timers.consumers.items(), key=lambda kv: -kv[1]):
        print(f"{k:<44} {v:7.2f} {100 * v / cpu:5.1f}% {timers.consumer_calls[k]:6d}")
    track = {k: 1e3 * timers.by_name[k] / max(1, timers.calls[k]) for k in TRACKING}
    per_step = sum(track.values())
    print("control law + tracking per servo step (CPU): "
          + ", ".join(f"{k} {v:.3f} ms" for k, v in track.items())
          + f"; total {per_step:.3f} ms (issue bound: 1 ms)")  # fmt: skip
    if args.json:
        shown_args = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}
        figures = {
            "total_s": total, "cpu_s": cpu, "success": out["success"],
            "servo_steps": servo_steps, "renders": renders, "physics_calls": physics,
            "shares_cpu_s": shares, "shares_wall_s": wall, "tracking_ms": track,
            "tracking_total_ms": per_step, "args": shown_args, "result": res,
            "consumers_cpu_s": dict(timers.consumers),
            "consumer_calls": dict(timers.consumer_calls),
        }  # fmt: skip
        Path(args.json).write_text(json.dumps(figures, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
