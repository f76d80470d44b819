"""Twists to joint velocities with the arm's limits and the person's speed zone (seed Sec. 4)."""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from camproj.rig.protocols import Rig
from camproj.servo.failures import GraspFailure
from camproj.servo.handeye import HandEye
from camproj.servo.params import DEFAULT, GraspParams


class ArmMotion:
    """Camera or tool twists to joint velocities (damped least squares, null-space
    joint-limit avoidance), the tool's speed bounded everywhere and more within the
    installation's person zone around the hand-over point (ISO 10218-1). Keeps the peak
    tool speeds it commanded; ``on_tick``, if set, is called after each motion step (a
    recorder's hook: the motion never reads anything back from it)."""

    def __init__(self, rig: Rig, he: HandEye, params: GraspParams = DEFAULT) -> None:
        self.rig, self.arm, self.he = rig, rig.arm, he
        self.params = params
        self.T_e_t = rig.gripper.tool_in_hand()
        self.person = np.asarray(rig.installation.handover_a_m, dtype=float)
        self.person_radius_m = rig.installation.person_radius_m
        self.peak_near = 0.0
        self.peak = 0.0
        self.on_tick: Callable[[], None] | None = None

    def apply(self, twist_frame: np.ndarray, T_e_frame: np.ndarray, dt_s: float) -> None:
        """Move so that the frame ``T_e_frame`` (on the hand) has ``twist_frame`` (v, ω in
        that frame) for ``dt_s``."""
        T_a_e = self.arm.hand_pose()
        T_a_f = T_a_e @ T_e_frame
        R = T_a_f[:3, :3]
        v_f, w_f = R @ twist_frame[:3], R @ twist_frame[3:]
        # the hand origin's velocity from the frame's
        v_e = v_f + np.cross(w_f, T_a_e[:3, 3] - T_a_f[:3, 3])
        tool = (T_a_e @ self.T_e_t)[:3, 3]
        v_tool = v_e + np.cross(w_f, tool - T_a_e[:3, 3])
        limit = (
            min(self.params.motion.v_person_m_s, self.rig.installation.person_speed_m_s)
            if np.linalg.norm(tool - self.person) < self.person_radius_m
            else self.params.motion.v_max_m_s
        )
        speed = float(np.linalg.norm(v_tool))
        if speed > limit:
            scale = limit / speed
            v_e, w_f, v_tool = v_e * scale, w_f * scale, v_tool * scale
        J = self.arm.jacobian()
        x = np.concatenate([v_e, w_f])
        J_pinv = J.T @ np.linalg.inv(J @ J.T + self.params.motion.damping**2 * np.eye(6))
        q = self.arm.joint_positions()
        # the seventh joint's redundancy keeps the joints away from their limits
        # (a gradient toward mid-range, projected into the Jacobian's null space)
        mid = 0.5 * (self.arm.lower_rad + self.arm.upper_rad)
        span = self.arm.upper_rad - self.arm.lower_rad
        qdot = J_pinv @ x + (np.eye(7) - J_pinv @ J) @ (
            self.params.motion.null_gain * (mid - q) / (span / 2) ** 2
        )
        q_next = q + qdot * dt_s
        bad = np.nonzero(
            (q_next < self.arm.lower_rad + 1e-3) | (q_next > self.arm.upper_rad - 1e-3)
        )[0]
        if len(bad):
            self.arm.stop()
            raise GraspFailure("joint limit", f"joint {int(bad[0]) + 1} at {q[bad[0]]:.2f} rad")
        self.arm.command_joint_velocities(qdot, dt_s)
        if self.on_tick is not None:
            self.on_tick()
        s = float(np.linalg.norm(v_tool))
        self.peak = max(self.peak, s)
        if np.linalg.norm(tool - self.person) < self.person_radius_m:
            self.peak_near = max(self.peak_near, s)

    def tool_to(self, T_a_t_goal: np.ndarray, speed_m_s: float,
                check: Callable[[], None] | None = None, max_s: float = 10.0) -> None:  # fmt: skip
        """Straight-line tool motion to a pose (position and orientation), bounded speed."""
        t = 0.0
        while t < max_s:
            T_a_t = self.arm.hand_pose() @ self.T_e_t
            dp = T_a_t_goal[:3, 3] - T_a_t[:3, 3]
            dR = T_a_t_goal[:3, :3] @ T_a_t[:3, :3].T
            dw = cv2.Rodrigues(dR)[0].reshape(3)
            if np.linalg.norm(dp) < 0.002 and np.linalg.norm(dw) < np.radians(0.5):
                return
            v = dp / self.params.servo.dt_s
            if np.linalg.norm(v) > speed_m_s:
                v = v / np.linalg.norm(v) * speed_m_s
            w = np.clip(dw / self.params.servo.dt_s, -0.8, 0.8)
            R_t = T_a_t[:3, :3]
            self.apply(np.concatenate([R_t.T @ v, R_t.T @ w]), self.T_e_t, self.params.servo.dt_s)
            if check is not None:
                check()
            t += self.params.servo.dt_s
        raise GraspFailure("too many steps", "a tool motion did not reach its goal")
