"""``camproj grasp``: detect, number, select, servo to the arrow, grasp and hand over.

Writes into ``--out``: the selection's outputs (``select/``), ``grasp.json``,
``servo.csv`` (per control step: the camera's errors against the simulator's truth,
what the servo itself estimated, and the commanded twist), ``tool.csv`` (the tool's true
pose in the table frame and its speed at every control step from the ready pose to the
release), ``convergence.png`` (the
seed's Fig. 19 a, b), ``wrist_initial.png`` / ``wrist_final.png`` (Fig. 17 c, d: the
tracked points and the goal image's) and ``grasp.gif`` (wrist view, Kinect view).
The truth is read by :mod:`camproj.eval.grasp` only, to score.

``GraspOptions.fault`` injects a simulated fault (:mod:`camproj.sim.faults`, the harness's
only: the domain finds it from its sensors, :mod:`camproj.servo.safety`); ``grasp.json``
then records the named ``state`` the trial ended in and its ``events``
(``docs/reliability.md``).
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from camproj.app.recording import Recording, arm_links_w
from camproj.app.select import ask, record_shown, write_outputs
from camproj.calib.calibration import Calibration
from camproj.errors import InputError
from camproj.eval.grasp import GraspTruth
from camproj.feedback.bitmap import design_limits
from camproj.feedback.choice import ChoiceSource, FixedChoice
from camproj.feedback.round import Shown
from camproj.frames import inv_T
from camproj.rig.protocols import Rig
from camproj.rig.truth import Truth
from camproj.servo.approach import choose_approach
from camproj.servo.deliver import grasp_and_deliver, side_waypoints
from camproj.servo.figures import convergence_figure, mark_points, write_gif, write_png
from camproj.servo.handeye import HandEye
from camproj.servo.loop import GraspRun, servo_to_goal
from camproj.servo.motion import ArmMotion
from camproj.servo.params import DEFAULT, GraspParams
from camproj.servo.safety import KinectWatch
from camproj.sim.rig import SimRig
from camproj.sim.scene import Scene

GOAL_PX, GOAL_M, GOAL_DEG = 2.0, 0.005, 1.0  # the grasping issue's bounds
GIF_EVERY = 4  # control steps (or motion ticks) per GIF frame


START_MODES = ("ready", "random", "backoff")


@dataclass
class GraspOptions:
    controller: str = "sipvs"
    start: str = "ready"  # ready (the user's), random (hard starts), backoff (the old start)
    start_seed: int = 0  # which hard (or backed-off) start
    record: bool = True  # pictures and GIF (off in studies)
    fault: str | None = None  # a fault to inject (camproj.sim.faults.FAULTS), None: none
    fault_at_s: float = 3.0  # when, s after the trial's start (mid-servo on the default scene)
    fault_seed: int = 0  # the fault's draw (the person's path, the push's direction...)


def start_trial(rig: Rig, params: GraspParams = DEFAULT) -> None:
    """A trial's set-up, before anything is sensed: the arm homed to its ready pose
    (``params.start.ready_q``; the only joint reset of a trial) with the gripper open."""
    rig.gripper.set_opening(params.motion.open_m)
    rig.arm.reset_to(np.asarray(params.start.ready_q, dtype=float))


def grasp_selected(
    rig: Rig, truth: Truth, cal: Calibration, he: HandEye, shown: Shown, selected: int,
    opts: GraspOptions, out: Path | None, params: GraspParams = DEFAULT,
    rec: Recording | None = None,
) -> dict:  # fmt: skip
    """Servo to the selected object's arrow, grasp and deliver; score against the truth
    (:mod:`camproj.eval.grasp`); write the outputs into ``out`` (if given) and log each
    control step and motion tick into ``rec`` (if given). Returns the ``grasp.json``
    dict."""
    objs = [o for o in shown.detection.objects if o.number == selected]
    if not objs:
        raise InputError("--select", f"no object numbered {selected} (shown: {shown.numbers})")
    obj = objs[0]
    if opts.start not in START_MODES:
        raise InputError("--start", f"unknown {opts.start!r} ({', '.join(START_MODES)})")
    grade = GraspTruth.for_detection(truth, rig, cal, obj.p_pi_w, params.motion.lift_m)
    width_m, opens_m = float(obj.extent_m[1]), float(rig.gripper.max_opening_m)
    if width_m > opens_m - params.motion.clearance_m:
        return _refused(opts, selected, f"too wide: {1e3 * width_m:.0f} mm, the gripper opens "
                        f"{1e3 * opens_m:.0f} mm", out)  # fmt: skip
    frames: list[np.ndarray] = []
    injector = None
    if opts.fault is not None:  # the harness's, on a simulated rig only
        from camproj.sim.faults import FaultInjector

        injector = FaultInjector(rig, opts.fault, opts.fault_at_s, opts.fault_seed,
                                 target_uid=grade.target_uid).arm()  # fmt: skip
        if injector.person is not None:
            person = injector.person
            grade.person_distance = lambda p: float(person.distance_m(p, injector.now_s())[0])

    def grab(wrist_rgb: np.ndarray | None = None) -> None:
        wrist = rig.wrist.capture() if wrist_rgb is None else wrist_rgb
        kin = rig.kinect.capture().rgb
        kin = cv2.resize(kin, (kin.shape[1] * wrist.shape[0] // kin.shape[0], wrist.shape[0]))
        frames.append(np.hstack([wrist, kin]))

    rec = rec if rec is not None else Recording(None)

    def log_poses() -> np.ndarray | None:  # the arm, wrist camera and tool, from encoders
        if he.T_w_a is None:
            return None
        T_w_e = he.T_w_a @ rig.arm.hand_pose()
        rec.tool(T_w_e @ rig.gripper.tool_in_hand())
        rec.arm(arm_links_w(rig.arm, he.T_w_a))
        return T_w_e @ he.T_e_c

    def on_step(run: GraspRun) -> None:
        grade.on_step(run)
        if opts.record and (len(run.steps) - 1) % GIF_EVERY == 0:
            grab(run.last_wrist)
        if rec:
            rec.tick()
            rec.wrist(run.last_wrist, he.wrist, log_poses(), run.last_px, run.goal_px)
            st = run.steps[-1]
            rec.scalar("image_px", st.image_error_px)
            rec.scalar("translation_m", st.pose_t_m)
            rec.scalar("rotation_deg", st.pose_deg)
            if grade.rows:
                for k in ("image_px", "translation_m", "rotation_deg"):
                    rec.scalar(f"true_{k}", grade.rows[-1][k])

    ticks = [0]
    servoing = [False]
    motion = ArmMotion(rig, he, params)

    def on_tick() -> None:
        grade.on_tick(motion.t_s)
        ticks[0] += 1
        if opts.record and not servoing[0] and ticks[0] % GIF_EVERY == 0:
            grab()
        if rec and not servoing[0] and ticks[0] % GIF_EVERY == 0:
            rec.tick()
            T_w_c = log_poses()
            if T_w_c is not None:
                rec.wrist(None, he.wrist, T_w_c, None, None)

    def on_servo_step(run: GraspRun) -> None:
        servoing[0] = True
        on_step(run)

    motion.on_tick = on_tick
    grade.on_tick(motion.t_s)  # the ready pose
    # top-down, or from the side for a tall object whose top-down fingers a neighbour
    # blocks (servo/approach.py, seed Fig. 18); chosen from the detections, arm at rest
    others = [o for o in shown.detection.objects if o.number != selected]
    seen = (shown.frame.depth_m, cal.kinect.K, shown.detection.labels)  # a turn's check
    approach = choose_approach(rig.arm, he.T_w_a, motion.T_e_t, obj, others, cal.plane_w,
                               params.motion.open_m, seen)  # fmt: skip
    if approach.kind == "refused":  # blocked top-down, no side grasp: before the arm moves
        return _refused(opts, selected, approach.why, out)
    limits = design_limits(cal, shown.frame.depth_m)
    watch = KinectWatch(shown.frame.depth_m, obj.bbox_px, float(obj.extent_m[2]), params)
    t0 = time.perf_counter()
    run = servo_to_goal(rig, cal, he, obj, motion, opts.controller, limits=limits,
                        start=opts.start, on_step=on_servo_step, params=params,
                        start_seed=opts.start_seed, watch=watch, others=others)  # fmt: skip
    servo_s = time.perf_counter() - t0
    servoing[0] = False
    first = grade.rows[0] if grade.rows else None
    final = grade.rows[-1] if grade.rows else None
    converged = bool(
        run.failure is None and final is not None and final["image_px"] <= GOAL_PX
        and final["translation_m"] <= GOAL_M and final["rotation_deg"] <= GOAL_DEG
    )  # fmt: skip
    failure = run.failure
    side = None
    if failure is None and approach.kind == "side":
        T_w_t_servo = run.T_w_cgoal @ inv_T(run.goal.T_t_c)  # the servo's goal tool pose
        side = side_waypoints(rig.arm.hand_pose() @ motion.T_e_t, T_w_t_servo, approach.T_w_t,
                              cal.plane_w[:3], float(obj.extent_m[2]))  # fmt: skip
    if failure is None:
        failure = grasp_and_deliver(rig, run, motion, on_phase=grade.on_phase, params=params,
                                    side=side, turn_rad=approach.turn_rad)  # fmt: skip
    if failure is not None:
        rig.wait(0.25)  # the arm, stopped, settles: its joint rate then is what is recorded
    true_t, true_yaw = grade.true_grasp_errors()
    events = list(motion.monitor.events)
    if failure is not None:
        name = failure.split(":")[0]
        if not events or events[-1]["state"] != name:  # a failure no sensor check raised
            events.append({"t_s": round(motion.t_s, 3), "kind": "failure", "value": None,
                           "unit": None, "state": name})  # fmt: skip
    peak_true, near_true = grade.measured_peaks(rig.installation.person_radius_m)
    result = {
        "success": bool(failure is None and converged and grade.grasped and grade.delivered),
        "controller": opts.controller,
        "sensors": getattr(rig, "sensors", None),  # a simulated rig's mode
        "selected": int(selected),
        "start": opts.start,
        "start_seed": int(opts.start_seed),
        "gross_motion": bool(run.gross_motion),
        "steps": len(run.steps),
        "initial_translation_error_m": None if first is None else round(first["translation_m"], 4),
        "initial_rotation_error_deg": None if first is None else round(first["rotation_deg"], 2),
        "initial_image_error_px": None if first is None else round(first["image_px"], 2),
        "features_stayed_in_view": bool(run.features_stayed_in_view and run.steps),
        "approach": approach.kind,
        "approach_why": approach.why,
        "approach_turn_deg": round(float(np.degrees(approach.turn_rad)), 1),
        "final_translation_error_m": None if final is None else round(final["translation_m"], 5),
        "final_rotation_error_deg": None if final is None else round(final["rotation_deg"], 3),
        "final_image_error_px": None if final is None else round(final["image_px"], 3),
        "converged": converged,
        "grasped": bool(grade.grasped),
        "delivered": bool(grade.delivered),
        "failure": failure,
        "refusal": None,
        "true_grasp_translation_error_m": None if true_t is None else round(true_t, 5),
        "true_grasp_yaw_error_deg": None if true_yaw is None else round(true_yaw, 3),
        "neighbours_moved": grade.neighbours_moved(),
        # the held object's turn about the vertical on the carry (deliver.carry_joints)
        "carry_yaw_deg": run.carry_yaw_deg,
        "peak_tool_speed_near_person_m_s": round(run.peak_speed_near_person_m_s, 4),
        "peak_tool_speed_m_s": round(run.peak_speed_m_s, 4),
        # the same from the tool's true motion (tool.csv), the ISO figure
        "measured_peak_tool_speed_m_s": round(peak_true, 4),
        "measured_peak_tool_speed_near_person_m_s": round(near_true, 4),
        "servo_wall_s": round(servo_s, 2),
        "goals": {"image_px": GOAL_PX, "translation_m": GOAL_M, "rotation_deg": GOAL_DEG},
        "error_curve": [round(r["image_px"], 3) for r in grade.rows],  # per step, truth
        # faults (issue #17): the state the trial ended in, every event, what was injected
        "state": "done" if failure is None else failure.split(":")[0],
        "arm_speed_at_end_rad_s": round(float(np.abs(rig.arm.joint_velocities()).max()), 4),
        "events": events,
        "fault": None if injector is None else injector.record(),
        "person_speed_violations": grade.person_speed_violations(),
    }
    if out is not None:
        write_grasp_outputs(out, run, grade.rows, result, frames if opts.record else None,
                            params.servo.dt_s, grade.tool_table())  # fmt: skip
    return result


def _refused(opts: GraspOptions, selected: int, why: str, out: Path | None) -> dict:
    """The result of a named refusal: nothing moved."""
    result = {"success": False, "controller": opts.controller, "selected": int(selected),
              "start": opts.start, "start_seed": int(opts.start_seed), "gross_motion": False,
              "steps": 0, "initial_translation_error_m": None, "initial_rotation_error_deg": None,
              "initial_image_error_px": None, "features_stayed_in_view": False, "approach": None,
              "final_translation_error_m": None, "final_rotation_error_deg": None,
              "final_image_error_px": None, "converged": False, "grasped": False,
              "delivered": False, "failure": None, "refusal": why,
              "true_grasp_translation_error_m": None, "true_grasp_yaw_error_deg": None,
              "neighbours_moved": 0, "error_curve": []}  # fmt: skip
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "grasp.json").write_text(json.dumps(result, indent=1) + "\n")
    return result


def write_grasp_outputs(out: Path, run: GraspRun, truth_rows: list[dict], result: dict,
                        frames: list[np.ndarray] | None, dt_s: float,
                        tool_rows: list[list[float]] | None = None) -> None:  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    if tool_rows is not None:
        with open(out / "tool.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", "x", "y", "z", "qx", "qy", "qz", "qw", "speed", "person_m"])
            for r in tool_rows:
                person = "" if r[9] is None else f"{r[9]:.4f}"
                w.writerow([f"{r[0]:.3f}", *[f"{v:.6f}" for v in r[1:8]], f"{r[8]:.4f}", person])
    (out / "grasp.json").write_text(json.dumps(result, indent=1) + "\n")
    with open(out / "servo.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "translation_error_m", "rotation_error_deg", "image_error_px",
                    "est_translation_error_m", "est_rotation_error_deg", "est_image_error_px",
                    "vx_m_s", "vy_m_s", "vz_m_s", "wx_rad_s", "wy_rad_s", "wz_rad_s"])  # fmt: skip
        for st, tr in zip(run.steps, truth_rows):
            w.writerow([f"{st.t_s:.3f}", f"{tr['translation_m']:.6f}", f"{tr['rotation_deg']:.4f}",
                        f"{tr['image_px']:.3f}", f"{st.pose_t_m:.6f}", f"{st.pose_deg:.4f}",
                        f"{st.image_error_px:.3f}", *[f"{v:.6f}" for v in st.twist]])  # fmt: skip
    if truth_rows:
        t = np.arange(len(truth_rows)) * dt_s
        convergence_figure(
            t, np.array([r["translation_m"] for r in truth_rows]) * 1e3,
            np.array([r["rotation_deg"] for r in truth_rows]),
            np.array([r["image_px"] for r in truth_rows]), out / "convergence.png",
        )  # fmt: skip
    for name, img, px in (("wrist_initial.png", run.first_wrist, run.first_px),
                          ("wrist_final.png", run.last_wrist, run.last_px)):  # fmt: skip
        if img is not None:
            write_png(out / name, mark_points(img, px, run.goal_px))
    if frames:
        write_gif(out / "grasp.gif", frames)


def run_grasp(
    scene: Scene, cal: Calibration, he: HandEye, out: Path, select: int | None,
    opts: GraspOptions, source: ChoiceSource | None = None, sensors: str | None = None,
    rerun: str | None = None,
) -> dict | None:  # fmt: skip
    """The grasp session, start to end: open the scene's rig, show the numbers and take
    the choice (``select``, or ask through ``source``), then servo, grasp and deliver
    (:func:`grasp_selected`); ``rerun``: record it all into that FILE.rrd. None when
    nothing was selected."""
    with Recording(rerun, "grasp") as rec, SimRig(scene, sensors=sensors) as rig:
        start_trial(rig)
        src = source if source is not None else FixedChoice(select)
        shown, answer = ask(rig, cal, src, on_round=lambda s: record_shown(rec, cal, s))
        write_outputs(out / "select", scene.name, rig, rig.truth, shown, answer, rig.sensors)
        if answer is None:
            return None
        return grasp_selected(rig, rig.truth, cal, he, shown, answer, opts, out, rec=rec)
