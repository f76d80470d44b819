"""COERSU's coarse camera model, its image-to-table mapping and the two-height relative
alignment (seed 002, Sec. 3.3 with Eq. 6, Sec. 3.4 with Fig. 8).

Frames: ``R`` is the robot's frame (the arm's base frame, z up), ``C`` the camera's
optical frame (x right, y down, z forward); ``T_R_C`` is the camera's pose in ``R``
(``docs/frames.md``: ``T_a_b`` is the pose of frame b in frame a). Lengths in metres.

Sec. 3.3, "off-line rough estimation": (1) the camera's pose in R is measured roughly —
:func:`rough_pose` models that measurement with a seeded error of a few centimetres
and degrees; (2) the table's height z_T is found by touching it with the tactile
fingertip; (3) from the two an "un-calibrated perspective transformation matrix" is
built. The seed's matrix is lost; ours is the plane-to-image homography of the plane
z = h in R seen by the believed pinhole (:class:`CoarseCamera`). A point P = (X, Y, h)
projects to s (u, v, 1)^T = K R_CR (P - t), with (R_RC, t) = T_R_C, R_CR = R_RC^T; as
P = X e1 + Y e2 + h e3,

    s (u, v, 1)^T = K R_CR [e1 | e2 | h e3 - t] (X, Y, 1)^T = G_h (X, Y, 1)^T,

so the image-to-plane map is H_h = G_h^{-1} (:meth:`CoarseCamera.image_to_plane`),
defined wherever the plane does not pass through the camera centre. Eq. 6 is the
Euclidean distance between the camera centre C and a point M (:func:`distance_eq6`),
the "range of the target from the camera" that the seed takes from the mapped point.

Sec. 3.4, relative visual servoing (Fig. 8): the tooltip is servoed in the image onto
the target's centroid at two heights h1 > h2 above the table, at tool positions P1 and
P2. At each, the tooltip and the target lie on one ray of the (true) camera, so P1, P2
and the target T are collinear on the ray through C: the coarse model's errors drop
out. The seed's equations are lost; with alpha the ray's angle from the vertical
(tan alpha = |P1_xy - P2_xy| / (h1 - h2)), the target at height h_T (the table height
plus the object's half-height: the centroid's height) lies at

    T = P1 + lambda (P2 - P1),   lambda = (h_T - h1) / (h2 - h1),

and the horizontal motion adjustment from P2 is d = T_xy - P2_xy, of length
|d| = (h2 - h_T) tan alpha (:func:`two_height_target`). Each servo step moves the tool
on its plane by the difference of the coarse mapping of the target and of the tooltip
pixels (:func:`relative_step`): the coarse model's bias cancels in the difference.

References
----------
Seed 002, Secs. 3.3-3.4, Eq. 6, Fig. 8; Hartley and Zisserman, *Multiple View
Geometry*, 2nd ed., Sec. 8.1 (the plane-induced homography of a pinhole camera).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _rotvec_R(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * K @ K


def rough_pose(T_R_C: np.ndarray, error_m: float, error_deg: float, seed: int) -> np.ndarray:
    """The roughly measured camera pose (Sec. 3.3 step 1): ``T_R_C`` displaced by
    ``error_m`` metres in a random direction and turned by ``error_deg`` degrees about a
    random axis through the camera centre (both drawn from ``seed``)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=3)
    ax = rng.normal(size=3)
    T = np.array(T_R_C, dtype=float)
    out = T.copy()
    out[:3, 3] = T[:3, 3] + error_m * d / np.linalg.norm(d)
    out[:3, :3] = _rotvec_R(ax, np.radians(error_deg)) @ T[:3, :3]
    return out


def distance_eq6(C: np.ndarray, M: np.ndarray) -> float:
    """Eq. 6: D = sqrt(sum_k (C_k - M_k)^2), k = x, y, z (metres)."""
    return float(np.sqrt(np.sum((np.asarray(C, float) - np.asarray(M, float)) ** 2)))


@dataclass(frozen=True)
class CoarseCamera:
    """The system's belief about its camera: intrinsics ``K`` (3x3, pixels) and the
    roughly measured pose ``T_R_C`` (4x4), plus the touched table height ``table_z_m``."""

    K: np.ndarray
    T_R_C: np.ndarray
    table_z_m: float = 0.0

    @property
    def centre(self) -> np.ndarray:
        return np.asarray(self.T_R_C, float)[:3, 3].copy()

    def plane_to_image(self, h_m: float) -> np.ndarray:
        """G_h: (X, Y, 1) on the plane z = h_m (robot frame) -> homogeneous pixel."""
        R = np.asarray(self.T_R_C, float)[:3, :3]
        t = np.asarray(self.T_R_C, float)[:3, 3]
        M = np.column_stack([[1.0, 0, 0], [0, 1.0, 0], h_m * np.array([0, 0, 1.0]) - t])
        return np.asarray(self.K, float) @ R.T @ M

    def image_to_plane(self, h_m: float) -> np.ndarray:
        """H_h = G_h^{-1}: pixel (u, v, 1) -> (X, Y, 1) on the plane z = h_m."""
        return np.linalg.inv(self.plane_to_image(h_m))

    def map_pixels(self, uv: np.ndarray, h_m: float) -> np.ndarray:
        """Pixels (N, 2) -> points (N, 3) on the plane z = h_m through the coarse model."""
        uv = np.atleast_2d(np.asarray(uv, float))
        p = np.column_stack([uv, np.ones(len(uv))]) @ self.image_to_plane(h_m).T
        xy = p[:, :2] / p[:, 2:3]
        return np.column_stack([xy, np.full(len(uv), h_m)])

    def project(self, P: np.ndarray) -> np.ndarray:
        """Robot-frame points (N, 3) -> pixels (N, 2) through the believed pose."""
        P = np.atleast_2d(np.asarray(P, float))
        T = np.asarray(self.T_R_C, float)
        Xc = (P - T[:3, 3]) @ T[:3, :3]
        p = Xc @ np.asarray(self.K, float).T
        return p[:, :2] / p[:, 2:3]


def relative_step(
    cam: CoarseCamera, tool_px: np.ndarray, target_px: np.ndarray, tool_z_m: float
) -> np.ndarray:
    """One relative servo step (Sec. 3.4, steps 4-5): the horizontal tool motion (dx, dy)
    metres that moves the tooltip's image centroid onto the target's, estimated as the
    difference of the two pixels mapped onto the tool's own plane z = tool_z_m."""
    a, b = cam.map_pixels(np.array([tool_px, target_px], float), tool_z_m)
    return b[:2] - a[:2]


def aligned_point(
    cam: CoarseCamera, tool_m: np.ndarray, tool_px: np.ndarray, target_px: np.ndarray
) -> np.ndarray:
    """The tool point that the relative servo (Sec. 3.4 steps 4-5) would align with the
    target's pixel, from where it stopped: ``tool_m`` (x, y, z) plus the step still left,
    :func:`relative_step` on the tool's plane. The servo stops below a pixel threshold; in
    the step the coarse model's bias cancels, so adding it removes the stopping rule's
    residual to first order without another frame (our addition: Fig. 8 uses the
    stopped positions, and its line's point at the target's height multiplies the
    residual at the second height by (h1 - h_T) / (h1 - h2))."""
    P = np.asarray(tool_m, float)
    d = relative_step(cam, tool_px, target_px, float(P[2]))
    return np.array([P[0] + d[0], P[1] + d[1], P[2]])


def two_height_target(P1: np.ndarray, P2: np.ndarray, h_target_m: float) -> dict:
    """The target from two alignment points (Sec. 3.4, Fig. 8).

    Parameters
    ----------
    P1, P2 : tool positions (x, y, z) in the robot frame at which the tooltip was aligned
        in the image with the target's centroid, at heights h1 = P1_z > h2 = P2_z.
    h_target_m : height of the target's centroid (table height + half the object's
        height, or the table height itself).

    Returns
    -------
    dict: ``target`` (3,), the point of the line P1 P2 at z = h_target_m;
    ``d`` (2,), the horizontal adjustment from P2 (T_xy - P2_xy); ``alpha_deg``, the
    view-point angle of the ray from the vertical; ``d_norm_m`` = (h2 - h_T) tan alpha.
    """
    P1, P2 = np.asarray(P1, float), np.asarray(P2, float)
    dh = P2[2] - P1[2]
    if abs(dh) < 1e-6:
        raise ValueError("P1, P2: the two alignment heights must differ")
    lam = (h_target_m - P1[2]) / dh
    T = P1 + lam * (P2 - P1)
    horiz = np.linalg.norm(P1[:2] - P2[:2])
    alpha = np.arctan2(horiz, abs(P1[2] - P2[2]))
    return {
        "target": T,
        "d": T[:2] - P2[:2],
        "alpha_deg": float(np.degrees(alpha)),
        "d_norm_m": float(abs(P2[2] - h_target_m) * np.tan(alpha)),
    }
