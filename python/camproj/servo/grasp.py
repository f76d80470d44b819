"""Grasping by visual servoing on the projected arrow (seed Sec. 4, 5.3).

1. The goal: ``T_w_t`` (Eq. 3) and the servo's goal camera pose, the grasp pose raised
   ``PREGRASP_M`` along the approach (Eqs. 4, 5); of the two tool frames, among those
   that can be reached and seen, the one leaving the joints the most room.
2. The arrow (Sec. 3.4) drawn on the side the wrist camera looks at, through the
   patterns' conflict resolution, the longest that the goal image holds with margin
   (:func:`fitted_arrows`); the goal image a′…d′ its vertices seen from the goal pose.
3. The start: the goal backed off along the optical axis, perturbed for the study's
   several start poses (:func:`approach_start`). The wrist view blanked and with the
   arrow; a, b, c, d by Hough on the difference (``_core.arrow_features``), matched by
   the arrow's structure and checked against its table geometry (Sec. 4.3).
4. The projector shows only the four vertices as dots (Sec. 5.3); each point is moved
   to its dot's centroid, then tracked by pyramidal KLT (``_core.klt_track``). Each
   step: the camera pose from the four points (:class:`PoseEstimator`), the pose error
   to the goal, the control law (SIPVS, or ViSP's IBVS / PBVS), the camera twist to
   joint velocities through the arm's Jacobian (damped least squares, null-space
   joint-limit avoidance), speed limits (ISO 10218-1 near the person).
5. Converged (or settled): descend along the approach, close, lift, carry to the
   hand-over point and release (:func:`grasp_and_deliver`). A safety condition
   (features lost, a point leaving the image, a joint limit, contact, too many steps)
   stops the arm and names the failure.

The loop sees the wrist images, the bitmap it chose, the encoders, the arm's model, its
contact sensing and the calibrations (system, hand–eye). Errors against the truth are
computed by the evaluator (:mod:`camproj.trials.grasp_eval`), never fed back.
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
from camproj.frames import inv_T, make_T, nearest_rotation
from camproj.servo.goal import (
    GraspGoal,
    camera_side_direction,
    goal_image,
    grasp_goals,
)
from camproj.servo.handeye import HandEye

PREGRASP_M = 0.10  # the servo's goal: the grasp pose raised along the approach
ARROW_STROKE_M = 0.007  # thin enough for one Hough line per stroke
ARROW_CLEARANCE_M = 0.05  # tip to the object's reach: clear of what the object hides
ARROW_MIN_M = 0.09
ARROW_LENGTHS_M = (0.16, 0.14, 0.12, 0.10, 0.08)  # longest first: a wide target for PnP
GOAL_MARGIN_PX = 30
GRASP_HEAD_DEG = 45.0  # a wider head than the numbers' arrows: c, d farther apart
DT_S = 0.05  # control period
MAX_STEPS = 400
DESCENT_M_S = 0.05
LIFT_M = 0.15
LIFT_M_S = 0.15
HELD_MIN_M = 0.004  # a closed gripper narrower than this holds nothing
HOUGH_THRESHOLD = 40
KINECT_DOT_WINDOW_PX = 5
DOT_LIT_FRACTION = 0.6  # a dot partly shadowed moves its centroid by pixels
DOT_RADIUS_M = 0.004  # the tracked dots' radius on the table
DOT_SEARCH_PX = 40.0
GAIN = 1.0
BACKOFF_M = 0.12  # the start: the goal backed off along the optical axis
START_SHIFT_M = 0.03
START_ROLL_DEG = 20.0
START_TILT_DEG = 6.0
SETTLED_S = 1.0
SETTLED_PX = 3.0
LOST_FRAMES = 3
V_MAX_M_S = 0.5  # tool speed bound everywhere
V_PERSON_M_S = 0.25  # within PERSON_RADIUS of the hand-over point (ISO 10218-1)
DAMPING = 0.02
CONVERGED_PX = 1.0
CONVERGED_M = 0.002
CONVERGED_DEG = 0.3
NULL_GAIN = 0.5  # joint-limit avoidance in the null space, rad/s at a joint's limit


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


def arrow_for_grasp(
    obj: object, goal: GraspGoal, cal: Calibration, limits: DesignLimits | None = None,
    length_m: float = ARROW_MIN_M,
) -> PatternSpec:  # fmt: skip
    """The arrow of Sec. 3.4 pointing at the object from the side the wrist camera looks
    at at the goal pose (so it stays in view during the approach, Sec. 4.1), at least
    ``length_m`` long; with ``limits`` it goes through the patterns' conflict
    resolution, clear of every other object and on the table."""
    from dataclasses import replace

    from camproj.feedback.design import TablePlane, design, finalise

    n = cal.plane_w[:3] / np.linalg.norm(cal.plane_w[:3])
    u = camera_side_direction(goal, cal.plane_w)
    ext = np.array(obj.extent_m, dtype=float)
    ext[0] = length_m
    aimed = replace(obj, w_w=u, w_prime_w=np.cross(n, u), extent_m=ext)
    if limits is not None:
        plane = TablePlane(inv_T(cal.T_w_table))
        (spec,) = design([aimed], plane, limits, force_kind="arrow", head_deg=GRASP_HEAD_DEG)
        return replace(spec, stroke_m=ARROW_STROKE_M)
    reach = 0.5 * float(max(obj.extent_m[0], obj.extent_m[1]))
    segs = arrow_segments(length_m, reach + ARROW_CLEARANCE_M, GRASP_HEAD_DEG)
    return finalise(PatternSpec(1, "arrow", segs, ARROW_STROKE_M, obj.p_pi_w, u, np.cross(n, u)))


def arrow_vertices(spec: PatternSpec) -> np.ndarray:
    """a, b, c, d (Sec. 4.3) of an arrow pattern, in the Kinect frame."""
    segs = spec.segments_w
    return np.array([segs[0][0], segs[0][1], segs[1][1], segs[2][1]])


def fitted_arrows(
    obj: object, goal: GraspGoal, T_w_cgoal: np.ndarray, cal: Calibration, K: np.ndarray,
    size_px: tuple, limits: DesignLimits | None = None,
) -> tuple[list[PatternSpec], str]:  # fmt: skip
    """The grasp arrows (``ARROW_LENGTHS_M``, longest first) that are shown and whose four
    vertices lie inside the goal image with ``GOAL_MARGIN_PX`` to spare (Sec. 4.1: the
    pattern is made so the wrist camera sees it at the goal; a wide target makes the pose
    from four points well conditioned); and why none, if none."""
    W, H = size_px
    why, out = "no arrow length fits", []
    for L in ARROW_LENGTHS_M:
        spec = arrow_for_grasp(obj, goal, cal, limits, length_m=L)
        if not spec.shown:
            why = f"no room for the arrow ({spec.adjustment})"
            continue
        px = goal_image(arrow_vertices(spec), T_w_cgoal, K)
        m = GOAL_MARGIN_PX
        if np.all(px >= m) and np.all(px[:, 0] <= W - m) and np.all(px[:, 1] <= H - m):
            out.append(spec)
        else:
            why = "arrow out of the goal view"
    return out, ("" if out else why)


def dots_bitmap(
    points_w: np.ndarray, cal: Calibration, radius_m: float = DOT_RADIUS_M
) -> np.ndarray:
    """The projector bitmap of the four vertices as dots (Sec. 5.3): each the projector
    image of a circle of ``radius_m`` on the table, so the dots are round where they
    land — a disc in the projector lands as an ellipse stretched along the rays at
    grazing incidence, whose bright part sits off its centre."""
    n = cal.plane_w[:3] / np.linalg.norm(cal.plane_w[:3])
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    a = np.linspace(0.0, 2 * np.pi, 32, endpoint=False)
    ring = radius_m * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)
    bitmap = np.zeros((cal.projector.height, cal.projector.width), np.uint8)
    for X in np.asarray(points_w, dtype=float):
        px = cal.project_to_projector(X + ring)
        poly = np.round(px * 16).astype(np.int32)  # 4 fractional bits
        cv2.fillPoly(bitmap, [poly], 255, lineType=cv2.LINE_AA, shift=4)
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


def _dot_centroid(
    img: np.ndarray, x: float, y: float, r: int, background: float | None = 0.0,
    min_peak: float = 0.0,
) -> np.ndarray | None:  # fmt: skip
    """The intensity centroid of the dot in the (2r+1)² window of ``img`` about (x, y):
    the part standing above half way from the background to the peak (the dot, not its
    halo). ``background``: a level (0 for a difference image), or None for the median of
    the window's border (the table around a dot). None where the window leaves the image,
    holds no light, or its peak is less than ``min_peak`` above the background."""
    x0, y0 = int(round(x)) - r, int(round(y)) - r
    x1, y1 = x0 + 2 * r + 1, y0 + 2 * r + 1
    H, W = img.shape
    if x0 < 0 or y0 < 0 or x1 > W or y1 > H:
        return None
    win = img[y0:y1, x0:x1]
    if background is None:
        border = np.concatenate([win[0], win[-1], win[1:-1, 0], win[1:-1, -1]])
        background = float(np.median(border))
    if float(win.max()) - background < min_peak:
        return None
    w = np.clip(win - 0.5 * (win.max() + background), 0.0, None)
    m = float(w.sum())
    if m <= 0:
        return None
    ys, xs = np.mgrid[y0:y1, x0:x1]
    return np.array([(xs * w).sum() / m, (ys * w).sum() / m])


def _snap(diff: np.ndarray, px: np.ndarray, radius_px: int, iterations: int) -> np.ndarray:
    out = np.array(px, dtype=float)
    for _ in range(iterations):
        for i, (x, y) in enumerate(out):
            c = _dot_centroid(diff, x, y, radius_px)
            if c is not None:
                out[i] = c
    return out


def snap_to_dots(lit: np.ndarray, dark: np.ndarray, px: np.ndarray, radius_px: int = 9,
                 iterations: int = 3) -> np.ndarray:  # fmt: skip
    """Each point moved to the intensity centroid of the projected dot around it (the
    difference of the view with the dots and the blanked view, Sec. 4.3's differencing):
    Hough's vertices sit up to half a stroke off the dot centres, and KLT keeps an offset
    it starts with."""
    return _snap(cv2.subtract(lit, dark).astype(np.float32), px, radius_px, iterations)


def dots_fully_lit(rig: object, cal: Calibration, points_w: np.ndarray) -> bool:
    """Whether the Kinect sees each of the four dots fully lit: the light of each (lit
    minus blanked, in a window about its centroid near the designed point's image,
    :func:`snap_to_dots`) at least ``DOT_LIT_FRACTION`` of the brightest one's. A dot
    mostly in an object's shadow (from the projector) or hidden shows less: its centroid
    is not the vertex. (The Kinect's own estimate of where a dot lands, its pixels met
    with the table, is less accurate than the design: 0.55 mm mean, outliers of 3 mm,
    against 0.35 mm over scenes 7000–7009; the design is used.)"""
    kinect = rig.kinect
    rig.projector.blank()
    dark = _grey(kinect.capture().rgb)
    rig.projector.show(dots_bitmap(points_w, cal))
    lit = _grey(kinect.capture().rgb)
    rvec, _ = cv2.Rodrigues(np.eye(3))
    uv0, _ = cv2.projectPoints(points_w, rvec, np.zeros(3), cal.kinect.K, cal.kinect_dist)
    uv0 = uv0.reshape(-1, 2)
    r = KINECT_DOT_WINDOW_PX
    diff = cv2.subtract(lit, dark).astype(np.float32)
    uv = _snap(diff, uv0, r, 3)
    ij = np.round(uv).astype(int)
    mass = np.array(
        [diff[max(0, v - r) : v + r + 1, max(0, u - r) : u + r + 1].sum() for u, v in ij]
    )
    seen = np.linalg.norm(uv - uv0, axis=1) < r
    return bool(np.all(seen) and mass.min() >= DOT_LIT_FRACTION * mass.max())


def recentre_on_dots(img: np.ndarray, px: np.ndarray, radius_px: np.ndarray) -> np.ndarray:
    """Each tracked point moved to the intensity centroid of its dot in ``img`` alone (the
    window's background the median of its border, :func:`_dot_centroid`). KLT runs frame
    to frame, so its small errors add up over a servo run (about 1 px in 100 steps while
    the dots grow); this keeps the points on the dots. A window without a clear dot (its
    peak less than ``HOUGH_THRESHOLD / 2`` above the background) leaves its point as KLT
    put it."""
    out = np.array(px, dtype=float)
    grey = img.astype(np.float64)
    for i, ((x, y), r) in enumerate(zip(out, np.asarray(radius_px, dtype=int))):
        c = _dot_centroid(grey, x, y, int(r), background=None, min_peak=HOUGH_THRESHOLD / 2)
        if c is not None:
            out[i] = c
    return out


def find_dots(lit: np.ndarray, dark: np.ndarray, px_guess: np.ndarray,
              max_px: float = DOT_SEARCH_PX) -> np.ndarray:  # fmt: skip
    """The four projected dots near the Hough estimates of a, b, c, d: the blobs of the
    lit-minus-blanked view (connected components), each estimate moved to the nearest
    unclaimed blob within ``max_px``, then refined to its intensity centroid
    (:func:`snap_to_dots`). A vertex Hough placed off its dot (an end of a stroke fading
    with the projector's fall-off) gets its own dot back."""
    diff = cv2.subtract(lit, dark)
    thr = max(HOUGH_THRESHOLD // 2, int(0.3 * diff.max()))
    n, _, stats, cents = cv2.connectedComponentsWithStats((diff >= thr).astype(np.uint8))
    blobs = [cents[i] for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= 3]
    out = np.array(px_guess, dtype=float)
    if blobs:
        B = np.array(blobs)
        d = np.linalg.norm(out[:, None, :] - B[None], axis=2)
        taken: set[int] = set()
        for i in np.argsort(d.min(axis=1)):  # the surest first
            for j in np.argsort(d[i]):
                if d[i, j] > max_px:
                    break
                if j not in taken:
                    taken.add(int(j))
                    out[i] = B[j]
                    break
    return snap_to_dots(lit, dark, out)


class PoseEstimator:
    """The camera pose in the Kinect frame from the four tracked points (their table
    positions are known), steadied by the arm's odometry.

    A PnP pose of a small coplanar target seen from afar is poorly conditioned (about
    1 px on the points moves the pose by centimetres and degrees at 0.6 m). The camera's
    motion between frames is known much better, from the encoders and the hand–eye
    calibration (``T_a_c = T_a_e T_e_c``). Each frame's PnP gives one reading of the
    arm's frame in the Kinect frame, ``A_k = T_w_c,k inv(T_a_c,k)``; their weighted mean,
    with weights growing with the target's size in the image (its fourth power: PnP's
    depth and tilt errors fall as the square of the size) and a forgetting factor (the
    hand–eye error makes the readings drift a little with the arm's configuration), is
    the estimate ``Â``, and the pose is ``Â T_a_c,k``. No prior knowledge of where the arm
    stands: ``Â`` is learnt from the arrow alone (the seed's Sec. 4 point)."""

    def __init__(self, points_w: np.ndarray, K: np.ndarray, dist: np.ndarray,
                 forget: float = 0.95) -> None:  # fmt: skip
        self.points_w, self.K, self.dist, self.forget = points_w, K, dist, forget
        self.T_w_a: np.ndarray | None = None
        self._W = 0.0
        self._R = np.zeros((3, 3))
        self._t = np.zeros(3)
        self.last_pnp: np.ndarray | None = None

    def update(self, px: np.ndarray, T_a_c: np.ndarray) -> np.ndarray:
        prior = None if self.T_w_a is None else self.T_w_a @ T_a_c
        if prior is None:
            best = pnp_above_table(self.points_w, px, self.K, self.dist)
            ok = best is not None
            if ok:
                _, rv, tv = best
        else:
            T = inv_T(prior)
            rv0, tv0 = cv2.Rodrigues(T[:3, :3])[0], T[:3, 3].reshape(3, 1).copy()
            ok, rv, tv = cv2.solvePnP(
                self.points_w, px, self.K, self.dist, rv0, tv0, useExtrinsicGuess=True,
                flags=cv2.SOLVEPNP_ITERATIVE,
            )  # fmt: skip
        if not ok:
            raise GraspFailure("features lost", "the pose could not be estimated")
        T_w_c = inv_T(make_T(cv2.Rodrigues(rv)[0], tv.reshape(3)))
        self.last_pnp = T_w_c
        A = T_w_c @ inv_T(T_a_c)
        size = float(np.linalg.norm(px - px.mean(axis=0), axis=1).mean())
        w = (size / 100.0) ** 4
        self._W = self.forget * self._W + w
        self._R = self.forget * self._R + w * A[:3, :3]
        self._t = self.forget * self._t + w * A[:3, 3]
        self.T_w_a = make_T(nearest_rotation(self._R), self._t / self._W)
        return self.T_w_a @ T_a_c


class ArmMotion:
    """Camera or tool twists to joint velocities (damped least squares), with limits."""

    def __init__(self, rig: object, he: HandEye, T_e_t: np.ndarray, T_arm_person: np.ndarray,
                 person_radius_m: float) -> None:  # fmt: skip
        self.rig, self.arm, self.he, self.T_e_t = rig, rig.arm, he, T_e_t
        self.person = T_arm_person[:3, 3]
        self.person_radius_m = person_radius_m
        self.peak_near = 0.0
        self.peak = 0.0
        self.on_tick: object = None  # called after each motion step (recording)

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
    with the arrow, and the Hough features of their difference (seed Sec. 4.3). The
    Hough band follows the strokes' half width in the image (twice the mean of the
    mask's distance transform: across a stroke it rises evenly from 0 to the half
    width), so a near, thick arrow gives one line per stroke."""
    rig.projector.blank()
    dark = _grey(rig.wrist.capture())
    rig.projector.show(bitmap)
    lit = _grey(rig.wrist.capture())
    diff = np.ascontiguousarray(cv2.absdiff(lit, dark))
    mask = (diff >= HOUGH_THRESHOLD).astype(np.uint8)
    dt = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
    half_width = 2.0 * float(dt[mask > 0].mean()) if mask.any() else 0.0
    band = float(np.clip(half_width + 1.0, 3.0, 15.0))
    return _core.arrow_features(
        diff, threshold=HOUGH_THRESHOLD, band=band, min_length=max(15.0, 4 * band)
    )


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


def approach_start(T_w_cgoal: np.ndarray, start: int) -> np.ndarray:
    """The camera's start pose for a servo run: the goal camera pose backed off
    ``BACKOFF_M`` along its optical axis (the arrow then sits where the goal image has
    it, at about half the size) and, for ``start`` > 0, moved by a perturbation drawn
    from ``start`` (±``START_SHIFT_M`` per axis, ±``START_ROLL_DEG`` about the optical
    axis, ±``START_TILT_DEG`` about the others): the study's several start poses."""
    T = T_w_cgoal @ make_T(np.eye(3), [0.0, 0.0, -BACKOFF_M])
    if start <= 0:
        return T
    rng = np.random.default_rng(1000 + int(start))
    shift = rng.uniform(-START_SHIFT_M, START_SHIFT_M, 3)
    rot = np.radians(
        [rng.uniform(-START_TILT_DEG, START_TILT_DEG), rng.uniform(-START_TILT_DEG, START_TILT_DEG),
         rng.uniform(-START_ROLL_DEG, START_ROLL_DEG)]
    )  # fmt: skip
    return T @ make_T(cv2.Rodrigues(rot)[0], shift)


def _plan_goal(
    arm: object, cal: Calibration, he: HandEye, obj: object, goal: GraspGoal,
    T_e_t: np.ndarray, limits: DesignLimits | None, start: int,
) -> dict | str:  # fmt: skip
    """For one of the goals: its arrow fitted to the goal view, and the joints at the
    goal, at the grasp below it and at the start (inverse kinematics through the arm's
    frame from the hand–eye calibration); or why it cannot be used."""
    K, W, H = he.wrist.K, he.wrist.width, he.wrist.height
    T_w_cgoal = pregrasp_camera(goal)
    arrows, why = fitted_arrows(obj, goal, T_w_cgoal, cal, K, (W, H), limits)
    if not arrows:
        return why
    T_a_w = inv_T(he.T_w_a)
    # the goal (and the grasp below it) first, from the taught poses and a spread of
    # others; then the start from the goal's branch, so the servo has not far to go
    seeds = [arm.joint_positions(), *arm.start_pose_candidates(), *arm.ik_seeds()]
    q_goal = arm.inverse_kinematics(T_a_w @ T_w_cgoal @ inv_T(he.T_e_c), seeds, roomiest=True)
    q_grasp = None if q_goal is None else arm.inverse_kinematics(
        T_a_w @ goal.T_w_t @ inv_T(T_e_t), [q_goal]
    )  # fmt: skip
    if q_grasp is None:
        return "unreachable: the goal pose"
    T_w_cstart = approach_start(T_w_cgoal, start)
    q_start = arm.inverse_kinematics(T_a_w @ T_w_cstart @ inv_T(he.T_e_c), [q_goal, *seeds])
    if q_start is None:
        return "unreachable: the start pose"
    margin = min(arm.limit_margin(q) for q in (q_goal, q_grasp, q_start))
    return {"goal": goal, "T_w_cgoal": T_w_cgoal, "arrows": arrows, "q_start": q_start,
            "margin": margin}  # fmt: skip


def servo_to_goal(
    rig: object, cal: Calibration, he: HandEye, obj: object, controller: str = "sipvs",
    gain: float = GAIN, max_steps: int = MAX_STEPS,
    limits: DesignLimits | None = None, start: int = 0, on_step: object = None,
) -> GraspRun:  # fmt: skip
    """Steps 1–3 of the module doc: returns the run (``failure`` set if it stopped).

    Getting to the start: the arm moves to the start pose (:func:`approach_start`) by
    its inverse kinematics, through the arm's frame in the Kinect frame from the
    hand–eye calibration (``he.T_w_a``); that frame places the start and checks that
    the goal and the grasp are reachable, and nothing else: the goal pose, the goal
    image and the servo use only the wrist camera, the arrow and the encoders (the
    seed's Sec. 4 point). ``on_step(run)``
    is called after each control step (the evaluator's hook; the loop never reads it).
    """
    arm, wrist = rig.arm, rig.wrist
    K, dist = he.wrist.K, he.wrist_dist
    W, H = he.wrist.width, he.wrist.height
    T_e_t = arm.tool_in_hand()
    arm.set_gripper(0.08)
    goals = grasp_goals(obj, cal.plane_w, T_e_t, he.T_e_c)
    tried, plans = [], []
    for goal in goals:
        plan = _plan_goal(arm, cal, he, obj, goal, T_e_t, limits, start)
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
            if dots_fully_lit(rig, cal, pts_w):
                break
        else:
            tried.append("a dot of every arrow in an object's shadow")
            continue
        run = GraspRun(plan["goal"], pts_w, goal_image(pts_w, T_w_cgoal, K), T_w_cgoal, controller)
        arm.move_to(plan["q_start"])
        try:
            px = locate_arrow(rig, render_bitmap([arrow], cal)[0], pts_w, K, dist)
        except GraspFailure as e:
            tried.append(str(e))
            continue
        break
    else:
        run = run or GraspRun(goals[0], np.zeros((4, 3)), np.zeros((4, 2)))
        run.failure = "; ".join(tried) or "no goal"
        return run
    goal_px = run.goal_px
    s_star = _normalised(goal_px, K)
    rig.projector.blank()
    dark = _grey(wrist.capture())
    rig.projector.show(dots_bitmap(pts_w, cal))  # Sec. 5.3: only the four vertices
    img = wrist.capture()
    prev = _grey(img)
    px = find_dots(prev, dark, px)
    run.first_wrist, run.first_px = img, px.copy()
    estimator = PoseEstimator(pts_w, K, dist)
    law = _controller(controller, gain)
    motion = ArmMotion(rig, he, T_e_t, make_T(np.eye(3), rig.world.rig.handover_table),
                       rig.world.rig.person_radius_m)  # fmt: skip
    run.motion = motion  # type: ignore[attr-defined]
    depths = np.full(4, float(np.linalg.norm(T_w_cgoal[:3, 3] - pts_w.mean(axis=0))))
    v_prev = np.zeros(6)
    s_prev = _normalised(px, K)
    lost = 0
    best_err, best_k = np.inf, 0
    try:
        for k in range(max_steps):
            T_w_c = estimator.update(px, arm.hand_pose() @ he.T_e_c)
            T_g_c = inv_T(T_w_cgoal) @ T_w_c
            p_err = np.concatenate([T_g_c[:3, 3], cv2.Rodrigues(T_g_c[:3, :3])[0].reshape(3)])
            s = _normalised(px, K)
            sdot = (s - s_prev) / DT_S if k else np.zeros((4, 2))
            twist, depths = law(s, s_star, p_err, depths, v_prev, sdot)
            img_err = float(np.linalg.norm(px - goal_px, axis=1).mean())
            t_err = float(np.linalg.norm(p_err[:3]))
            r_err = float(np.degrees(np.linalg.norm(p_err[3:])))
            run.steps.append(Step(k * DT_S, img_err, t_err, r_err, twist.copy()))
            run.last_wrist, run.last_px = img, px.copy()
            if on_step is not None:
                on_step(run)
            if img_err < CONVERGED_PX and t_err < CONVERGED_M and r_err < CONVERGED_DEG:
                break
            # the stopping rule when noise keeps the errors from reaching the bounds
            # (seed Sec. 5.3): no progress on the image error for SETTLED_S
            if img_err < best_err - 0.05:
                best_err, best_k = img_err, k
            elif (k - best_k) * DT_S > SETTLED_S and img_err < SETTLED_PX:
                break
            motion.apply(twist, he.T_e_c, DT_S)
            touched = arm.contact_links()
            if touched:
                raise GraspFailure("unexpected contact", f"arm link {min(touched)}, servoing")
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
                # the dots' radius in the image from the estimated distance to them
                dist_m = np.linalg.norm(pts_w - T_w_c[:3, 3], axis=1)
                r_px = np.clip(2.0 * K[0, 0] * DOT_RADIUS_M / dist_m, 6, 30)
                s_prev, px, prev = s, recentre_on_dots(nxt, new, r_px), nxt
            v_prev = twist
        else:
            raise GraspFailure("too many steps", f"not converged in {max_steps}")
    except GraspFailure as e:
        arm.stop()
        run.failure = str(e)
    arm.stop()
    run.peak_speed_m_s, run.peak_speed_near_person_m_s = motion.peak, motion.peak_near
    return run


def grasp_and_deliver(rig: object, run: GraspRun, on_phase: object = None) -> str | None:
    """Step 4: descend along the approach to the grasp pose, close, lift, carry to the
    hand-over point (reduced speed near the person), release; None, or the named
    failure that stopped the arm. ``on_phase(name)`` is called at "closed", "lifted" and
    "at hand-over" (the evaluator's hook). The fingers may touch (the object between
    them); any other link touching something stops the arm."""
    motion: ArmMotion = run.motion  # type: ignore[attr-defined]
    arm = rig.arm

    def fingers_only() -> None:
        other = arm.contact_links() - arm.finger_links()
        if other:
            raise GraspFailure("unexpected contact", f"arm link {min(other)}")

    def phase(name: str) -> None:
        if on_phase is not None:
            on_phase(name)

    try:
        T_a_t = arm.hand_pose() @ motion.T_e_t
        motion.tool_to(
            T_a_t @ make_T(np.eye(3), [0, 0, PREGRASP_M]), DESCENT_M_S, check=fingers_only
        )
        arm.set_gripper(0.0)
        rig.world.step(240)
        phase("closed")
        if arm.gripper_opening_m() < HELD_MIN_M:
            raise GraspFailure("nothing grasped", "the fingers closed on nothing")
        T_a_t = arm.hand_pose() @ motion.T_e_t
        lifted = make_T(T_a_t[:3, :3], T_a_t[:3, 3] + [0, 0, LIFT_M])
        motion.tool_to(lifted, LIFT_M_S, check=fingers_only)
        phase("lifted")
        handover = make_T(T_a_t[:3, :3], np.asarray(rig.world.rig.handover_table))
        motion.tool_to(handover, V_MAX_M_S, check=fingers_only, max_s=20.0)
        if arm.gripper_opening_m() < HELD_MIN_M:
            raise GraspFailure("dropped", "the object slipped on the way")
        phase("at hand-over")
        arm.set_gripper(0.08)
        rig.world.step(120)
        return None
    except GraspFailure as e:
        arm.stop()
        return str(e)
    finally:
        run.peak_speed_m_s, run.peak_speed_near_person_m_s = motion.peak, motion.peak_near
