"""Where the projected patterns really land, against where they were designed (evaluator).

The lit strokes are found in the Kinect image by differencing a frame with the patterns
against one with the projector blanked, and lifted onto the table with the simulator's
exact depth and the Kinect's mounting pose (ground truth: this is an evaluator). Per
pattern, a similarity transform is fitted (ICP, point to segment) that carries the
designed segments, taken into the table frame by the same mounting pose, onto the lit
points: the designed vertices' displacement under it is the landing error, its rotation
the orientation error, and the points' residual distance to the fitted segments the
stroke fidelity.
"""

from __future__ import annotations

import cv2
import numpy as np

from camproj.frames import transform_points
from camproj.rig.protocols import Rig
from camproj.rig.truth import Truth

LIT_THRESHOLD = 40  # summed RGB difference of a lit pixel
BAND_M = 0.012  # lit points this close to a designed pattern belong to it


def lit_table_points(rig: Rig, truth: Truth, bitmap: np.ndarray) -> np.ndarray:
    """Table-frame (x, y) of the Kinect pixels that the bitmap lights on the table."""
    proj = rig.projector
    proj.blank()
    dark = rig.kinect.capture().rgb.astype(np.int32)
    proj.show(bitmap)
    lit = rig.kinect.capture().rgb.astype(np.int32)
    K = rig.kinect.intrinsics
    dist = truth.kinect_distortion()
    if np.any(dist):  # the camera's image through its true lens: back to pinhole pixels
        dark, lit = (
            cv2.undistort(x.astype(np.float32), K.K, dist).astype(np.int32) for x in (dark, lit)
        )
    mask = (lit - dark).sum(axis=2) > LIT_THRESHOLD
    T = truth.T_table_w()
    depth = truth.exact_depth_m(T, K)
    v, u = np.nonzero(mask & (depth > 0))
    z = depth[v, u].astype(np.float64)
    P = np.column_stack([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z])
    Pt = transform_points(T, P)
    return Pt[np.abs(Pt[:, 2]) < 0.003, :2]


def _closest_on_segments(p: np.ndarray, segs: np.ndarray) -> np.ndarray:
    a, b = segs[:, 0], segs[:, 1]
    d = b - a
    L2 = np.maximum((d * d).sum(axis=1), 1e-18)
    t = np.clip(((p[:, None, :] - a[None]) * d[None]).sum(axis=2) / L2[None], 0, 1)
    q = a[None] + t[..., None] * d[None]
    dist = np.linalg.norm(p[:, None, :] - q, axis=2)
    k = np.argmin(dist, axis=1)
    return q[np.arange(len(p)), k], dist[np.arange(len(p)), k]


def _similarity(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Umeyama: scale s, rotation R, translation t with dst ≈ s R src + t."""
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - ms, dst - md
    U, S, Vt = np.linalg.svd(b.T @ a / len(src))
    D = np.diag([1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D) / max((a * a).sum() / len(src), 1e-18))
    return s, R, md - s * R @ ms


def landing_error(designed_segs: np.ndarray, lit: np.ndarray, iterations: int = 15) -> dict | None:
    """Fit designed segments (M, 2, 2) (table frame) to lit points (N, 2); None when too
    few lit points lie near the design."""
    _, dist = _closest_on_segments(lit, designed_segs) if len(lit) else (None, np.zeros(0))
    pts = lit[dist < BAND_M] if len(lit) else lit
    if len(pts) < 20:
        return None
    segs = designed_segs.copy()
    s_tot, R_tot, t_tot = 1.0, np.eye(2), np.zeros(2)
    for _ in range(iterations):
        q, _ = _closest_on_segments(pts, segs)
        s, R, t = _similarity(q, pts)
        segs = (s * segs.reshape(-1, 2) @ R.T + t).reshape(segs.shape)
        s_tot, R_tot, t_tot = s * s_tot, R @ R_tot, s * R @ t_tot + t
    verts = designed_segs.reshape(-1, 2)
    moved = s_tot * verts @ R_tot.T + t_tot
    _, resid = _closest_on_segments(pts, segs)
    return {
        "vertex_error_m": float(np.linalg.norm(moved - verts, axis=1).mean()),
        "orientation_error_deg": float(abs(np.degrees(np.arctan2(R_tot[1, 0], R_tot[0, 0])))),
        "scale": float(s_tot),
        "stroke_residual_m": float(np.median(resid)),
        "points": int(len(pts)),
    }
