"""Robust surface normal by voting among prototype normals (seed 003 §III-A.1).

The seed's definition, made exact here. World frame F_w with z up (gravity -z). The
feasible normals are those of surfaces both stereo cameras see, i.e. within an angular
range about the camera's optical axis; indoor objects stand upright or lie down, so the
seed picks N = 4 prototypes, three for an upright object and one for a lying object:

* h = the horizontal direction from the object toward the camera: -(optical axis z_c
  expressed in F_w) with its vertical component removed, normalised;
* n^1 = h (the object's face square to the camera), n^2 = Rz(+a) h, n^3 = Rz(-a) h (the
  object turned by +-a about the vertical, a = 30 deg by default), all horizontal;
* n^4 = +z_w (a lying object's top face).

Voting: for every cloud point y and prototype x, the plane P^{x,y} through y with normal
n^x has as inliers the points within ``inlier_m`` of it; the prototype with most inliers
gets y's vote; the normal is the prototype with most votes (the seed's histogram).

The seed gives no threshold. A fixed one (4 mm) lay below the stereo depth's own error
beyond 0.6 m (the 6 cm baseline: ~8 mm at 0.8 m), so the planes there held one point each
and the votes were noise; :func:`vote_stereo_cloud` sets it from Eq. 3's depth error at
the cloud's depth (:func:`camproj.g2f.stereo.depth_error_m`, which grows with z^2 / (f b)),
never below 4 mm.
"""

from __future__ import annotations

import numpy as np


def prototype_normals(R_w_c: np.ndarray, turn_deg: float = 30.0) -> np.ndarray:
    """The four prototype normals (4, 3) in F_w for a camera of orientation R_w_c (columns:
    the camera axes in F_w). Raises ValueError when the camera looks straight down or up
    (no horizontal direction toward it)."""
    z_c = np.asarray(R_w_c, float)[:, 2]
    h = -np.array([z_c[0], z_c[1], 0.0])
    if np.linalg.norm(h) < 1e-6:
        raise ValueError("R_w_c: the optical axis is vertical; no upright prototype exists")
    h /= np.linalg.norm(h)
    a = np.radians(turn_deg)
    out = [h]
    for s in (1.0, -1.0):
        c, sn = np.cos(s * a), np.sin(s * a)
        out.append(np.array([c * h[0] - sn * h[1], sn * h[0] + c * h[1], 0.0]))
    out.append(np.array([0.0, 0.0, 1.0]))
    return np.array(out)


def vote_normal(points_w: np.ndarray, prototypes: np.ndarray, inlier_m: float = 0.004) -> dict:
    """The prototype normal of a point cloud by voting (seed 003 §III-A.1).

    Parameters
    ----------
    points_w : (n, 3) cloud in F_w, metres.
    prototypes : (N, 3) unit normals (:func:`prototype_normals`).
    inlier_m : plane distance threshold, metres.

    Returns
    -------
    dict: index (winning prototype), normal (3,), votes (N,) and inliers (n, N), the
    inlier count of each point's plane for each prototype.
    """
    P = np.asarray(points_w, float)
    N = np.asarray(prototypes, float)
    if len(P) == 0:
        raise ValueError("points_w: empty cloud")
    s = P @ N.T  # (n, N) signed offsets along each prototype
    counts = np.zeros_like(s, dtype=np.int64)
    for x in range(N.shape[0]):
        srt = np.sort(s[:, x])
        hi = np.searchsorted(srt, s[:, x] + inlier_m, side="right")
        lo = np.searchsorted(srt, s[:, x] - inlier_m, side="left")
        counts[:, x] = hi - lo
    votes = np.bincount(np.argmax(counts, axis=1), minlength=N.shape[0])
    best = int(np.argmax(votes))
    return {"index": best, "normal": N[best].copy(), "votes": votes, "inliers": counts}


PLANE_FLOOR_M = 0.004  # the vote's plane threshold at close range (the first fixed value)


def vote_stereo_cloud(
    X_L_m: np.ndarray, T_w_l: np.ndarray, f_px: float, baseline_m: float,
    disparity_px: float | None = None,
) -> dict:  # fmt: skip
    """The vote of a stereo cloud (left-camera points, :func:`camproj.g2f.stereo.object_cloud`)
    seen from the camera pose ``T_w_l``: the points carried into F_w, the prototypes of
    that pose, and the plane threshold max(4 mm, Eq. 3's depth error at the cloud's median
    depth). Returns :func:`vote_normal`'s dict plus ``prototypes`` and ``inlier_m``."""
    from camproj.g2f import stereo

    X = np.asarray(X_L_m, float)
    T = np.asarray(T_w_l, float)
    X_w = X @ T[:3, :3].T + T[:3, 3]
    protos = prototype_normals(T[:3, :3])
    d = stereo.DISPARITY_ERR_PX if disparity_px is None else disparity_px
    thr = max(PLANE_FLOOR_M, float(stereo.depth_error_m(np.median(X[:, 2]), f_px, baseline_m, d)))
    return {**vote_normal(X_w, protos, thr), "prototypes": protos, "inlier_m": thr}
