"""Top-down or side grasps, chosen by clearance and reachability (seed Sec. 5.3, Fig. 18).

The seed's Fig. 18 shows the grasping direction following the target's pose. Here the
servo always runs on the arrow to the top-down pre-grasp camera pose (the one view of the
arrow the goal image is made for); what follows it may approach from the side:

- **Top** (:func:`camproj.servo.goal.grasp_goals`): the tool straight down the table
  normal, the fingers closing across x₂. Its clearance: the open fingers reach
  ``open/2 + FINGER_M`` from the grasp point along x₂ and ``FINGER_DEPTH_M`` along x₁,
  from the table up; a neighbour's footprint (the Kinect's detections) inside that box
  means a finger would come down on it.
- **Side**: for a tall object (``SIDE_MIN_HEIGHT_M``) whose top-down corridor is blocked:
  the tool's approach axis horizontal, along one of the object's horizontal axes ±x₁,
  ±x₂ (the fingers then close across the other one, which must fit the opening), the
  tool's x axis down the table normal, the grasp point at half the height. Its
  clearance: the corridor the hand sweeps, from ``SIDE_BACKOFF_M`` behind the grasp
  point to the object, ``HAND_HALF_WIDTH_M`` either side, holds no neighbour's footprint;
  its reachability: the arm's inverse kinematics at the side pre-grasp and the grasp
  (through the arm's frame of the hand–eye calibration, as for the top goal). Of the
  directions that pass, the one most along the arm's reach (from the arm's base to the
  object) is taken.

**Not wired into the grasp yet.** The motion from the servo's goal round to the side
pre-grasp is what is missing: tried on a 14 cm box (tests/test_ready.py), a straight
tool motion with the 90° turn of the hand ends at the elbow's or the wrist's joint limit,
a joint-space motion sweeps the hand into the box or the table, and a turn 5–10 cm
higher is out of reach. Until a planned path exists, every grasp is top-down and
``grasp.json``'s ``approach`` says so; :func:`side_pregrasp_in_arm` is the relative
target that motion would use (the servo's goal and the side grasp are both known in the
Kinect frame, so only their difference is commanded).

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

SIDE_MIN_HEIGHT_M = 0.08  # the hand's lower half (3-4 cm) clears the table at h/2
SIDE_BACKOFF_M = 0.10  # the side pre-grasp: this far back along the approach
SIDE_MAX_DEPTH_M = 0.09  # the object's extent along the approach: the palm 4.5 cm back
FINGER_M = 0.012  # a finger's thickness beyond the opening
FINGER_DEPTH_M = 0.011  # a finger's half depth along x₁
HAND_HALF_WIDTH_M = 0.10  # the Panda hand's half width along its closing axis
PALM_M = 0.045  # the palm behind the point between the fingertips


@dataclass
class Approach:
    kind: str  # "top" or "side"
    T_w_t: np.ndarray | None = None  # side: the grasp tool pose (Kinect frame)
    why: str = ""  # why this approach


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _footprint(o: DetectedObject) -> np.ndarray:
    """A neighbour's footprint outline (Kinect frame), its edges sampled every 5 mm or
    finer: its hull, else its box."""
    if len(o.footprint_w) >= 3:
        hull = np.asarray(o.footprint_w, dtype=float)
    else:
        c, e = np.asarray(o.p_pi_w), np.asarray(o.extent_m)
        x1, x2 = o.axes_w[:, 0], o.axes_w[:, 1]
        hull = np.array([c + sx * e[0] / 2 * x1 + sy * e[1] / 2 * x2
                         for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])  # fmt: skip
    pts = [hull]
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        k = int(np.ceil(np.linalg.norm(b - a) / 0.005))
        if k > 1:
            pts.append(a + np.linspace(0, 1, k + 1)[1:-1, None] * (b - a))
    return np.concatenate(pts)


def _in_box(pts: np.ndarray, centre: np.ndarray, u: np.ndarray, v: np.ndarray,
            u_range: tuple[float, float], v_half: float) -> bool:  # fmt: skip
    """Whether any point lies in the box ``u`` in ``u_range``, ``|v|`` ≤ ``v_half`` about
    ``centre`` (in the table plane)."""
    d = pts - centre
    a, b = d @ u, d @ v
    return bool(np.any((a >= u_range[0]) & (a <= u_range[1]) & (np.abs(b) <= v_half)))


def top_blocked(obj: DetectedObject, others: list[DetectedObject], open_m: float) -> bool:
    """Whether a neighbour's footprint lies where the open fingers come down (along x₂,
    ``open/2`` to ``open/2 + FINGER_M`` either side, ``FINGER_DEPTH_M`` along x₁)."""
    x1, x2 = obj.axes_w[:, 0], obj.axes_w[:, 1]
    c = np.asarray(obj.p_pi_w, dtype=float)
    reach = open_m / 2 + FINGER_M
    for o in others:
        pts = _footprint(o)
        if _in_box(pts, c, x2, x1, (-reach, reach), FINGER_DEPTH_M):
            return True
    return False


def side_goals(obj: DetectedObject, plane_w: np.ndarray, open_m: float) -> list[tuple]:
    """The side grasps the gripper can hold: (approach direction d, tool pose ``T_w_t``)
    for d along ±x₁ (closing across x₂) and ±x₂ (across x₁) where the closing extent fits
    the opening and the extent along d the palm's reach."""
    n = _unit(np.asarray(plane_w[:3], dtype=float))
    h = float(obj.extent_m[2])
    grasp = np.asarray(obj.p_pi_w, dtype=float) + 0.5 * h * n
    out = []
    for axis, across in ((0, 1), (1, 0)):
        if obj.extent_m[across] > open_m or obj.extent_m[axis] > SIDE_MAX_DEPTH_M:
            continue
        a = obj.axes_w[:, axis] - (obj.axes_w[:, axis] @ n) * n
        for sign in (1.0, -1.0):
            d = sign * _unit(a)
            z, x = d, -n  # approach along d, the tool's x down the normal
            y = np.cross(z, x)
            out.append((d, make_T(np.column_stack([x, y, z]), grasp)))
    return out


def choose_approach(
    arm: Arm, T_w_a: np.ndarray, T_e_t: np.ndarray, obj: DetectedObject,
    others: list[DetectedObject], plane_w: np.ndarray, open_m: float,
) -> Approach:  # fmt: skip
    """Top-down unless a neighbour blocks its fingers and the object is tall enough for a
    side grasp with a clear corridor that the arm reaches (module docstring); the
    reasons are kept in ``why``."""
    if not top_blocked(obj, others, open_m):
        return Approach("top", why="top-down fingers clear")
    if float(obj.extent_m[2]) < SIDE_MIN_HEIGHT_M:
        return Approach("top", why="top-down blocked; too low for a side grasp")
    T_a_w = inv_T(T_w_a)
    base = T_w_a[:3, 3]
    best, best_score, whys = None, -np.inf, []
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
        pre = T_w_t @ make_T(np.eye(3), [0.0, 0.0, -SIDE_BACKOFF_M])
        seeds = [arm.joint_positions(), *arm.start_pose_candidates(), *arm.ik_seeds()]
        q_pre = arm.inverse_kinematics(T_a_w @ pre @ inv_T(T_e_t), seeds)
        q = None if q_pre is None else arm.inverse_kinematics(
            T_a_w @ T_w_t @ inv_T(T_e_t), [q_pre])  # fmt: skip
        if q is None:
            whys.append("unreachable")
            continue
        reach = _unit(c - base)
        score = float(d @ reach)  # along the arm's reach, not across or back toward it
        if score > best_score:
            best, best_score = T_w_t, score
    if best is None:
        return Approach("top", why="top-down blocked; no side grasp: " + ", ".join(whys))
    return Approach("side", best, why="top-down blocked by a neighbour")


def side_pregrasp_in_arm(T_a_t_now: np.ndarray, T_w_t_servo: np.ndarray,
                         T_w_t_side: np.ndarray) -> np.ndarray:  # fmt: skip
    """The side pre-grasp tool pose in the arm's frame, from where the servo left the tool
    (``T_a_t_now``, at the servo's goal ``T_w_t_servo``): only the difference of the two
    Kinect-frame poses is commanded."""
    pre = T_w_t_side @ make_T(np.eye(3), [0.0, 0.0, -SIDE_BACKOFF_M])
    return T_a_t_now @ inv_T(T_w_t_servo) @ pre
