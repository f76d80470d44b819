"""The table plane from lifted points (seed Sec. 3.2) and the table frame it defines."""

from __future__ import annotations

import numpy as np

from camproj.errors import CalibrationError


def plane_from_points(M: np.ndarray, robust: bool = False) -> np.ndarray:
    """The plane ``π`` through Kinect-frame points ``M`` (N, 3) (seed Sec. 3.2).

    ``π`` is the null space of ``P = [M_1 ... M_n]^T`` (homogeneous rows ``[X, Y, Z,
    1]``), the right singular vector of its smallest singular value; ``P``'s columns are
    first centred and scaled (which changes ``π`` only by the inverse transform, and makes
    the SVD's least squares the points' orthogonal distances). Returned as ``[n, d]``
    with ``|n| = 1`` and ``d > 0`` (``n`` points toward the camera at the origin).
    ``robust``: refit twice without points beyond 3 sigma.
    """
    M = np.asarray(M, dtype=float)
    keep = np.ones(len(M), dtype=bool)
    for _ in range(3 if robust else 1):
        c = M[keep].mean(axis=0)
        s = 1.0 / max(np.sqrt(np.mean(np.sum((M[keep] - c) ** 2, axis=1))), 1e-12)
        T = np.eye(4)
        T[:3, :3] *= s
        T[:3, 3] = -s * c  # conditioned homogeneous points: T @ [M, 1]
        P = np.column_stack([M[keep], np.ones(keep.sum())]) @ T.T
        _, _, Vt = np.linalg.svd(P)
        pi = T.T @ Vt[-1]  # plane of the original points
        pi = pi / np.linalg.norm(pi[:3])
        if pi[3] < 0:
            pi = -pi
        if robust:
            r = np.abs(M @ pi[:3] + pi[3])
            sigma = 1.4826 * np.median(r[keep]) + 1e-6
            keep = r < 3 * sigma
    return pi


def table_frame(plane: np.ndarray) -> np.ndarray:
    """The calibration's table frame ``T_w_table``: origin where the Kinect's optical
    axis meets ``π``, z the plane's up normal, x the Kinect's x projected onto ``π``,
    y = z × x (away from the camera)."""
    n, d = np.asarray(plane[:3], dtype=float), float(plane[3])
    if abs(n[2]) < 1e-6:
        raise CalibrationError("board off the table", "the Kinect's axis never meets the table")
    origin = np.array([0.0, 0.0, -d / n[2]])
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, n])
    T[:3, 3] = origin
    return T
