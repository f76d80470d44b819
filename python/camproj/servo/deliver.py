"""After the servo: descend, close, lift, carry to the person, release (seed Sec. 4, 5.3)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from camproj.frames import inv_T, make_T
from camproj.rig.protocols import Arm, Rig
from camproj.servo.approach import SIDE_BACKOFF_M, SIDE_RISE_M, side_pregrasp
from camproj.servo.failures import GraspFailure
from camproj.servo.loop import GraspRun, no_contact
from camproj.servo.motion import ArmMotion
from camproj.servo.params import DEFAULT, GraspParams

# the yaws (about the table's normal, the arm's z) the held object may be turned by on the
# way to the person: a held object can be handed over at any yaw; 45° steps over the turn
CARRY_YAWS_RAD = tuple(np.radians(np.arange(-180.0, 180.0, 45.0)))


def _rot_z(a_rad: float) -> np.ndarray:
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def carry_joints(
    T_a_t: np.ndarray, handover_a_m: np.ndarray, T_e_t: np.ndarray,
    ik: Callable[[np.ndarray], np.ndarray | None], margin: Callable[[np.ndarray], float],
    yaws_rad: tuple[float, ...] = CARRY_YAWS_RAD,
) -> tuple[np.ndarray, float] | None:  # fmt: skip
    """The hand-over's joints and yaw for the carry: the tool's present orientation
    (the grasp's, the object held upright) turned about the table's normal by each of
    ``yaws_rad``, at the hand-over point; of those the inverse kinematics reaches, the
    one whose joints are farthest from their limits (the smaller turn on a tie).

    The carry then goes there on a straight joint-space path
    (:meth:`~camproj.servo.motion.ArmMotion.move_joints`): every joint moves
    monotonically between two configurations inside the box of the joint limits, so
    the whole carry keeps the smaller of the two ends' joint room. A straight tool path
    at the grasp's yaw (the former carry) has no such bound: its null-space avoidance
    cannot free the flange joint, which alone turns a top-down hand about the vertical.

    Parameters
    ----------
    T_a_t : (4, 4) the tool's pose in the arm's frame now (lifted, the object held).
    handover_a_m : (3,) the hand-over point in the arm's frame, metres.
    T_e_t : (4, 4) the tool in the hand frame (the gripper's model).
    ik : hand pose ``T_a_e`` -> joints, or None where unreachable.
    margin : joints -> their smallest distance to a limit as a share of the range.
    yaws_rad : the turns about the arm's z tried, radians.

    Returns
    -------
    (q_rad, yaw_rad) of the roomiest, or None if no yaw is reachable.

    References
    ----------
    Seed 000 (SIPVS), Sec. 4 and 5.3: after the grasp the arm carries the object to the
    person; the seed leaves the carry's path and the object's yaw open. The joint-space
    path and its limits: L. Biagiotti, C. Melchiorri, *Trajectory Planning for Automatic
    Machines and Robots*, Springer 2008, Sec. 5.1.
    """
    best = None
    for yaw in sorted(yaws_rad, key=abs):
        T = make_T(_rot_z(yaw) @ T_a_t[:3, :3], np.asarray(handover_a_m, dtype=float))
        q = ik(T @ inv_T(T_e_t))
        if q is None:
            continue
        m = float(margin(q))
        if best is None or m > best[2] + 1e-9:
            best = (np.asarray(q, dtype=float), float(yaw), m)
    return None if best is None else (best[0], best[1])


def side_waypoints(
    T_a_t_now: np.ndarray, T_w_t_servo: np.ndarray, T_w_t_side: np.ndarray,
    normal_w: np.ndarray, height_m: float, backoff_m: float = SIDE_BACKOFF_M,
    rise_m: float = SIDE_RISE_M,
) -> list[np.ndarray]:  # fmt: skip
    """The side grasp's tool poses in the arm's frame, from where the servo left the tool.

    Three waypoints: *high*, the side pre-grasp raised to ``rise_m`` above the object's
    top (reached by a joint-space motion from the servo's top-down pose: the hand turns
    from pointing down to pointing along the approach away from the object, above it);
    *pre*, the side pre-grasp, ``backoff_m`` behind the grasp along the horizontal
    approach (reached straight down from *high*, inside the corridor
    :func:`~camproj.servo.approach.choose_approach` checked clear); *grasp*, the side
    grasp (reached straight along the approach). Only the difference between the
    servo's goal and the side grasp, both known in the Kinect frame, is commanded:
    ``T_a_t = T_a_t_now inv(T_w_t_servo) T_w_t``, so the servo's accuracy on the arrow
    carries over, not the arm's frame of the hand-eye calibration.

    Parameters
    ----------
    T_a_t_now : (4, 4) the tool in the arm's frame at the servo's end.
    T_w_t_servo : (4, 4) the servo's goal tool pose, Kinect frame.
    T_w_t_side : (4, 4) the side grasp's tool pose, Kinect frame (approach along z).
    normal_w : (3,) the table's normal, Kinect frame (up).
    height_m : the object's height above the table, m.
    backoff_m, rise_m : the pre-grasp's distance behind the grasp and the high
        waypoint's height above the object's top, m.

    Returns
    -------
    [T_a_t_high, T_a_t_pre, T_a_t_grasp], each (4, 4).

    References
    ----------
    Seed 000 (SIPVS), Sec. 5.3, Fig. 18: the grasping direction follows the object's
    pose, from the side for an upright object; the seed gives no path, this one is ours.
    """
    high, pre = side_pregrasp(T_w_t_side, normal_w, height_m, backoff_m, rise_m)
    rel = T_a_t_now @ inv_T(T_w_t_servo)
    return [rel @ high, rel @ pre, rel @ T_w_t_side]


DESCENT_ROOM = 0.03  # the joint room (fraction of a range) the descent's path keeps, else turn


def descent_room(arm: Arm, q0: np.ndarray, dq: np.ndarray) -> float:
    """The least joint room (:meth:`~camproj.rig.protocols.Arm.limit_margin`, negative
    past a limit) on the joint path ``q0`` → ``q0 + dq`` (the least of a concave
    function on a segment: at an end)."""
    return min(arm.limit_margin(q0), arm.limit_margin(q0 + dq))


def descent_start(
    arm: Arm, T_a_t: np.ndarray, down: np.ndarray, damping: float, turn_rad: float = 0.0
) -> np.ndarray | None:
    """Where the top-down descent starts from: None (as the servo left it) when no turn
    is asked for and its joint path keeps ``DESCENT_ROOM``; else joint 7 turned by
    ``turn_rad`` (the hand turned about its approach axis, the turned top grasp of
    :func:`~camproj.servo.approach.choose_approach`) or by ``turn_rad`` ± π (the
    parallel gripper is symmetric, seed Sec. 4.1's tool frame, Eq. 3, closes across the
    same line either way), the one whose path keeps the most room (the asked turn itself
    where it keeps ``DESCENT_ROOM``). Raises the named failure "joint limit" before any
    motion when no such path stays inside the limits.

    The path is the descent's own resolved-rate law to first order: the damped
    least-squares step of :meth:`~camproj.servo.motion.ArmMotion.apply` for the whole
    translation at the present Jacobian, ``dq = Jᵀ(JJᵀ + λ²I)⁻¹ [Δp; 0]``. The hand's
    origin lies on joint 7's axis, so turning joint 7 leaves that Jacobian and ``dq``
    as they are. (The arm's inverse kinematics seeded step by step was tried first:
    from a configuration 10 % of its range from every limit it found no solution 2 cm
    down, a false alarm, held-out trial 49004.) Round 3's held-out trial 48000: the
    servo left joint 7 at 1.7 % of its range from its limit and the straight descent
    turned it over."""
    q0 = np.asarray(arm.joint_positions(), dtype=float)
    J = arm.jacobian()
    x = np.concatenate([down[:3, 3] - T_a_t[:3, 3], np.zeros(3)])
    dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), x)
    cands = []
    for k in (0.0, -1.0, 1.0):  # the asked turn first, then the same line reversed
        q = q0.copy()
        q[6] += turn_rad + k * np.pi
        cands.append((descent_room(arm, q, dq), q))
    room0, q_asked = cands[0]
    if room0 >= DESCENT_ROOM:
        return None if turn_rad == 0.0 else q_asked
    room, q = max(cands, key=lambda c: c[0])
    if room <= 0.0:
        raise GraspFailure("joint limit", f"the descent would cross a joint limit, the hand "
                           f"turned by {np.degrees(turn_rad):+.0f}° or by 180° more")  # fmt: skip
    return None if (q is q_asked and turn_rad == 0.0) else q


def grasp_and_deliver(
    rig: Rig, run: GraspRun, motion: ArmMotion,
    on_phase: Callable[[str], None] | None = None, params: GraspParams = DEFAULT,
    side: list[np.ndarray] | None = None, turn_rad: float = 0.0,
) -> str | None:  # fmt: skip
    """Descend along the approach to the grasp pose, close, lift, carry to the
    installation's hand-over point (reduced speed near the person), release; None, or
    the named failure that stopped the arm. ``motion``: the servo's
    (:func:`~camproj.servo.loop.servo_to_goal`). ``on_phase(name)`` is called at
    "closed", "lifted" and "at hand-over" (the evaluator's hook). The fingers may touch
    (the object between them); any other link touching something stops the arm.
    ``side``: the side grasp's waypoints (:func:`side_waypoints`) instead of the
    top-down descent: a joint-space motion to the first, straight tool motions to the
    others (seed Fig. 18). ``turn_rad``: the top-down hand's turn about its axis
    before the descent (:func:`descent_start`)."""
    arm, gripper, mp = rig.arm, rig.gripper, params.motion

    def fingers_only() -> None:
        other = arm.contact_links() - gripper.finger_links()
        if other:
            raise GraspFailure("unexpected contact", f"arm link {min(other)}")

    def phase(name: str) -> None:
        if on_phase is not None:
            on_phase(name)

    try:
        T_a_t = arm.hand_pose() @ motion.T_e_t
        down = T_a_t @ make_T(np.eye(3), [0, 0, params.servo.pregrasp_m])

        # a guarded descent: it stops where a finger first touches (the object's widest
        # part may lie above the designed grasp height: a mesh's body below its head)
        def fingers_touch() -> bool:
            return bool(arm.contact_links() & gripper.finger_links())

        if side is None:
            q_turn = descent_start(arm, T_a_t, down, mp.damping, turn_rad)
            if q_turn is not None:  # the hand turned about its axis, then down
                motion.move_joints(q_turn, check=fingers_only)
                T_a_t = arm.hand_pose() @ motion.T_e_t
                down = T_a_t @ make_T(np.eye(3), [0, 0, params.servo.pregrasp_m])
            motion.tool_to(down, mp.descent_m_s, check=fingers_only, until=fingers_touch)
        else:
            high, pre, grasp = side
            # the roomiest: the turn ends near the wrist's limits from the nearest branch
            # (joint 5 at -2.90 of -2.97 rad, tried), and the way down and in after it
            # changes the joints little
            seeds = [arm.joint_positions(), *arm.start_pose_candidates(), *arm.ik_seeds()]
            q_high = arm.inverse_kinematics(high @ inv_T(motion.T_e_t), seeds, roomiest=True)
            if q_high is None:
                raise GraspFailure("unreachable", "the side grasp's turn")

            # nothing may be touched before the way in, the fingers included: a finger
            # swept over a 14 cm box's top in the turn and knocked it over (tried)
            untouched = no_contact(arm, "turning to the side grasp")
            # up first: the turn's joint-space path dips below its ends (by 6 cm, tried)
            up = make_T(T_a_t[:3, :3], T_a_t[:3, 3] + [0, 0, SIDE_RISE_M])
            motion.tool_to(up, mp.lift_m_s, check=untouched)
            motion.move_joints(q_high, check=untouched, catch_up=True)
            motion.tool_to(pre, mp.descent_m_s * 2, check=untouched)
            motion.tool_to(grasp, mp.descent_m_s, check=fingers_only)
        gripper.set_opening(0.0)
        motion.hold(mp.close_wait_s)
        phase("closed")
        if gripper.opening_m() < mp.held_min_m:
            raise GraspFailure("nothing grasped", "the fingers closed on nothing")
        T_a_t = arm.hand_pose() @ motion.T_e_t
        lifted = make_T(T_a_t[:3, :3], T_a_t[:3, 3] + [0, 0, mp.lift_m])
        motion.tool_to(lifted, mp.lift_m_s, check=fingers_only)
        phase("lifted")
        # the carry: in joint space to the hand-over at the yaw with the most joint room
        # (carry_joints); the tool's speed bounded on the way (ISO 10218-1 near the person)
        T_a_t = arm.hand_pose() @ motion.T_e_t
        seeds = [arm.joint_positions(), *arm.start_pose_candidates()]
        plan = carry_joints(
            T_a_t, np.asarray(rig.installation.handover_a_m), motion.T_e_t,
            lambda T: arm.inverse_kinematics(T, seeds, roomiest=True), arm.limit_margin,
        )  # fmt: skip
        if plan is None:
            raise GraspFailure("unreachable", "no hand-over pose the arm can reach")
        run.carry_yaw_deg = float(np.degrees(plan[1]))
        motion.move_joints(plan[0], check=fingers_only)
        if gripper.opening_m() < mp.held_min_m:
            raise GraspFailure("dropped", "the object slipped on the way")
        phase("at hand-over")
        gripper.set_opening(mp.open_m)
        motion.hold(mp.release_wait_s)
        return None
    except GraspFailure as e:
        arm.stop()
        return str(e)
    finally:
        run.peak_speed_m_s, run.peak_speed_near_person_m_s = motion.peak, motion.peak_near
