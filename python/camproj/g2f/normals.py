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
