"""After the servo: descend, close, lift, carry to the person, release (seed Sec. 4, 5.3)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from camproj.frames import make_T
from camproj.rig.protocols import Rig
from camproj.servo.failures import GraspFailure
from camproj.servo.loop import GraspRun
from camproj.servo.motion import ArmMotion
from camproj.servo.params import DEFAULT, GraspParams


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
        handover = make_T(T_a_t[:3, :3], np.asarray(rig.installation.handover_a_m))
        motion.tool_to(handover, mp.v_max_m_s, check=fingers_only, max_s=20.0)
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
