"""Top-down or side grasps, chosen by clearance and reachability (seed Sec. 5.3, Fig. 18).

The seed's Fig. 18 shows the grasping direction following the target's pose. Here the
servo always runs on the arrow to the top-down pre-grasp camera pose (the one view of the
arrow the goal image is made for); what follows it may approach from the side:

- **Top** (:func:`camproj.servo.goal.grasp_goals`): the tool straight down the table
  normal, the fingers closing across x₂. Its clearance (:func:`top_blocked`): the bodies
  that come down with the tool, each a footprint about the grasp point (in the grasp's
  x₂, x₁) and the height of its lowest point above the tool point, from the Panda
  URDF's collision meshes (``franka_panda/panda.urdf``; the tool point, ``panda_grasptarget``,
  is 0.105 m below the hand's origin): the open fingers (``open/2 + FINGER_M`` along
  x₂, ``FINGER_DEPTH_M`` along x₁, their tips 7 mm below the tool point), the hand's
  body (``hand.obj``: −0.104…0.100 m along the closing axis, ±0.032 m across, its
  lowest point ``PALM_M`` = 0.039 m above the tool point) and link 7 / the flange
  (``link7.obj``: within 0.0905 m of the axis, from 0.105 m above the tool point). The
  descent is straight down, so the grasp pose is where each body is lowest; a
  neighbour (the Kinect's detections: footprint and height) blocks when its footprint
  enters a body's footprint grown by ``CLEAR_M`` and its top is above that body's
  lowest point less ``CLEAR_M``. In round 3's held-out trial 48008 the hand's body,
  which the fingers-only check ignored, came down on an orange 11 cm beside a 2 cm-tall
  target.
- **Top, turned**: where a neighbour blocks the top-down grasp as the servo's goal
  has it (closing across x₂), the hand may be turned about its own axis by joint 7
  (``TOP_TURNS_DEG``, the smallest turn first; the tool point stays, the hand's origin
  is on joint 7's axis) so that the closing line, the hand's long side and link 7 clear
  the neighbours, where the target's footprint measured along the turned closing line
  still fits the fingers (:func:`turn_fits`). A round or narrow target has room to turn;
  a 7 × 10 cm box has none (its span grows past the opening within 10°). In the clutter
  tuning scene 28000 the hand's body came down on a 9 cm cup beside a 3.5 cm sponge
  (refused, the sponge leaves no turn); round 4's held-out 50004 was the same refusal
  beside a 9 cm cup. A turn also asks the Kinect's depth itself (:func:`landing_unclear`):
  the turned fingers' landing seen free, since a target detected too narrow looks
  turnable: in 28000 the sponge (70 mm wide) was detected 23 mm
  wide and 36 mm off its centre, the hand turned by −15° and the fingers closed 39 mm
  off its centre, 68° off its axis (dropped); the sponge's rest was hidden behind the
  cup from the Kinect (no reading there), which is why a check on the depth's points
  alone found nothing.
- **Side**: for a tall object (``SIDE_MIN_HEIGHT_M``) whose top-down corridor is blocked:
  the tool's approach axis horizontal, along one of the object's horizontal axes ±x₁,
  ±x₂ (the fingers then close across the other one, which must fit the opening with
  ``SIDE_CLEAR_M`` either side), the tool's x axis along the table normal (either way
  up), the grasp point as high as the top grasp's (:func:`side_grasp_height_m`). Its
  clearance: the corridor the hand sweeps, from ``SIDE_BACKOFF_M`` behind the grasp
  point to the object, ``HAND_HALF_WIDTH_M`` either side, holds no neighbour's
  footprint; its reachability: the arm's inverse kinematics at the turn's waypoint
  above the pre-grasp, the pre-grasp and the grasp (through the arm's frame of the
  hand–eye calibration, as for the top goal). Of those that pass, the one with the most
  joint room, then the one most along the arm's reach (from its base to the object).
- **Refused**: top-down blocked and no side grasp (too low, or no clear reachable
  side): a named refusal before the arm moves (``grasp.json``'s ``refusal``), not a
  descent onto the neighbour.

**The side motion** (:func:`camproj.servo.deliver.side_waypoints`, run by
:func:`camproj.servo.deliver.grasp_and_deliver` when ``camproj.app.grasp`` chose
``side``): from the servo's top-down pre-grasp, ``SIDE_RISE_M`` straight up, a
joint-space turn to a waypoint ``SIDE_RISE_M`` above the object's top over the side
pre-grasp, straight down to the pre-grasp, straight in along the approach, close, lift,
carry; no contact is allowed before the way in. ``grasp.json``'s ``approach`` says which
was used and ``approach_why`` why. Not yet working (docs/grasping.md): on a 14 cm box
the turn's joint-space path still brings the hand down onto the box's top.

References
----------
Seed 000, Sec. 4.1 (Eq. 3, the tool frame from the object frame) and Sec. 5.3, Fig. 18.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from camproj.frames import inv_T, make_T
from camproj.perception.detect import DetectedObject
from camproj.rig.protocols import Arm
from camproj.servo.goal import GRASP_BELOW_TOP_M

SIDE_MIN_HEIGHT_M = 0.08  # the hand's lower half (3-4 cm) clears the table at h/2
SIDE_BACKOFF_M = 0.10  # the side pre-grasp: this far back along the approach
SIDE_RISE_M = 0.10  # the side turn's waypoint: above the pre-grasp, this far over the top
# each open finger this clear of the object's side; 0: a 70 mm box in the 80 mm opening
# was turned out of the grasp (tried), but the turn that knocked the 50 mm box over may
# have done it too, so no clearance is asked for until the turn is fixed
SIDE_CLEAR_M = 0.0
SIDE_MAX_DEPTH_M = 0.09  # the object's extent along the approach: the palm 4.5 cm back
FINGER_M = 0.012  # a finger's thickness beyond the opening
FINGER_DEPTH_M = 0.011  # a finger's half depth along x₁
FINGER_TIP_BELOW_M = 0.007  # the fingertips below the tool point (URDF: 0.0584 + 0.0538 - 0.105)
HAND_HALF_WIDTH_M = 0.104  # the Panda hand's half width along its closing axis (hand.obj)
HAND_HALF_DEPTH_M = 0.032  # the hand's half depth across it (hand.obj: ±0.0316)
PALM_M = 0.039  # the hand body's lowest point above the tool point (0.105 - 0.066, hand.obj)
LINK7_RADIUS_M = 0.0905  # link 7 / the flange: within this of the axis (link7.obj)
LINK7_ABOVE_M = 0.105  # ... from this high above the tool point (hand origin at 0.105)
CLEAR_M = 0.01  # the detections' footprint and height error allowed for (not tuned)
# the hand's turns about its axis tried when the top-down grasp is blocked, smallest first
# (15° steps, set a priori: the symmetric gripper needs no more than ±90°)
TOP_TURNS_DEG = (15.0, -15.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0, 75.0, -75.0, 90.0)


@dataclass
class Approach:
    kind: str  # "top", "side" or "refused" (why: the named refusal)
    T_w_t: np.ndarray | None = None  # side: the grasp tool pose (Kinect frame)
    why: str = ""  # why this approach
    turn_rad: float = 0.0  # top: the hand's turn by joint 7 before the descent


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _footprint(o: DetectedObject) -> np.ndarray:
    """A neighbour's footprint outline (Kinect frame), its edges sampled every 5 mm or
    finer: its hull, else its box."""
    hull = _hull(o)
    pts = [hull]
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        k = int(np.ceil(np.linalg.norm(b - a) / 0.005))
        if k > 1:
            pts.append(a + np.linspace(0, 1, k + 1)[1:-1, None] * (b - a))
    return np.concatenate(pts)


def _hull(o: DetectedObject) -> np.ndarray:
    """A detection's footprint outline's corners (Kinect frame): its hull, else its box."""
    if len(o.footprint_w) >= 3:
        return np.asarray(o.footprint_w, dtype=float)
    c, e = np.asarray(o.p_pi_w), np.asarray(o.extent_m)
    x1, x2 = o.axes_w[:, 0], o.axes_w[:, 1]
    return np.array([c + sx * e[0] / 2 * x1 + sy * e[1] / 2 * x2
                     for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])  # fmt: skip


def turned_axes(obj: DetectedObject, turn_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(x₁′, x₂′): the grasp's axes with the hand turned by ``turn_rad`` about its own
    axis (joint 7; the tool's z points down the table normal, so a positive turn of the
    joint turns the closing line from x₂ toward x₁): x₂′ = cos·x₂ + sin·x₁ is the
    closing line, x₁′ = cos·x₁ − sin·x₂ across it (seed Sec. 4.1's tool frame, Eq. 3:
    tool x = x₁, y = −x₂, z = −x₃)."""
    x1, x2 = obj.axes_w[:, 0], obj.axes_w[:, 1]
    c, s = np.cos(turn_rad), np.sin(turn_rad)
    return c * x1 - s * x2, c * x2 + s * x1


def closing_span_m(obj: DetectedObject, turn_rad: float = 0.0) -> float:
    """The target's footprint's extent along the closing line turned by ``turn_rad``."""
    a = (_hull(obj) - np.asarray(obj.p_pi_w)) @ turned_axes(obj, turn_rad)[1]
    return float(a.max() - a.min())


def turn_fits(obj: DetectedObject, turn_rad: float, open_m: float) -> bool:
    """Whether the fingers, opened by ``open_m``, still hold the target turned by
    ``turn_rad``: its span along the turned closing line fits the opening and leaves the
    fingers at least the clearance they had untouched, or ``CLEAR_M`` each side (the
    detection's footprint error) where that is less."""
    span = closing_span_m(obj, turn_rad)
    return span <= open_m and span <= max(closing_span_m(obj), open_m - 2 * CLEAR_M) + 1e-6


LAND_SHARE = 0.25  # half of one finger's samples not seen free: the landing unclear
LAND_STEP_M = 0.004  # the samples' spacing over a finger's landing box


def landing_unclear(obj: DetectedObject, depth_m: np.ndarray, K: np.ndarray, plane_w: np.ndarray,
                    open_m: float, turn_rad: float = 0.0,
                    labels: np.ndarray | None = None) -> bool:  # fmt: skip
    """Whether the landing of the turned fingers is unclear: :func:`landing_unseen` at
    least ``LAND_SHARE``."""
    return landing_unseen(obj, depth_m, K, plane_w, open_m, turn_rad, labels) >= LAND_SHARE


def landing_unseen(obj: DetectedObject, depth_m: np.ndarray, K: np.ndarray,
                   plane_w: np.ndarray, open_m: float, turn_rad: float = 0.0,
                   labels: np.ndarray | None = None) -> float:  # fmt: skip
    """The share of the open fingers' landing the Kinect does not see free, the hand
    turned by ``turn_rad``: points every ``LAND_STEP_M`` over each finger's box (from the opening's
    half out to the finger's outside, grown outward by ``CLEAR_M``; its depth grown by
    ``CLEAR_M``) at the fingertips' height at the grasp, each looked at along its ray in
    the depth frame (``depth_m``, intrinsics ``K``; Eq. 1, X = z K⁻¹ (u, v, 1)). A point
    is seen free where the reading is at least its own depth less ``CLEAR_M``; hidden
    behind the target itself (its region in ``labels``, the detection's region image)
    it counts as free, the target's own far side; it is *not* free where the surface read
    lies over the finger's box (a surface above the fingertips: the finger would land on
    it), where something else stands in front (a neighbour hides it), where there is no
    reading (the simulated Kinect drops single pixels: a share, not a count) or it is out
    of the image. The target's and the neighbours' footprints do not enter: a target detected
    smaller than it is, or its part hidden behind a neighbour, shows here."""
    n = np.asarray(plane_w[:3], dtype=float)
    n = n / np.linalg.norm(n)
    z_tips = side_grasp_height_m(float(obj.extent_m[2])) - FINGER_TIP_BELOW_M
    x1, x2 = (_unit(v - (v @ n) * n) for v in turned_axes(obj, turn_rad))
    lo, hi = open_m / 2, open_m / 2 + FINGER_M + CLEAR_M
    half = FINGER_DEPTH_M + CLEAR_M
    a = np.arange(lo, hi + 1e-9, LAND_STEP_M)
    b = np.arange(-half, half + 1e-9, LAND_STEP_M)
    A_, B_ = (g.ravel() for g in np.meshgrid(np.concatenate([a, -a]), b))
    c = np.asarray(obj.p_pi_w, dtype=float)
    X = c + z_tips * n + A_[:, None] * x2 + B_[:, None] * x1
    Z = X[:, 2]
    u = np.round(K[0, 0] * X[:, 0] / Z + K[0, 2]).astype(int)
    v = np.round(K[1, 1] * X[:, 1] / Z + K[1, 2]).astype(int)
    H, W = depth_m.shape
    inside = (Z > 0) & (u >= 0) & (u < W) & (v >= 0) & (v < H)
    ui, vi = np.where(inside, u, 0), np.where(inside, v, 0)
    D = np.where(inside, np.asarray(depth_m, dtype=float)[vi, ui], 0.0)
    free = (D > 0) & (D >= Z - CLEAR_M)
    P = X * (D / np.maximum(Z, 1e-9))[:, None] - c  # the surface read, about the target
    pa, pb = np.abs(P @ x2), np.abs(P @ x1)
    over = (pa >= lo) & (pa <= hi) & (pb <= half)  # above a finger's box
    if labels is not None:
        own = np.where(inside, labels[vi, ui], -1) == obj.label
        free |= (D > 0) & ~over & own
    return float(np.mean(~(free & inside)))


def _in_box(pts: np.ndarray, centre: np.ndarray, u: np.ndarray, v: np.ndarray,
            u_range: tuple[float, float], v_half: float) -> bool:  # fmt: skip
    """Whether any point lies in the box ``u`` in ``u_range``, ``|v|`` ≤ ``v_half`` about
    ``centre`` (in the table plane)."""
    d = pts - centre
    a, b = d @ u, d @ v
    return bool(np.any((a >= u_range[0]) & (a <= u_range[1]) & (np.abs(b) <= v_half)))


def top_blocked(obj: DetectedObject, others: list[DetectedObject], open_m: float,
                turn_rad: float = 0.0) -> str:  # fmt: skip
    """What a neighbour blocks at the top-down grasp ("" if nothing): the open fingers,
    the hand's body or link 7, each checked at the grasp pose (the descent's lowest) by
    footprint and height (module docstring; seed Sec. 4.1's tool frame, Eq. 3, placed by
    :func:`camproj.servo.goal.grasp_goals`). The footprints are in the grasp's axes: x₂
    the closing axis, x₁ across it, both turned by ``turn_rad`` (:func:`turned_axes`)."""
    x1, x2 = turned_axes(obj, turn_rad)
    c = np.asarray(obj.p_pi_w, dtype=float)
    z_tool = side_grasp_height_m(float(obj.extent_m[2]))  # the top grasp's height
    g = CLEAR_M
    reach = open_m / 2 + FINGER_M
    boxes = (  # (name, half along x₂, half along x₁, lowest point above the tool point)
        ("the open fingers", reach, FINGER_DEPTH_M, -FINGER_TIP_BELOW_M),
        ("the hand's body", HAND_HALF_WIDTH_M + g, HAND_HALF_DEPTH_M + g, PALM_M),
    )
    for o in others:
        pts = _footprint(o)
        top = float(o.extent_m[2])
        for name, half2, half1, low in boxes:
            if top > z_tool + low - g and _in_box(pts, c, x2, x1, (-half2, half2), half1):
                return f"{name} would come down on object {o.number}"
        if top > z_tool + LINK7_ABOVE_M - g:
            d = pts - c
            r = np.hypot(d @ x1, d @ x2)
            if np.any(r <= LINK7_RADIUS_M + g):
                return f"link 7 would come down on object {o.number}"
    return ""


def side_grasp_height_m(height_m: float) -> float:
    """The side grasp's height above the table: the top grasp's
    (``goal.GRASP_BELOW_TOP_M`` under the top, at least half the height): at half the
    height of a 14 cm box the forearm (link 6) came down on the table (tried)."""
    return max(0.5 * height_m, height_m - GRASP_BELOW_TOP_M)


def side_pregrasp(T_w_t: np.ndarray, normal_w: np.ndarray, height_m: float,
                  backoff_m: float = SIDE_BACKOFF_M,
                  rise_m: float = SIDE_RISE_M) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The side grasp ``T_w_t``'s pre-grasp (``backoff_m`` behind it along the approach)
    and the turn's waypoint above it (``rise_m`` over the object's top, the object
    ``height_m`` tall on the table of normal ``normal_w``): (high, pre), same frame."""
    pre = T_w_t @ make_T(np.eye(3), [0.0, 0.0, -backoff_m])
    high = pre.copy()
    high[:3, 3] += (height_m - side_grasp_height_m(height_m) + rise_m) * _unit(normal_w[:3])
    return high, pre


def side_goals(obj: DetectedObject, plane_w: np.ndarray, open_m: float) -> list[tuple]:
    """The side grasps the gripper can hold: (approach direction d, tool pose ``T_w_t``)
    for d along ±x₁ (closing across x₂) and ±x₂ (across x₁) where the closing extent fits
    the opening and the extent along d the palm's reach."""
    n = _unit(np.asarray(plane_w[:3], dtype=float))
    h = float(obj.extent_m[2])
    grasp = np.asarray(obj.p_pi_w, dtype=float) + side_grasp_height_m(h) * n
    out = []
    for axis, across in ((0, 1), (1, 0)):
        if (obj.extent_m[across] > open_m - 2 * SIDE_CLEAR_M
                or obj.extent_m[axis] > SIDE_MAX_DEPTH_M):  # fmt: skip
            continue
        a = obj.axes_w[:, axis] - (obj.axes_w[:, axis] @ n) * n
        for sign in (1.0, -1.0):
            d = sign * _unit(a)
            for up in (-1.0, 1.0):  # the hand either way up about its approach axis
                z, x = d, up * n  # approach along d, the tool's x along the normal
                y = np.cross(z, x)
                out.append((d, make_T(np.column_stack([x, y, z]), grasp)))
    return out


def choose_approach(
    arm: Arm, T_w_a: np.ndarray, T_e_t: np.ndarray, obj: DetectedObject,
    others: list[DetectedObject], plane_w: np.ndarray, open_m: float,
    depth: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Approach:  # fmt: skip
    """Top-down unless a neighbour blocks the fingers, the hand or link 7
    (:func:`top_blocked`); then top-down with the hand turned about its axis where the
    target fits the turned fingers and the turned bodies clear; then from the side if
    the object is tall enough and a side grasp has a clear corridor that the arm
    reaches; else ``refused`` (module docstring). The reasons are kept in ``why``.
    ``depth``: the Kinect's depth frame, its intrinsics and the detection's region image
    ``(depth_m, K, labels)``, without which no turn is tried (:func:`landing_unclear`)."""
    blocked = top_blocked(obj, others, open_m)
    if not blocked:
        return Approach("top", why="top-down fingers, hand and link 7 clear")
    for deg in TOP_TURNS_DEG if depth is not None else ():  # the smallest turn first
        turn = float(np.radians(deg))
        if (turn_fits(obj, turn, open_m) and not top_blocked(obj, others, open_m, turn)
                and not landing_unclear(obj, depth[0], depth[1], plane_w, open_m, turn,
                                     depth[2])):  # fmt: skip
            return Approach("top", why=f"top-down, the hand turned by {deg:+.0f}°: untouched, "
                            f"{blocked}", turn_rad=turn)  # fmt: skip
    if float(obj.extent_m[2]) < SIDE_MIN_HEIGHT_M:
        return Approach("refused", why=f"blocked: top-down, {blocked}; too low for a side grasp")
    T_a_w = inv_T(T_w_a)
    base = T_w_a[:3, 3]
    best, best_score, whys = None, (-np.inf, -np.inf), []
    c = np.asarray(obj.p_pi_w, dtype=float)
    for d, T_w_t in side_goals(obj, plane_w, open_m):
        side = np.cross(_unit(plane_w[:3]), d)
        depth = float(obj.extent_m[0] if abs(d @ obj.axes_w[:, 0]) > 0.7 else obj.extent_m[1])
        # behind = along -d from the grasp point: the fingers beside the object, then the
        # hand's body back to the pre-grasp
        fingers = ((-0.015, depth / 2), open_m / 2 + FINGER_M)
        hand = ((depth / 2, depth / 2 + SIDE_BACKOFF_M + PALM_M), HAND_HALF_WIDTH_M)
        if any(_in_box(_footprint(o), c, -d, side, rng, half) for o in others
               for rng, half in (fingers, hand)):  # fmt: skip
            whys.append("corridor blocked")
            continue
        high, pre = side_pregrasp(T_w_t, plane_w, float(obj.extent_m[2]))
        seeds = [arm.joint_positions(), *arm.start_pose_candidates(), *arm.ik_seeds()]
        q = arm.inverse_kinematics(T_a_w @ high @ inv_T(T_e_t), seeds, roomiest=True)
        room = [] if q is None else [arm.limit_margin(q)]
        for T in (pre, T_w_t):  # down from the turn's waypoint, then in along d
            q = None if q is None else arm.inverse_kinematics(T_a_w @ T @ inv_T(T_e_t), [q])
            room += [] if q is None else [arm.limit_margin(q)]
        if q is None:
            whys.append("unreachable")
            continue
        # the most joint room over the turn, the way down and in (the first tried, with
        # the hand's x down only, ended at joint 5's limit in the lift), then along the
        # arm's reach
        score = (round(min(room), 2), float(d @ _unit(c - base)))
        if best is None or score > best_score:
            best, best_score = T_w_t, score
    if best is None:
        return Approach("refused", why=f"blocked: top-down, {blocked}; no side grasp: "
                        + ", ".join(whys))  # fmt: skip
    return Approach("side", best, why=f"top-down blocked: {blocked}")
