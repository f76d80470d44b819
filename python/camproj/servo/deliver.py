"""After the servo: descend, close, lift, carry to the person, release (seed Sec. 4, 5.3)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from camproj.frames import inv_T, make_T
from camproj.rig.protocols import Rig
from camproj.servo.failures import GraspFailure
from camproj.servo.loop import GraspRun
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


def grasp_and_deliver(
    rig: Rig, run: GraspRun, motion: ArmMotion,
    on_phase: Callable[[str], None] | None = None, params: GraspParams = DEFAULT,
) -> str | None:  # fmt: skip
    """Descend along the approach to the grasp pose, close, lift, carry to the
    installation's hand-over point (reduced speed near the person), release; None, or
    the named failure that stopped the arm. ``motion``: the servo's
    (:func:`~camproj.servo.loop.servo_to_goal`). ``on_phase(name)`` is called at
    "closed", "lifted" and "at hand-over" (the evaluator's hook). The fingers may touch
    (the object between them); any other link touching something stops the arm."""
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

        motion.tool_to(down, mp.descent_m_s, check=fingers_only, until=fingers_touch)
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
