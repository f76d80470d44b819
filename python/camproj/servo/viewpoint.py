"""Where the wrist camera first looks at the arrow: the gross motion before the servo.

The seed (Sec. 4, 5.3) servoes from a pose where the wrist camera sees the projected
arrow and is silent on how the arm gets there. A user's arm starts at its ready pose;
if the wrist camera does not see the arrow from there, it is brought, by a controlled
joint-space motion, to a viewpoint planned from what the system knows: the arrow's
vertices in the Kinect frame (from the Kinect's detection and the system calibration),
the table plane, and the hand–eye calibration (``T_e_c`` and the arm's frame ``T_w_a``).
The goal pose is not used: the viewpoint looks straight down at the arrow's centre,
the image turned so that the arrow lies in it as in the goal image (the arrow's a→b
direction read in the table plane), at a height where all four vertices fit the image
with a margin. Of the candidates (heights, turns about the optical axis, tilts toward
the arm), the first in order of preference that the arm reaches (inverse kinematics
through ``T_w_a``) with enough joint room is taken, else the one with the most room.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from camproj.frames import inv_T, make_T
from camproj.rig.protocols import Arm
from camproj.servo.goal import goal_image
from camproj.servo.handeye import HandEye
from camproj.servo.params import DEFAULT, GraspParams


@dataclass
class Viewpoint:
    T_w_c: np.ndarray  # the camera pose planned
    q: np.ndarray  # the joints that reach it
    predicted_px: np.ndarray  # the arrow's vertices as the camera should see them there
    margin: float  # the joints' room there (fraction of the range)


def in_view(px: np.ndarray, size_px: tuple, margin_px: float) -> bool:
    W, H = size_px
    return bool(
        np.all(np.isfinite(px)) and np.all(px >= margin_px)
        and np.all(px[:, 0] <= W - margin_px) and np.all(px[:, 1] <= H - margin_px)
    )  # fmt: skip


def sees(T_w_c: np.ndarray, pts_w: np.ndarray, K: np.ndarray, size_px: tuple,
         margin_px: float) -> bool:  # fmt: skip
    """Whether all of ``pts_w`` lie in front of the camera at ``T_w_c`` and inside its
    image with ``margin_px`` to spare (the pinhole model, Sec. 4.2)."""
    z = (inv_T(T_w_c) @ np.column_stack([pts_w, np.ones(len(pts_w))]).T)[2]
    return bool(np.all(z > 0.05)) and in_view(goal_image(pts_w, T_w_c, K), size_px, margin_px)


def hidden(T_w_c: np.ndarray, pts_w: np.ndarray, objects: list, plane_w: np.ndarray,
           margin_m: float = 0.005, step_m: float = 0.004) -> bool:  # fmt: skip
    """Whether an object stands between the camera at ``T_w_c`` and the arrow: the ray
    from the camera's centre to each of ``pts_w`` and to the midpoint of each pair of them
    (the strokes between the vertices) sampled every ``step_m``, against each detected
    object's box (its footprint box from the table to its height, ``margin_m`` larger).

    Parameters
    ----------
    T_w_c : (4, 4) camera pose, Kinect frame.
    pts_w : (N, 3) the arrow's vertices, Kinect frame, m.
    objects : the Kinect's detections (``p_pi_w``, ``axes_w``, ``extent_m``).
    plane_w : (4,) the table plane, its normal up.

    Returns
    -------
    True if a sample of a ray lies inside an object's box.

    References
    ----------
    Seed 000, Sec. 3.4 (the object's frame and extent from the Kinect) and Sec. 4.3: the
    features must be seen for the servo to start; the seed's scenes keep the arrow in
    view, and with a 15 cm box beside it the ready pose's oblique view lost one stroke
    (the clutter study's scene 28005, "arrow not found: 2 line segments").
    """
    n = np.asarray(plane_w[:3], dtype=float)
    n = n / np.linalg.norm(n)
    eye = T_w_c[:3, 3]
    k = len(pts_w)
    mids = [(pts_w[i] + pts_w[j]) / 2 for i in range(k) for j in range(i + 1, k)]
    targets = np.vstack([pts_w, *mids]) if mids else np.asarray(pts_w)
    for o in objects:
        c = np.asarray(o.p_pi_w, dtype=float)
        x1 = o.axes_w[:, 0] - (o.axes_w[:, 0] @ n) * n
        x1 = x1 / np.linalg.norm(x1)
        x2 = np.cross(n, x1)
        e = np.asarray(o.extent_m, dtype=float)
        for P in targets:
            m = max(2, int(np.linalg.norm(P - eye) / step_m))
            X = eye + np.linspace(0.0, 1.0, m)[1:-1, None] * (P - eye)
            d = X - c
            h = d @ n
            a, b = np.abs(d @ x1), np.abs(d @ x2)
            if np.any((a < e[0] / 2 + margin_m) & (b < e[1] / 2 + margin_m) & (h > 0.0)
                      & (h < e[2] + margin_m)):  # fmt: skip
                return True
    return False


def camera_now(arm: Arm, he: HandEye) -> np.ndarray:
    """The wrist camera's pose in the Kinect frame from the encoders and the hand–eye
    calibration (``T_w_a T_a_e T_e_c``)."""
    return he.T_w_a @ arm.hand_pose() @ he.T_e_c


def _image_angle(px: np.ndarray) -> float:
    d = px[1] - px[0]
    return float(np.arctan2(d[1], d[0]))


def viewpoint_candidates(pts_w: np.ndarray, plane_w: np.ndarray, T_w_a: np.ndarray,
                         K: np.ndarray, goal_px: np.ndarray | None = None,
                         params: GraspParams = DEFAULT) -> list[np.ndarray]:  # fmt: skip
    """Camera poses above the arrow's centre, in order of preference: looking straight
    down the table normal, turned about the optical axis so that the arrow's a→b lies in
    the image as in ``goal_px`` (the goal image; else along the image's up), at each
    height of ``params.view.heights_m``; then turned further and tilted toward the arm's
    base by the configured steps."""
    n = plane_w[:3] / np.linalg.norm(plane_w[:3])
    centre = pts_w.mean(axis=0)
    ab = pts_w[1] - pts_w[0]
    ab = ab - (ab @ n) * n
    ab /= np.linalg.norm(ab)
    base = T_w_a[:3, 3] - centre
    base = base - (base @ n) * n
    base = base / max(np.linalg.norm(base), 1e-9)
    z = -n
    y = -ab  # image down is from b to a: the arrow points up the image
    R0 = np.column_stack([np.cross(y, z), y, z])
    turn0 = 0.0
    if goal_px is not None:  # the turn about z that gives a→b the goal image's direction
        want = _image_angle(goal_px)
        for sign in (1.0, -1.0):
            delta = sign * (want - _image_angle(goal_image(pts_w, make_T(R0, centre - 0.4 * z), K)))
            R = cv2.Rodrigues(delta * z)[0] @ R0
            got = _image_angle(goal_image(pts_w, make_T(R, centre - 0.4 * z), K))
            if abs(np.angle(np.exp(1j * (got - want)))) < 1e-3:
                turn0 = float(np.degrees(delta))
                break
    out = []
    vp = params.view
    for tilt in vp.tilts_deg:
        for turn in vp.turns_deg:
            for h in vp.heights_m:
                R = cv2.Rodrigues(np.radians(turn0 + turn) * z)[0] @ R0
                # tilt: the camera moves toward the arm's base, still looking at the centre
                axis = np.cross(n, base)
                R = cv2.Rodrigues(-np.radians(tilt) * axis)[0] @ R
                eye = centre - h * R[:, 2]
                out.append(make_T(R, eye))
    return out


def plan_viewpoint(
    arm: Arm, he: HandEye, pts_w: np.ndarray, plane_w: np.ndarray,
    seeds: list[np.ndarray], goal_px: np.ndarray | None = None, params: GraspParams = DEFAULT,
    objects: list | None = None,
) -> Viewpoint | None:  # fmt: skip
    """The viewpoint the gross motion goes to (module docstring), or None if the arm
    reaches none that sees the whole arrow. ``seeds``: joint configurations to start the
    inverse kinematics from (the present one first). ``objects``: the detections; the
    candidates from which one hides the arrow (:func:`hidden`) come after all others."""
    K, size = he.wrist.K, (he.wrist.width, he.wrist.height)
    T_a_w = inv_T(he.T_w_a)
    best = None
    cands = [T for T in viewpoint_candidates(pts_w, plane_w, he.T_w_a, K, goal_px, params)
             if sees(T, pts_w, K, size, params.view.margin_px)]  # fmt: skip
    if objects:
        cands.sort(key=lambda T: hidden(T, pts_w, objects, plane_w))  # stable: the order kept
    for T_w_c in cands:
        q = arm.inverse_kinematics(T_a_w @ T_w_c @ inv_T(he.T_e_c), seeds)
        if q is None:
            continue
        vp = Viewpoint(T_w_c, q, goal_image(pts_w, T_w_c, K), arm.limit_margin(q))
        if vp.margin >= params.view.joint_room:
            return vp
        if best is None or vp.margin > best.margin:
            best = vp
    return best
