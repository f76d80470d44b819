"""Twists to joint velocities with the arm's limits and the person's speed zone (seed Sec. 4)."""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from camproj.rig.protocols import Rig
from camproj.servo.failures import GraspFailure
from camproj.servo.handeye import HandEye
from camproj.servo.params import DEFAULT, GraspParams
from camproj.servo.safety import FaultMonitor


def within_rate_limits(qdot: np.ndarray, vmax_rad_s: np.ndarray) -> np.ndarray:
    """``qdot`` scaled down as a whole until every joint is within its rate limit.

    Clipping each joint on its own changes the direction of the joint motion, so the tool
    no longer moves as the controller planned: a servo command that turns the hand about
    the tool point (first order: the tool still) came out as a swing of the tool at up to
    1.07 m/s against a bounded 0.42 m/s (IBVS on a hard start, scene 53002). One common
    factor keeps the direction and every bound computed from it (the tool speed, the
    person's bound); the joint controllers clip what is left to their limits."""
    q = np.asarray(qdot, dtype=float)
    over = float(np.max(np.abs(q) / np.asarray(vmax_rad_s, dtype=float)))
    return q / over if over > 1.0 else q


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
        self.t_s = 0.0  # controlled time since the trial's start (every command and wait)
        self.on_tick: Callable[[], None] | None = None
        # the rig's safety sensor (speed and separation monitoring), if it has one, and
        # the trial's events and plausibility checks
        self.safety = getattr(rig, "safety", None)
        self.monitor = FaultMonitor(params)
        # the joints' rate gain: their true rate over the commanded one in steady motion,
        # measured by the encoders (_observe); the speed bounds are divided by it
        self.rate_gain = float(params.motion.rate_gain_prior)
        self._sent: list[tuple] = []  # the last two commands: (t_s, q before, qdot sent)

    def _person_near(self, tool: np.ndarray) -> bool:
        """Speed and separation monitoring on the safety sensor's latest scan (none
        without a sensor): whether a person is within the reduced-speed separation of
        the tool or the flange; the protective stop (the arm stopped, a
        :class:`~camproj.servo.failures.FaultStop`) inside S_p
        (:class:`~camproj.servo.safety.FaultMonitor`)."""
        if self.safety is None:
            return False
        mp, inst = self.params.motion, self.rig.installation
        scan = self.safety.read()
        # the flange too, when someone is there (no encoder read otherwise)
        hand = self.arm.hand_pose()[:3, 3] if len(scan.points_a_m) else tool
        try:
            return self.monitor.separation(
                scan, np.array([tool, hand]), self.t_s, inst.person_radius_m,
                min(mp.v_person_m_s, inst.person_speed_m_s), mp.v_max_m_s,
                self.params.servo.dt_s,
            )  # fmt: skip
        except GraspFailure:
            self.arm.stop()
            raise

    def _encoders(self, q: np.ndarray) -> np.ndarray:
        """The encoders' reading checked for a jump (:meth:`FaultMonitor.encoders`;
        the arm stopped on one)."""
        try:
            self.monitor.encoders(q, self.t_s)
        except GraspFailure:
            self.arm.stop()
            raise
        self._observe(q)
        return q

    def _command(self, q_now: np.ndarray, qdot: np.ndarray, dt_s: float) -> None:
        """Send joint rates ``qdot`` (scaled into the rate limits as a whole,
        :func:`within_rate_limits`) for ``dt_s``, kept for :meth:`_observe`; the encoder
        reading ``q_now`` is where they start."""
        sent = within_rate_limits(qdot, self.arm.max_velocity_rad_s)
        self.monitor.commanded(sent * dt_s)
        self.arm.command_joint_velocities(sent, dt_s)
        self._sent = [*self._sent[-1:], (self.t_s + dt_s, np.asarray(q_now, dtype=float), sent)]

    def _observe(self, q: np.ndarray) -> None:
        """The joints' rate gain from the encoders: after a command sent at the same rates
        as the one before it (within 2 %, at least 0.05 rad/s: the joints' velocity had
        settled on it), the rate the encoders measured over it along the command, over
        the command; an exponential mean (weight 0.2) of those in [0.95, rate_gain_max],
        kept at 1 or more (never faster than commanded). With the realistic joints the
        steady gain is 1.083 (the tracking's catch-up of its lag: docs/grasping.md)."""
        dt = self.params.servo.dt_s
        if len(self._sent) < 2 or abs(self._sent[-1][0] - self.t_s) > 1e-9:
            return
        (t0, _, c0), (t1, q0, c1) = self._sent
        if abs(t1 - t0 - dt) > 1e-9:  # not one command right after the other
            return
        n = float(np.linalg.norm(c1))
        if np.max(np.abs(c1)) < 0.05 or np.linalg.norm(c1 - c0) > 0.02 * n:
            return
        ratio = float((np.asarray(q) - q0) @ c1 / (n * n * dt))
        mp = self.params.motion
        if 0.95 <= ratio <= mp.rate_gain_max:
            self.rate_gain = max(1.0, 0.8 * self.rate_gain + 0.2 * ratio)

    def _speed_limit(self, tool: np.ndarray) -> float:
        """The speed the tool is commanded at most here: its bound (everywhere, or
        ISO 10218-1's reduced speed near the person: within the installation's zone
        around the hand-over point, or with a person sensed near,
        :meth:`_person_near`) divided by the joints' rate gain the encoders measured
        (:meth:`_observe`: the realistic joints run 8 % faster than commanded in steady
        motion, which a fixed margin of 0.9 did not cover near the person: 0.25-0.27 m/s
        measured) and less ``speed_margin`` (``person_speed_margin`` near the person)
        for what is left. The reduced speed
        starts one control step's travel at full speed, plus ``zone_lead_s`` of it (the
        joint controllers' lag in slowing down), outside the zone, so no step enters it
        fast."""
        mp = self.params.motion
        edge = self.person_radius_m + mp.v_max_m_s * (self.params.servo.dt_s + mp.zone_lead_s)
        near = self._person_near(tool)
        if near or np.linalg.norm(tool - self.person) < edge:
            bound = min(mp.v_person_m_s, self.rig.installation.person_speed_m_s)
            return bound * mp.person_speed_margin / self.rate_gain
        return mp.v_max_m_s * mp.speed_margin / self.rate_gain

    def _ticked(self, dt_s: float, tool: np.ndarray, speed_m_s: float) -> None:
        self.t_s += dt_s
        self.peak = max(self.peak, speed_m_s)
        if np.linalg.norm(tool - self.person) < self.person_radius_m:
            self.peak_near = max(self.peak_near, speed_m_s)
        if self.on_tick is not None:
            self.on_tick()

    def hold(self, duration_s: float) -> None:
        """Hold still for ``duration_s`` (the gripper closing, opening), ticking at the
        control rate."""
        dt = self.params.servo.dt_s
        self.arm.stop()
        tool = (self.arm.hand_pose() @ self.T_e_t)[:3, 3]
        for _ in range(max(1, int(round(duration_s / dt)))):
            self._person_near(tool)
            self.rig.wait(dt)
            self._ticked(dt, tool, 0.0)

    def tool_speed(self, qdot: np.ndarray) -> float:
        """The tool point's speed (m/s) for joint rates ``qdot`` at the present joints."""
        J = self.arm.jacobian()
        T_a_e = self.arm.hand_pose()
        r = (T_a_e @ self.T_e_t)[:3, 3] - T_a_e[:3, 3]
        v, w = J[:3] @ qdot, J[3:] @ qdot
        return float(np.linalg.norm(v + np.cross(w, r)))

    def _bounded(self, qdot: np.ndarray, v_lim: float) -> tuple[np.ndarray, float]:
        """``qdot`` scaled down so the tool moves at most ``v_lim``: the rate actually
        commanded (the profile's and the catch-up of the controllers' lag) is what is
        bounded. Returns (qdot, tool speed)."""
        speed = self.tool_speed(qdot)
        if speed > v_lim:
            return qdot * (v_lim / speed), v_lim
        return qdot, speed

    def move_joints(self, q_goal: np.ndarray, check: Callable[[], None] | None = None,
                    tol_rad: float = 2e-3, catch_up: bool = False) -> None:  # fmt: skip
        """A controlled joint-space motion to ``q_goal`` (a gross motion): all joints on
        one straight joint-space path with a synchronised trapezoidal rate profile
        within the arm's joint rate and acceleration limits, its rate lowered online
        wherever the tool would pass its speed bound (ISO 10218-1 near the person),
        commanded as joint rates at the control rate; then the controllers close the
        last of the distance. ``check()`` after every step (contact sensing).

        References: L. Biagiotti, C. Melchiorri, *Trajectory Planning for Automatic
        Machines and Robots*, Springer 2008, Sec. 3.2.2 and 5.1; the online time
        scaling of the path parameter is the classic velocity-constrained form (the
        rate bound ṡ ≤ min(V, v_tool / |J_tool dq|, sqrt(2 A (1 - s)))).
        """
        arm, dt = self.arm, self.params.servo.dt_s
        q0 = arm.joint_positions()
        dq = np.asarray(q_goal, dtype=float) - q0
        d = np.abs(dq)
        if np.max(d) < tol_rad:
            return
        frac = self.params.motion.joint_speed_fraction
        V = float(np.min(frac * arm.max_velocity_rad_s[d > 1e-9] / d[d > 1e-9]))
        A = float(np.min(frac * arm.max_acceleration_rad_s2[d > 1e-9] / d[d > 1e-9]))
        s = sd = 0.0
        for _ in range(int(self.params.motion.gross_max_s / dt)):
            tool = (arm.hand_pose() @ self.T_e_t)[:3, 3]
            per_s = self.tool_speed(dq)  # tool speed per unit ṡ
            v_lim = self._speed_limit(tool)
            sd_cap = min(V, v_lim / max(per_s, 1e-9), np.sqrt(max(0.0, 2.0 * A * (1.0 - s))))
            sd_new = float(np.clip(sd_cap, 0.0, sd + A * dt))
            if s >= 1.0 or sd_new <= 1e-6:
                break
            s_new = min(1.0, s + 0.5 * (sd + sd_new) * dt)
            # the rate that takes the joints to the path's next point in one step
            q_next = q0 + s_new * dq
            q_now = self._encoders(arm.joint_positions())
            qdot, speed = self._bounded((q_next - q_now) / dt, v_lim)
            self._command(q_now, qdot, dt)
            s, sd = s_new, sd_new
            self._ticked(dt, tool, speed)
            if check is not None:
                check()
        # the last of the distance, slowly (0.2 rad/s, 2 s); with ``catch_up`` as long as
        # what the joints lag behind the path's end needs (a 3 rad wrist turn ended 1.0
        # rad short with the realistic joints)
        left = float(np.max(np.abs(np.asarray(q_goal) - arm.joint_positions())))
        for _ in range(int((2.0 + (1.5 * left / 0.2 if catch_up else 0.0)) / dt)):
            q_now = self._encoders(arm.joint_positions())
            err = np.asarray(q_goal) - q_now
            if np.max(np.abs(err)) < tol_rad:
                break
            tool = (arm.hand_pose() @ self.T_e_t)[:3, 3]
            qdot, speed = self._bounded(np.clip(err / (2 * dt), -0.2, 0.2), self._speed_limit(tool))
            self._command(q_now, qdot, dt)
            self._ticked(dt, tool, speed)
            if check is not None:
                check()
        arm.stop()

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
        limit = self._speed_limit(tool)
        speed = float(np.linalg.norm(v_tool))
        if speed > limit:
            scale = limit / speed
            v_e, w_f, v_tool = v_e * scale, w_f * scale, v_tool * scale
        J = self.arm.jacobian()
        x = np.concatenate([v_e, w_f])
        J_pinv = J.T @ np.linalg.inv(J @ J.T + self.params.motion.damping**2 * np.eye(6))
        q = self._encoders(self.arm.joint_positions())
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
        self._command(q, qdot, dt_s)
        self._ticked(dt_s, tool, float(np.linalg.norm(v_tool)))

    def tool_to(self, T_a_t_goal: np.ndarray, speed_m_s: float,
                check: Callable[[], None] | None = None, max_s: float = 10.0,
                until: Callable[[], bool] | None = None) -> str:  # fmt: skip
        """Straight-line tool motion to a pose (position and orientation), bounded speed.

        Ends "reached" within 2 mm and 0.5°; "guarded" when ``until()`` is true and the
        tool has made no progress for 0.5 s (a guarded move: the descent stops where
        the fingers rest on the object, not where one brushes its side);
        "settled" within 1 cm when the distance has not shrunk by 0.5 mm in 1 s (the
        arm holding a load short of the goal); else fails "too many steps"."""
        t, dt = 0.0, self.params.servo.dt_s
        best, best_t = np.inf, 0.0
        while t < max_s:
            T_a_t = self.arm.hand_pose() @ self.T_e_t
            dp = T_a_t_goal[:3, 3] - T_a_t[:3, 3]
            dR = T_a_t_goal[:3, :3] @ T_a_t[:3, :3].T
            dw = cv2.Rodrigues(dR)[0].reshape(3)
            d = float(np.linalg.norm(dp))
            if d < 0.002 and np.linalg.norm(dw) < np.radians(0.5):
                return "reached"
            if d < best - 0.0005:
                best, best_t = d, t
            elif t - best_t > 1.0 and d < 0.01:
                return "settled"
            elif t - best_t > 0.5 and until is not None and until():
                return "guarded"
            v = dp / dt
            if np.linalg.norm(v) > speed_m_s:
                v = v / np.linalg.norm(v) * speed_m_s
            w = np.clip(dw / dt, -0.8, 0.8)
            R_t = T_a_t[:3, :3]
            self.apply(np.concatenate([R_t.T @ v, R_t.T @ w]), self.T_e_t, dt)
            if check is not None:
                check()
            t += dt
        T_a_t = self.arm.hand_pose() @ self.T_e_t
        left = 1e3 * float(np.linalg.norm(T_a_t_goal[:3, 3] - T_a_t[:3, 3]))
        raise GraspFailure("too many steps", f"a tool motion did not reach its goal "
                           f"({left:.0f} mm short after {max_s:.0f} s)")  # fmt: skip
