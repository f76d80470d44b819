"""The visual-servoing loop on the projected arrow (seed Sec. 4, 5.3)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from camproj import _core
from camproj.calib.calibration import Calibration
from camproj.feedback.bitmap import render_bitmap
from camproj.feedback.design import DesignLimits
from camproj.frames import inv_T, make_T
from camproj.perception.detect import DetectedObject
from camproj.rig.protocols import Arm, Rig
from camproj.servo.arrow import arrow_vertices, fitted_arrows, locate_arrow
from camproj.servo.dots import dots_bitmap, dots_fully_lit, find_dots, grey, recentre_on_dots
from camproj.servo.failures import FaultStop, GraspFailure
from camproj.servo.goal import GraspGoal, goal_image, grasp_goals
from camproj.servo.handeye import HandEye
from camproj.servo.motion import ArmMotion
from camproj.servo.params import DEFAULT, GraspParams
from camproj.servo.pose import PoseEstimator, normalised
from camproj.servo.safety import KinectWatch, kinect_depth


@dataclass
class Step:
    t_s: float
    image_error_px: float
    pose_t_m: float
    pose_deg: float
    twist: np.ndarray


@dataclass
class GraspRun:
    goal: GraspGoal
    arrow_w: np.ndarray  # a, b, c, d in the Kinect frame (the dots' centres)
    goal_px: np.ndarray  # a', b', c', d'
    T_w_cgoal: np.ndarray = field(default_factory=lambda: np.eye(4))  # the servo's goal
    controller: str = "sipvs"
    steps: list[Step] = field(default_factory=list)
    first_wrist: np.ndarray | None = None
    first_px: np.ndarray | None = None
    last_wrist: np.ndarray | None = None
    last_px: np.ndarray | None = None
    failure: str | None = None
    peak_speed_near_person_m_s: float = 0.0
    peak_speed_m_s: float = 0.0
    start: str = "ready"
    gross_motion: bool = False  # whether a gross motion brought the camera to a viewpoint
    features_stayed_in_view: bool = True  # all four points tracked inside the image always
    carry_yaw_deg: float | None = None  # the object's turn on the carry (deliver.carry_joints)


def _controller(name: str, gain: float) -> Callable:
    if name == "sipvs":
        gains = _core.SipvsGains(gain=gain)
        return lambda s, s_star, p, Z, v_prev, sdot: _core.sipvs_step(
            s, s_star, p, Z, v_prev, sdot, gains
        )
    if name == "ibvs":
        law = _core.IbvsVisp(gain)
        return lambda s, s_star, p, Z, v_prev, sdot: (law.step(s, s_star, Z), Z)
    if name == "pbvs":
        law = _core.PbvsVisp(gain)
        return lambda s, s_star, p, Z, v_prev, sdot: (law.step(p), Z)
    raise ValueError(f"unknown controller {name!r} (sipvs, ibvs, pbvs)")


def pregrasp_camera(goal: GraspGoal, params: GraspParams = DEFAULT) -> np.ndarray:
    """The servo's goal camera pose: the grasp pose raised ``params.servo.pregrasp_m`` along the
    approach, then Eq. (5)."""
    return goal.T_w_t @ make_T(np.eye(3), [0.0, 0.0, -params.servo.pregrasp_m]) @ goal.T_t_c


def approach_start(T_w_cgoal: np.ndarray, start: int, params: GraspParams = DEFAULT) -> np.ndarray:
    """The camera's start pose for a servo run: the goal camera pose backed off
    ``params.start.backoff_m`` along its optical axis (the arrow then sits where the goal image has
    it, at about half the size) and, for ``start`` > 0, moved by a perturbation drawn
    from ``start`` (±``params.start.shift_m`` per axis, ±``params.start.roll_deg`` about the optical
    axis, ±``params.start.tilt_deg`` about the others): the study's several start poses."""
    T = T_w_cgoal @ make_T(np.eye(3), [0.0, 0.0, -params.start.backoff_m])
    if start <= 0:
        return T
    rng = np.random.default_rng(1000 + int(start))
    shift = rng.uniform(-params.start.shift_m, params.start.shift_m, 3)
    tilt, roll = params.start.tilt_deg, params.start.roll_deg
    rot = np.radians([rng.uniform(-tilt, tilt), rng.uniform(-tilt, tilt), rng.uniform(-roll, roll)])
    return T @ make_T(cv2.Rodrigues(rot)[0], shift)


def _plan_goal(
    arm: Arm, cal: Calibration, he: HandEye, obj: DetectedObject, goal: GraspGoal,
    T_e_t: np.ndarray, limits: DesignLimits | None, params: GraspParams,
) -> dict | str:  # fmt: skip
    """For one of the goals: its arrow fitted to the goal view, and the joints at the
    goal and at the grasp below it (inverse kinematics through the arm's frame from the
    hand–eye calibration: can the arm get there at all); or why it cannot be used."""
    K, W, H = he.wrist.K, he.wrist.width, he.wrist.height
    T_w_cgoal = pregrasp_camera(goal, params)
    arrows, why = fitted_arrows(obj, goal, T_w_cgoal, cal, K, (W, H), limits, params)
    if not arrows:
        return why
    T_a_w = inv_T(he.T_w_a)
    seeds = [arm.joint_positions(), *arm.start_pose_candidates(), *arm.ik_seeds()]
    q_goal = arm.inverse_kinematics(T_a_w @ T_w_cgoal @ inv_T(he.T_e_c), seeds, roomiest=True)
    q_grasp = None if q_goal is None else arm.inverse_kinematics(
        T_a_w @ goal.T_w_t @ inv_T(T_e_t), [q_goal]
    )  # fmt: skip
    if q_grasp is None:
        return "unreachable: the goal pose"
    margin = min(arm.limit_margin(q) for q in (q_goal, q_grasp))
    return {"goal": goal, "T_w_cgoal": T_w_cgoal, "arrows": arrows, "q_goal": q_goal,
            "margin": margin}  # fmt: skip


def _start_joints(arm: Arm, he: HandEye, plan: dict, pts_w: np.ndarray, plane_w: np.ndarray,
                  goal_px: np.ndarray, start: str, start_seed: int, params: GraspParams,
                  objects: list | None = None) -> np.ndarray | None | str:  # fmt: skip
    """Where the servo starts, as joints to move to: None to start where the arm is
    (``ready`` when the wrist camera already sees the whole arrow), else the joints of
    the planned viewpoint (``ready``, :func:`camproj.servo.viewpoint.plan_viewpoint`),
    of the drawn hard start (``random``, :func:`camproj.servo.starts.hard_start`) or of
    the goal backed off (``backoff``, :func:`approach_start`); a string says why none."""
    from camproj.servo.viewpoint import camera_now, hidden, plan_viewpoint, sees

    K, size = he.wrist.K, (he.wrist.width, he.wrist.height)
    T_a_w = inv_T(he.T_w_a)
    if start == "ready":
        T_w_c = camera_now(arm, he)
        if sees(T_w_c, pts_w, K, size, params.view.margin_px) and not (
            objects and hidden(T_w_c, pts_w, objects, plane_w)
        ):  # in the image and no detected object in between
            return None
        seeds = [arm.joint_positions(), plan["q_goal"], *arm.start_pose_candidates()]
        vp = plan_viewpoint(arm, he, pts_w, plane_w, seeds, goal_px, params, objects)
        return "unreachable: no viewpoint that sees the arrow" if vp is None else vp.q
    if start == "random":
        from camproj.servo.starts import hard_start

        return hard_start(arm, he, plan["T_w_cgoal"], pts_w, plan["q_goal"], start_seed, params)
    if start == "backoff":
        T_w_cstart = approach_start(plan["T_w_cgoal"], start_seed, params)
        q = arm.inverse_kinematics(T_a_w @ T_w_cstart @ inv_T(he.T_e_c),
                                   [plan["q_goal"], arm.joint_positions()])  # fmt: skip
        return "unreachable: the start pose" if q is None else q
    raise ValueError(f"start: unknown {start!r} (ready, random, backoff)")


def _wrist_watch(motion: ArmMotion, arm: Arm, he: HandEye) -> Callable[[np.ndarray], None]:
    """The safety monitor's wrist-camera checks on frames taken outside the servo loop
    (before the gross motion, the arrow's search): each frame with the camera's motion
    since the previous one, from the encoders and the hand-eye calibration."""
    last: list[np.ndarray] = []

    def on_frame(img: np.ndarray) -> None:
        p = (arm.hand_pose() @ he.T_e_c)[:3, 3]
        moved = float(np.linalg.norm(p - last[-1])) if last else 0.0
        last[:] = [p]
        motion.monitor.wrist_frame(img, moved, motion.t_s)

    return on_frame


def no_contact(arm: Arm, doing: str) -> Callable[[], None]:
    """A motion's check that no link touches anything: the named failure "unexpected
    contact" (the link and what the arm was ``doing``) otherwise."""

    def check() -> None:
        touched = arm.contact_links()
        if touched:
            raise GraspFailure("unexpected contact", f"arm link {min(touched)}, {doing}")

    return check


def servo_to_goal(
    rig: Rig, cal: Calibration, he: HandEye, obj: DetectedObject, motion: ArmMotion,
    controller: str = "sipvs", limits: DesignLimits | None = None, start: str = "ready",
    on_step: Callable[[GraspRun], None] | None = None, params: GraspParams = DEFAULT,
    start_seed: int = 0, watch: KinectWatch | None = None, others: list | None = None,
) -> GraspRun:  # fmt: skip
    """Plan the goal, get to the start, find the arrow and servo on its dots: returns
    the run (``failure`` set if it stopped, the arm then still). ``motion`` moves the
    arm (:class:`~camproj.servo.motion.ArmMotion`; the caller keeps it for the motion
    after the servo).

    Getting to the start (:func:`_start_joints`): from wherever the arm is (a trial
    starts at the ready pose), by a controlled joint-space motion
    (:meth:`ArmMotion.move_joints`) to a viewpoint planned from the arrow's vertices
    and the calibrations when the wrist camera does not see the arrow (``ready``), or to
    a hard start drawn from ``start_seed`` (``random``). The arm's frame in the Kinect
    frame (``he.T_w_a``) places the viewpoint and checks that the goal and the grasp
    are reachable, and nothing else: the goal pose, the goal image and the servo use
    only the wrist camera, the arrow and the encoders (the seed's Sec. 4 point).
    ``others``: the other detections (with the target, what may hide the arrow from the
    ready pose or a viewpoint: :func:`camproj.servo.viewpoint.hidden`). ``on_step(run)``
    is called after each control step (the
    evaluator's hook; the loop never reads it).

    Faults (:mod:`camproj.servo.safety`): every wrist frame of the servo is checked for
    black and frozen frames, ``watch`` (if given) checks a Kinect frame every
    ``params.safety.kinect_every_s`` for a blocked view or the object moved, and
    ``motion`` checks the encoders and the separation from a person at every step; each
    ends the run in its named state (a :class:`~camproj.servo.failures.FaultStop`, no
    other goal tried) with the arm stopped.
    """
    arm, wrist = rig.arm, rig.wrist
    K, dist = he.wrist.K, he.wrist_dist
    W, H = he.wrist.width, he.wrist.height
    T_e_t = motion.T_e_t
    rig.gripper.set_opening(params.motion.open_m)
    goals = grasp_goals(obj, cal.plane_w, T_e_t, he.T_e_c)
    tried, plans = [], []
    for goal in goals:
        plan = _plan_goal(arm, cal, he, obj, goal, T_e_t, limits, params)
        if isinstance(plan, str):
            tried.append(plan)
        else:
            plans.append(plan)
    # of the goals that can be reached and seen, the one leaving the joints the most room
    # (the flange joint has no redundancy to spare near its limit)
    plans.sort(key=lambda p: -p["margin"])
    run = None
    for plan in plans:
        T_w_cgoal = plan["T_w_cgoal"]
        for arrow in plan["arrows"]:  # the longest whose dots are all fully lit
            pts_w = arrow_vertices(arrow)
            if dots_fully_lit(rig, cal, pts_w, params):
                break
        else:
            tried.append("a dot of every arrow in an object's shadow")
            continue
        run = GraspRun(plan["goal"], pts_w, goal_image(pts_w, T_w_cgoal, K), T_w_cgoal, controller,
                       start=start)  # fmt: skip
        q_start = _start_joints(arm, he, plan, pts_w, cal.plane_w, run.goal_px, start,
                                start_seed, params, [obj, *(others or [])])  # fmt: skip
        if isinstance(q_start, str):
            tried.append(q_start)
            continue
        try:
            on_frame = _wrist_watch(motion, arm, he)
            if q_start is not None:
                on_frame(wrist.capture())  # the camera seen alive before the gross motion
                run.gross_motion = True
                motion.move_joints(q_start, check=no_contact(arm, "moving to the start"))
            bitmap = render_bitmap([arrow], cal)[0]
            px = locate_arrow(rig, bitmap, pts_w, K, dist, params, on_frame=on_frame)
        except FaultStop as e:
            arm.stop()
            run.failure = str(e)
            run.peak_speed_m_s, run.peak_speed_near_person_m_s = motion.peak, motion.peak_near
            return run
        except GraspFailure as e:
            arm.stop()
            tried.append(str(e))
            continue
        break
    else:
        run = run or GraspRun(goals[0], np.zeros((4, 3)), np.zeros((4, 2)))
        run.failure = "; ".join(tried) or "no goal"
        return run
    goal_px = run.goal_px
    s_star = normalised(goal_px, K)
    rig.projector.blank()
    dark = grey(wrist.capture())
    rig.projector.show(dots_bitmap(pts_w, cal, params.dots.radius_m))  # Sec. 5.3: the vertices
    img = wrist.capture()
    monitor = motion.monitor
    prev = grey(img)
    px = find_dots(prev, dark, px, params)
    run.first_wrist, run.first_px = img, px.copy()
    estimator = PoseEstimator(pts_w, K, dist)
    law = _controller(controller, params.servo.gain)
    depths = np.full(4, float(np.linalg.norm(T_w_cgoal[:3, 3] - pts_w.mean(axis=0))))
    v_prev = np.zeros(6)
    # the goal image (goal_image) is a pinhole projection; the tracked dots are the wrist
    # camera's raw, distorted pixels: compare them in the same, pinhole, pixels
    # (issue 13: on the realistic lens the servo otherwise ended up to 3 px off)
    s_prev = normalised(_pinhole_px(px, K, dist), K)
    lost = 0
    best_err, best_k = np.inf, 0
    try:
        monitor.wrist_frame(img, 0.0, motion.t_s)
        for k in range(params.servo.max_steps):
            T_w_c = estimator.update(px, arm.hand_pose() @ he.T_e_c)
            T_g_c = inv_T(T_w_cgoal) @ T_w_c
            p_err = np.concatenate([T_g_c[:3, 3], cv2.Rodrigues(T_g_c[:3, :3])[0].reshape(3)])
            und = _pinhole_px(px, K, dist)
            s = normalised(und, K)
            sdot = (s - s_prev) / params.servo.dt_s if k else np.zeros((4, 2))
            twist, depths = law(s, s_star, p_err, depths, v_prev, sdot)
            img_err = float(np.linalg.norm(und - goal_px, axis=1).mean())
            t_err = float(np.linalg.norm(p_err[:3]))
            r_err = float(np.degrees(np.linalg.norm(p_err[3:])))
            run.steps.append(Step(k * params.servo.dt_s, img_err, t_err, r_err, twist.copy()))
            run.last_wrist, run.last_px = img, px.copy()
            if on_step is not None:
                on_step(run)
            sp = params.servo
            if img_err < sp.converged_px and t_err < sp.converged_m and r_err < sp.converged_deg:
                break
            # the stopping rule when noise keeps the errors from reaching the bounds
            # (seed Sec. 5.3): no progress on the image error for params.servo.settled_s
            if img_err < best_err - 0.05:
                best_err, best_k = img_err, k
            elif (k - best_k) * sp.dt_s > sp.settled_s and img_err < sp.settled_px:
                break
            motion.apply(twist, he.T_e_c, params.servo.dt_s)
            touched = arm.contact_links()
            if touched:
                raise GraspFailure("unexpected contact", f"arm link {min(touched)}, servoing")
            if watch is not None and watch.due(motion.t_s):
                watch.check(kinect_depth(rig.kinect), motion.t_s, monitor)
            img = wrist.capture()
            # a frame must differ from the last when the camera was commanded to move
            moved_m = float(np.linalg.norm(twist[:3])) * params.servo.dt_s
            monitor.wrist_frame(img, moved_m, motion.t_s)
            nxt = grey(img)
            new, status, _ = _core.klt_track(prev, nxt, np.ascontiguousarray(px))
            inside = np.all((new >= 2) & (new <= [W - 3, H - 3]), axis=1)
            if not (np.all(status) and np.all(inside)):
                run.features_stayed_in_view = False
                lost += 1
                if lost > params.servo.lost_frames:
                    raise GraspFailure("features lost", f"for {lost} frames")
            else:
                lost = 0
                # the dots' radius in the image from the estimated distance to them
                dist_m = np.linalg.norm(pts_w - T_w_c[:3, 3], axis=1)
                r_px = np.clip(2.0 * K[0, 0] * params.dots.radius_m / dist_m, 6, 30)
                s_prev, px, prev = s, recentre_on_dots(nxt, new, r_px, params), nxt
            v_prev = twist
        else:
            raise GraspFailure("too many steps", f"not converged in {params.servo.max_steps}")
    except GraspFailure as e:
        arm.stop()
        run.failure = str(e)
    arm.stop()
    run.peak_speed_m_s, run.peak_speed_near_person_m_s = motion.peak, motion.peak_near
    return run


def _pinhole_px(px: np.ndarray, K: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Pinhole pixels (N, 2) of the wrist camera's distorted pixels ``px``: OpenCV's
    Brown–Conrady model ``dist`` inverted (``cv2.undistortPoints``, re-projected with
    ``K``); ``px`` itself where the lens has no distortion."""
    d = np.ravel(dist)
    if not np.any(d):
        return np.asarray(px, dtype=float)
    pts = np.asarray(px, dtype=np.float64).reshape(-1, 1, 2)
    return cv2.undistortPoints(pts, K, d, P=K).reshape(-1, 2)
