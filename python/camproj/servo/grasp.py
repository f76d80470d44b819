"""Grasping by visual servoing on the projected arrow (seed Sec. 4, 5.3).

Status: work in progress, not wired into a command. What runs: the arrow drawn on the
workspace-middle side of the object, Hough features matched against its geometry, KLT
on the four projected dots, PnP with continuity, a goal path that keeps looking at the
arrow with feed-forward, the SIPVS / IBVS / PBVS step, camera twists to joints by
damped least squares with null-space joint-limit avoidance, ISO 10218-1 speed limits
and named failures. Open: in cluttered scenes the grasp arrow can land on a neighbour
(it should go through the pattern conflict resolution of ``feedback.design``), and the
servo has not yet converged end to end; see the grasping issue's note.

1. Detect, number (the user's choice), and compute the goal: ``T_w_t`` (Eq. 3), the
   pre-grasp camera pose ``PREGRASP_M`` above it along the approach (Eqs. 4, 5).
2. Design the arrow on the table on the side the wrist camera looks at, project it;
   capture the wrist view blanked and with the arrow, find a, b, c, d by Hough on the
   difference (``_core.arrow_features``), match them to the goal image a′…d′ (Sec. 4.2).
3. Project only the four vertices as dots and track them with pyramidal KLT
   (``_core.klt_track``, Sec. 5.3). Each step: the pose of the camera from the four
   points (their positions on the table are known) by PnP, the pose error to the goal
   camera, the control law (SIPVS, or ViSP's IBVS / PBVS), the camera twist carried to
   joint velocities through the arm's Jacobian (damped least squares), speed limits.
4. Converged: descend along the approach, close, lift, carry to the hand-over point
   (at most 0.25 m/s within 0.5 m of the person, ISO 10218-1's reduced speed) and
   release. Any safety condition stops the arm and names the failure.

The loop sees the wrist images, the bitmap it chose, the encoders and the arm's model
and calibrations (hand-eye, system). Errors against the truth are computed by the
evaluator at the end, not fed back.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from camproj import _core
from camproj.calib.calibration import Calibration
from camproj.errors import CamprojError
from camproj.feedback.bitmap import render_bitmap
from camproj.feedback.design import DesignLimits, PatternSpec, arrow_segments
from camproj.frames import inv_T, make_T
from camproj.servo.goal import (
    GraspGoal,
    camera_side_direction,
    goal_image,
    grasp_goal,
    grasp_goals,
)
from camproj.servo.handeye import HandEye

PREGRASP_M = 0.10  # the servo's goal: the grasp pose raised along the approach
ARROW_STROKE_M = 0.007  # thin enough for one Hough line per stroke
ARROW_CLEARANCE_M = 0.05  # tip to the object's reach: clear of what the object hides
ARROW_MIN_M = 0.09  # long enough for the Hough transform from the start pose
DT_S = 0.05  # control period
MAX_STEPS = 400
LOST_FRAMES = 3
V_MAX_M_S = 0.5  # tool speed bound everywhere
V_PERSON_M_S = 0.25  # within PERSON_RADIUS of the hand-over point (ISO 10218-1)
DAMPING = 0.02
CONVERGED_PX = 1.0
CONVERGED_M = 0.002
CONVERGED_DEG = 0.3
NULL_GAIN = 0.5  # joint-limit avoidance in the null space, rad/s at a joint's limit
PATH_M_S = 0.08  # the goal path's speed bounds
PATH_DEG_S = 20.0


class GraspFailure(CamprojError):
    """A named failure that stopped the arm."""

    def __init__(self, reason: str, detail: str = "") -> None:
        self.reason = reason
        super().__init__(f"{reason}{': ' + detail if detail else ''}")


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
    arrow_w: np.ndarray  # a, b, c, d in the Kinect frame
    goal_px: np.ndarray  # a', b', c', d'
    steps: list[Step] = field(default_factory=list)
    frames: list[np.ndarray] = field(default_factory=list)
    kinect_frames: list[np.ndarray] = field(default_factory=list)
    first_wrist: np.ndarray | None = None
    first_px: np.ndarray | None = None
    last_wrist: np.ndarray | None = None
    last_px: np.ndarray | None = None
    failure: str | None = None
    peak_speed_near_person_m_s: float = 0.0
    peak_speed_m_s: float = 0.0


def arrow_for_grasp(
    obj: object, goal: GraspGoal, cal: Calibration, limits: DesignLimits | None = None
) -> PatternSpec:
    """The arrow of Sec. 3.4 pointing at the object from the side the wrist camera looks
    at at the goal pose (so it stays in view during the approach, Sec. 4.1), at least
    ``ARROW_MIN_M`` long; with ``limits`` it goes through the patterns' conflict
    resolution, clear of every other object and on the table."""
    from dataclasses import replace

    from camproj.feedback.design import TablePlane, design, finalise

    n = cal.plane_w[:3] / np.linalg.norm(cal.plane_w[:3])
    u = camera_side_direction(goal, cal.plane_w)
    ext = np.array(obj.extent_m, dtype=float)
    ext[0] = max(ext[0], ARROW_MIN_M)
    aimed = replace(obj, w_w=u, w_prime_w=np.cross(n, u), extent_m=ext)
    if limits is not None:
        (spec,) = design([aimed], TablePlane(inv_T(cal.T_w_table)), limits, force_kind="arrow")
        return replace(spec, stroke_m=ARROW_STROKE_M)
    reach = 0.5 * float(max(obj.extent_m[0], obj.extent_m[1]))
    L = float(np.clip(ext[0], ARROW_MIN_M, 0.12))
    segs = arrow_segments(L, reach + ARROW_CLEARANCE_M)
    return finalise(PatternSpec(1, "arrow", segs, ARROW_STROKE_M, obj.p_pi_w, u, np.cross(n, u)))


def dots_bitmap(points_w: np.ndarray, cal: Calibration, radius_px: float = 7.0) -> np.ndarray:
    px = _core.project_to_projector(np.ascontiguousarray(points_w), cal.T_p_w, cal.projector.K)
    bitmap = np.zeros((cal.projector.height, cal.projector.width), np.uint8)
    segs = np.stack([px, px], axis=1)
    _core.draw_segments(bitmap, np.ascontiguousarray(segs), np.full(len(px), 2 * radius_px))
    return bitmap


def _grey(rgb: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))


def _normalised(px: np.ndarray, K: np.ndarray) -> np.ndarray:
    return np.column_stack([(px[:, 0] - K[0, 2]) / K[0, 0], (px[:, 1] - K[1, 2]) / K[1, 1]])


def pnp_above_table(
    points_w: np.ndarray, px: np.ndarray, K: np.ndarray, dist: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray] | None:
    """The camera pose from coplanar table points: of the two poses that fit (IPPE), the
    one with the camera above the table, on the Kinect's side of the points' plane;
    (RMS reprojection error px, rvec, tvec) or None."""
    n, rvs, tvs, errs = cv2.solvePnPGeneric(points_w, px, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not n:
        return None
    normal = np.cross(points_w[1] - points_w[0], points_w[2] - points_w[0])
    normal = normal if normal @ (-points_w[0]) > 0 else -normal  # toward the Kinect
    best = None
    for rv, tv, e in zip(rvs, tvs, np.asarray(errs).reshape(-1)):
        centre = -cv2.Rodrigues(rv)[0].T @ tv.reshape(3)
        if (centre - points_w[0]) @ normal > 0 and (best is None or e < best[0]):
            best = (float(e), rv, tv)
    return best


def _pose_error(points_w: np.ndarray, px: np.ndarray, K: np.ndarray, dist: np.ndarray,
                T_w_cgoal: np.ndarray, T_w_c_prev: np.ndarray | None = None,
                ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(pose error [c*t_c, θu], current T_w_c) from the four tracked points by PnP; with
    the previous pose, refined from it (four coplanar points have two poses that fit
    nearly as well: continuity keeps the right one)."""
    if T_w_c_prev is None:
        best = pnp_above_table(points_w, px, K, dist)
        ok = best is not None
        if ok:
            _, rv, tv = best
    else:
        T = inv_T(T_w_c_prev)
        rv0, tv0 = cv2.Rodrigues(T[:3, :3])[0], T[:3, 3].reshape(3, 1).copy()
        ok, rv, tv = cv2.solvePnP(points_w, px, K, dist, rv0, tv0, useExtrinsicGuess=True,
                                  flags=cv2.SOLVEPNP_ITERATIVE)  # fmt: skip
    if not ok:
        raise GraspFailure("features lost", "the pose could not be estimated")
    T_c_w = make_T(cv2.Rodrigues(rv)[0], tv.reshape(3))
    T_w_c = inv_T(T_c_w)
    T_g_c = inv_T(T_w_cgoal) @ T_w_c
    return np.concatenate([T_g_c[:3, 3], cv2.Rodrigues(T_g_c[:3, :3])[0].reshape(3)]), T_w_c


class GoalPath:
    """Camera goal poses from the start to the final goal that keep looking at the
    arrow: the position moves straight, the optical axis stays aimed at the arrow's
    centroid (the start's and the goal's own offsets from that aim are blended), the
    image's up turns from the start's to the goal's; at most ``PATH_M_S`` and
    ``PATH_DEG_S``, with a smooth start and stop."""

    def __init__(
        self, T_start: np.ndarray, T_goal: np.ndarray, target_w: np.ndarray, normal_w: np.ndarray
    ) -> None:
        self.T0, self.T1, self.c = T_start, T_goal, np.asarray(target_w, dtype=float)
        self.n = np.asarray(normal_w, dtype=float) / np.linalg.norm(normal_w)
        self.up0, self.up1 = -T_start[:3, 1], -T_goal[:3, 1]
        # the image's up turns about the table normal from the start's to the goal's
        # (a blend of two nearly opposite ups would pass through zero and flip the aim)
        a0 = self.up0 - (self.up0 @ self.n) * self.n
        a1 = self.up1 - (self.up1 @ self.n) * self.n
        self.up_base = a0 / np.linalg.norm(a0)
        self.up_turn = float(np.arctan2(np.cross(a0, a1) @ self.n, a0 @ a1))
        a1n = a1 / np.linalg.norm(a1)
        self.Q0 = self._aim(T_start[:3, 3], self.up_base).T @ T_start[:3, :3]
        self.Q1 = self._aim(T_goal[:3, 3], a1n).T @ T_goal[:3, :3]
        self.dq = cv2.Rodrigues(self.Q0.T @ self.Q1)[0].reshape(3)
        dist = float(np.linalg.norm(T_goal[:3, 3] - T_start[:3, 3]))
        rot = cv2.Rodrigues(T_start[:3, :3].T @ T_goal[:3, :3])[0]
        ang = float(np.degrees(np.linalg.norm(rot)))
        self.duration_s = max(dist / PATH_M_S, ang / PATH_DEG_S, DT_S)

    def _aim(self, p: np.ndarray, up: np.ndarray) -> np.ndarray:
        from camproj.frames import look_at

        return look_at(p, self.c, up=up)[:3, :3]

    def done(self, t_s: float) -> bool:
        return t_s >= self.duration_s

    def feedforward(self, t_s: float, T_w_c: np.ndarray) -> np.ndarray:
        """The goal's own twist at ``t_s``, in the current camera frame: tracking a moving
        goal without the lag of a proportional law."""
        if t_s >= self.duration_s:
            return np.zeros(6)
        d = inv_T(self.at(t_s)) @ self.at(t_s + DT_S)
        v = d[:3, 3] / DT_S
        w = cv2.Rodrigues(d[:3, :3])[0].reshape(3) / DT_S
        R_c_g = T_w_c[:3, :3].T @ self.at(t_s)[:3, :3]
        return np.concatenate([R_c_g @ v, R_c_g @ w])

    def at(self, t_s: float) -> np.ndarray:
        a = min(1.0, t_s / self.duration_s)
        a = a * a * (3 - 2 * a)  # smooth start and stop
        if a >= 1.0:
            return self.T1.copy()
        p = (1 - a) * self.T0[:3, 3] + a * self.T1[:3, 3]
        up = cv2.Rodrigues(a * self.up_turn * self.n)[0] @ self.up_base
        R = self._aim(p, up) @ self.Q0 @ cv2.Rodrigues(a * self.dq)[0]
        return make_T(R, p)


class ArmMotion:
    """Camera or tool twists to joint velocities (damped least squares), with limits."""

    def __init__(self, rig: object, he: HandEye, T_e_t: np.ndarray, T_arm_person: np.ndarray,
                 person_radius_m: float) -> None:  # fmt: skip
        self.rig, self.arm, self.he, self.T_e_t = rig, rig.arm, he, T_e_t
        self.person = T_arm_person[:3, 3]
        self.person_radius_m = person_radius_m
        self.peak_near = 0.0
        self.peak = 0.0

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
            V_PERSON_M_S if np.linalg.norm(tool - self.person) < self.person_radius_m else V_MAX_M_S
        )
        speed = float(np.linalg.norm(v_tool))
        if speed > limit:
            scale = limit / speed
            v_e, w_f, v_tool = v_e * scale, w_f * scale, v_tool * scale
        J = self.arm.jacobian()
        x = np.concatenate([v_e, w_f])
        J_pinv = J.T @ np.linalg.inv(J @ J.T + DAMPING**2 * np.eye(6))
        q = self.arm.joint_positions()
        # the seventh joint's redundancy keeps the joints away from their limits
        # (a gradient toward mid-range, projected into the Jacobian's null space)
        mid = 0.5 * (self.arm.lower_rad + self.arm.upper_rad)
        span = self.arm.upper_rad - self.arm.lower_rad
        qdot = J_pinv @ x + (np.eye(7) - J_pinv @ J) @ (NULL_GAIN * (mid - q) / (span / 2) ** 2)
        if np.any(q + qdot * dt_s < self.arm.lower_rad + 1e-3) or np.any(
            q + qdot * dt_s > self.arm.upper_rad - 1e-3
        ):
            self.arm.stop()
            bad = np.nonzero((q + qdot * dt_s < self.arm.lower_rad + 1e-3)
                             | (q + qdot * dt_s > self.arm.upper_rad - 1e-3))[0]  # fmt: skip
            raise GraspFailure("joint limit", f"joint {int(bad[0]) + 1} at {q[bad[0]]:.2f} rad")
        self.arm.command_joint_velocities(qdot, dt_s)
        s = float(np.linalg.norm(v_tool))
        self.peak = max(self.peak, s)
        if np.linalg.norm(tool - self.person) < self.person_radius_m:
            self.peak_near = max(self.peak_near, s)

    def tool_to(self, T_a_t_goal: np.ndarray, speed_m_s: float, contacts_ok: set | None = None,
                check: object = None, max_s: float = 10.0) -> None:  # fmt: skip
        """Straight-line tool motion to a pose (position and orientation), bounded speed."""
        t = 0.0
        while t < max_s:
            T_a_t = self.arm.hand_pose() @ self.T_e_t
            dp = T_a_t_goal[:3, 3] - T_a_t[:3, 3]
            dR = T_a_t_goal[:3, :3] @ T_a_t[:3, :3].T
            dw = cv2.Rodrigues(dR)[0].reshape(3)
            if np.linalg.norm(dp) < 0.002 and np.linalg.norm(dw) < np.radians(0.5):
                return
            v = dp / DT_S
            if np.linalg.norm(v) > speed_m_s:
                v = v / np.linalg.norm(v) * speed_m_s
            w = np.clip(dw / DT_S, -0.8, 0.8)
            R_t = T_a_t[:3, :3]
            self.apply(np.concatenate([R_t.T @ v, R_t.T @ w]), self.T_e_t, DT_S)
            if check is not None:
                check()
            t += DT_S
        raise GraspFailure("too many steps", "a tool motion did not reach its goal")


def _controller(name: str, gain: float) -> object:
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


def match_features(
    found: dict, points_w: np.ndarray, K: np.ndarray, dist: np.ndarray
) -> np.ndarray:
    """a, b, c, d from the Hough features, with c and d checked against the arrow's known
    table geometry (the assignment whose PnP reprojection is better wins)."""
    a, b, c, d = (np.asarray(found[k], dtype=float) for k in ("a", "b", "c", "d"))
    best = None
    for cand in (np.array([a, b, c, d]), np.array([a, b, d, c])):
        fit = pnp_above_table(points_w, cand, K, dist)
        if fit is not None and (best is None or fit[0] < best[0]):
            best = (fit[0], cand)
    if best is None or best[0] > 5.0:
        raise GraspFailure("features lost", "the arrow's vertices do not fit its design")
    return best[1]


def see_arrow(rig: object, bitmap: np.ndarray) -> dict:
    """The arrow's features in the wrist view: the view with the projector blanked, then
    with the arrow, and the Hough features of their difference (seed Sec. 4.3)."""
    rig.projector.blank()
    dark = _grey(rig.wrist.capture())
    rig.projector.show(bitmap)
    lit = _grey(rig.wrist.capture())
    return _core.arrow_features(np.ascontiguousarray(cv2.absdiff(lit, dark)))


def pregrasp_camera(goal: GraspGoal) -> np.ndarray:
    """The servo's goal camera pose: the grasp pose raised ``PREGRASP_M`` along the
    approach, then Eq. (5)."""
    return goal.T_w_t @ make_T(np.eye(3), [0.0, 0.0, -PREGRASP_M]) @ goal.T_t_c


def locate_arrow(
    rig: object, bitmap: np.ndarray, points_w: np.ndarray, K: np.ndarray, dist: np.ndarray
) -> np.ndarray:
    """a, b, c, d in the wrist view (Sec. 4.3), or a GraspFailure saying why not."""
    found = see_arrow(rig, bitmap)
    if not found["ok"]:
        raise GraspFailure("features lost", f"arrow not found ({found['reason']})")
    return match_features(found, points_w, K, dist)


def servo_to_goal(
    rig: object, cal: Calibration, he: HandEye, obj: object, controller: str = "sipvs",
    gain: float = 0.6, max_steps: int = MAX_STEPS, record: bool = True,
    limits: DesignLimits | None = None,
) -> GraspRun:  # fmt: skip
    """Steps 1–3 of the module doc: returns the run (``failure`` set if it stopped)."""
    arm, wrist = rig.arm, rig.wrist
    K, dist = he.wrist.K, he.wrist_dist
    T_e_t = arm.tool_in_hand()
    arm.set_gripper(0.08)
    arm.move_to(arm.start_pose_q())  # the taught start pose, the workspace in view
    goals = [grasp_goal(obj, cal.plane_w, T_e_t, he.T_e_c, toward_w=cal.T_w_table[:3, 3])]
    goals += [g for g in grasp_goals(obj, cal.plane_w, T_e_t, he.T_e_c)
              if not np.allclose(g.T_w_t, goals[0].T_w_t)]  # fmt: skip
    W, H = he.wrist.width, he.wrist.height
    run, tried = None, []
    for goal in goals:
        T_w_cgoal = pregrasp_camera(goal)
        arrow = arrow_for_grasp(obj, goal, cal, limits)
        if not arrow.shown:
            tried.append(f"no room for the arrow ({arrow.adjustment})")
            continue
        segs = arrow.segments_w
        pts_w = np.array([segs[0][0], segs[0][1], segs[1][1], segs[2][1]])
        goal_px = goal_image(pts_w, T_w_cgoal, K)
        run = GraspRun(goal, pts_w, goal_px)
        if np.any(goal_px < 10) or np.any(goal_px[:, 0] > W - 10) or np.any(goal_px[:, 1] > H - 10):
            tried.append("arrow out of the goal view")
            continue
        bitmap, _ = render_bitmap([arrow], cal)
        try:
            arm.move_to(arm.start_pose_q())
            px = locate_arrow(rig, bitmap, pts_w, K, dist)
            _, T_w_c0 = _pose_error(pts_w, px, K, dist, T_w_cgoal)
        except GraspFailure as e:
            tried.append(str(e))
            continue
        # the arm's frame in the Kinect frame, seen once through the arrow (forward
        # kinematics + hand-eye + the camera's pose from the arrow): only to check that
        # the arm can reach this goal before servoing to it
        T_a_w = arm.hand_pose() @ he.T_e_c @ inv_T(T_w_c0)
        reach = [arm.inverse_kinematics(T_a_w @ T @ inv_T(he.T_e_c))
                 for T in (T_w_cgoal, goal.T_w_t @ goal.T_t_c)]  # fmt: skip
        if any(q is None for q in reach):
            tried.append("goal out of the arm's reach")
            continue
        break
    else:
        run = run or GraspRun(goals[0], np.zeros((4, 3)), np.zeros((4, 2)))
        run.failure = "; ".join(tried) or "no goal"
        return run
    try:
        # of the taught start poses (the same view turned about the camera's axis), go
        # to the one whose turn is nearest the goal's, so the servo need not roll the
        # wrist far; the turns come from the arm's forward kinematics and the hand-eye
        R_rel = T_w_c0[:3, :3].T @ T_w_cgoal[:3, :3]
        need = float(np.arctan2(R_rel[1, 0], R_rel[0, 0]))
        R_a_c0 = (arm.hand_pose() @ he.T_e_c)[:3, :3]
        best = (abs(need), None)
        for q in arm.start_pose_candidates()[1:]:
            arm.move_to(q)
            R = R_a_c0.T @ (arm.hand_pose() @ he.T_e_c)[:3, :3]
            left = abs(np.angle(np.exp(1j * (need - float(np.arctan2(R[1, 0], R[0, 0]))))))
            if left < best[0]:
                best = (left, q)
        arm.move_to(best[1] if best[1] is not None else arm.start_pose_q())
        if best[1] is not None:  # see the arrow again from there
            px = locate_arrow(rig, bitmap, pts_w, K, dist)
            _, T_w_c0 = _pose_error(pts_w, px, K, dist, T_w_cgoal)
    except GraspFailure as e:
        run.failure = str(e)
        return run
    # the path: from the camera's start pose (seen through the arrow) to the goal, the
    # goal pose and its image move along a path that keeps the arrow in view (path
    # planning for visual servoing, as Mezouar and Chaumette; SIPVS then tracks it)
    path = GoalPath(T_w_c0, T_w_cgoal, pts_w.mean(axis=0), cal.plane_w[:3])
    T_w_c_now = T_w_c0
    rig.projector.show(dots_bitmap(pts_w, cal))  # Sec. 5.3: only the four vertices
    img = wrist.capture()
    run.first_wrist, run.first_px = img, px.copy()
    prev = _grey(img)
    law = _controller(controller, gain)
    motion = ArmMotion(rig, he, T_e_t, make_T(np.eye(3), rig.world.rig.handover_table),
                       rig.world.rig.person_radius_m)  # fmt: skip
    depths = np.full(4, 0.5)
    v_prev = np.zeros(6)
    s_prev = _normalised(px, K)
    lost = 0
    try:
        for k in range(max_steps):
            T_w_ck = path.at(k * DT_S)
            s_star = _normalised(goal_image(pts_w, T_w_ck, K), K)
            p_err, T_w_c_now = _pose_error(pts_w, px, K, dist, T_w_ck, T_w_c_now)
            s = _normalised(px, K)
            sdot = (s - s_prev) / DT_S if k else np.zeros((4, 2))
            twist, depths = law(s, s_star, p_err, depths, v_prev, sdot)
            twist = twist + path.feedforward(k * DT_S, T_w_c_now)
            img_err = float(np.linalg.norm(px - goal_px, axis=1).mean())
            t_err = float(np.linalg.norm(p_err[:3]))
            r_err = float(np.degrees(np.linalg.norm(p_err[3:])))
            run.steps.append(Step(k * DT_S, img_err, t_err, r_err, twist.copy()))
            if (
                path.done(k * DT_S)
                and img_err < CONVERGED_PX
                and np.linalg.norm(p_err[:3]) < CONVERGED_M
                and np.degrees(np.linalg.norm(p_err[3:])) < CONVERGED_DEG
            ):
                break
            motion.apply(twist, he.T_e_c, DT_S)
            if rig.truth.arm_contacts():
                raise GraspFailure("unexpected contact", "before the grasp")
            img = wrist.capture()
            nxt = _grey(img)
            new, status, _ = _core.klt_track(prev, nxt, np.ascontiguousarray(px))
            inside = np.all((new >= 2) & (new <= [W - 3, H - 3]), axis=1)
            if not (np.all(status) and np.all(inside)):
                lost += 1
                if lost > LOST_FRAMES:
                    raise GraspFailure("features lost", f"for {lost} frames")
            else:
                lost = 0
                s_prev, px, prev = s, new, nxt
            v_prev = twist
            if record and k % 2 == 0:
                run.frames.append(img)
                run.kinect_frames.append(rig.kinect.capture().rgb)
        else:
            raise GraspFailure("too many steps", f"not converged in {max_steps}")
    except GraspFailure as e:
        arm.stop()
        run.failure = str(e)
    run.last_wrist, run.last_px = img, px.copy()
    run.peak_speed_m_s, run.peak_speed_near_person_m_s = motion.peak, motion.peak_near
    run.motion = motion  # type: ignore[attr-defined]
    return run


def grasp_and_deliver(rig: object, run: GraspRun, target_uid: int) -> tuple[bool, bool, str | None]:
    """Step 4: descend, close, lift, carry to the hand-over point, release."""
    motion: ArmMotion = run.motion  # type: ignore[attr-defined]
    arm = rig.arm

    def no_contact_but_target() -> None:
        if set(rig.truth.arm_contacts()) - {target_uid}:
            raise GraspFailure("unexpected contact", "while descending")

    try:
        T_a_t = arm.hand_pose() @ motion.T_e_t
        motion.tool_to(
            T_a_t @ make_T(np.eye(3), [0, 0, PREGRASP_M]), 0.05, check=no_contact_but_target
        )
        arm.set_gripper(0.0)
        rig.world.step(240)
        T_a_t = arm.hand_pose() @ motion.T_e_t
        motion.tool_to(make_T(T_a_t[:3, :3], T_a_t[:3, 3] + [0, 0, 0.15]), 0.15)
        grasped = arm.gripper_opening_m() > 0.004 and target_uid in rig.truth.arm_contacts()
        T_a_t = arm.hand_pose() @ motion.T_e_t
        motion.tool_to(
            make_T(T_a_t[:3, :3], np.asarray(rig.world.rig.handover_table)), V_MAX_M_S, max_s=20.0
        )
        arm.set_gripper(0.08)
        rig.world.step(120)
        run.peak_speed_m_s, run.peak_speed_near_person_m_s = motion.peak, motion.peak_near
        return grasped, grasped, None
    except GraspFailure as e:
        arm.stop()
        run.peak_speed_m_s, run.peak_speed_near_person_m_s = motion.peak, motion.peak_near
        return False, False, str(e)
