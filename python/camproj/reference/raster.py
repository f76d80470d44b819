"""Numpy twins of the pattern kernels: camera-to-projector mapping and segment raster.

The seed's Sec. 3.4 maps each designed vertex M_ci (Kinect frame) into the projector,
``M_pi = [R_p T_p; 0 1] M_ci`` and ``m_pi = M_pi / Z_pi``, then to pixels with the
projector's intrinsics, and draws "a bitmap ... with a black background and white line
segments with the desired end points". Here the segments are anti-aliased capsules of a
given width.
"""

from __future__ import annotations

import numpy as np


def project_to_projector(points_w: np.ndarray, T_p_w: np.ndarray, K_p: np.ndarray) -> np.ndarray:
    """Projector pixels (N, 2) float64 of Kinect-frame points (N, 3) (seed Sec. 3.4).

    Points at or behind the projector's centre (Z_p <= 1e-9) map to NaN.
    """
    P = np.asarray(points_w, dtype=np.float64).reshape(-1, 3)
    Pp = P @ T_p_w[:3, :3].T + T_p_w[:3, 3]
    z = Pp[:, 2]
    ok = z > 1e-9
    zs = np.where(ok, z, 1.0)
    u = K_p[0, 0] * Pp[:, 0] / zs + K_p[0, 1] * Pp[:, 1] / zs + K_p[0, 2]
    v = K_p[1, 1] * Pp[:, 1] / zs + K_p[1, 2]
    out = np.column_stack([u, v])
    out[~ok] = np.nan
    return out


def draw_segments(bitmap: np.ndarray, segments_px: np.ndarray, widths_px: np.ndarray) -> np.ndarray:
    """Draw white anti-aliased segments into ``bitmap`` ((H, W) uint8, in place).

    ``segments_px`` (M, 2, 2): endpoints (u, v) in pixel coordinates (pixel centres at
    integers); ``widths_px`` (M,): full stroke width. A pixel's coverage is
    ``clip(w/2 + 0.5 - dist, 0, 1)`` with ``dist`` its centre's distance to the segment
    (a capsule with a one-pixel linear ramp); the bitmap keeps the maximum of its value
    and ``round(255 * coverage)``. Segments with a non-finite endpoint are skipped.
    Returns ``bitmap``.
    """
    H, W = bitmap.shape
    segs = np.asarray(segments_px, dtype=np.float64).reshape(-1, 2, 2)
    widths = np.asarray(widths_px, dtype=np.float64).reshape(-1)
    for (p0, p1), width in zip(segs, widths):
        if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1)) and np.isfinite(width)):
            continue
        r = max(width, 0.0) / 2.0 + 0.5
        u0 = int(max(0, np.floor(min(p0[0], p1[0]) - r)))
        u1 = int(min(W - 1, np.ceil(max(p0[0], p1[0]) + r)))
        v0 = int(max(0, np.floor(min(p0[1], p1[1]) - r)))
        v1 = int(min(H - 1, np.ceil(max(p0[1], p1[1]) + r)))
        if u0 > u1 or v0 > v1:
            continue
        vv, uu = np.mgrid[v0 : v1 + 1, u0 : u1 + 1]
        d = p1 - p0
        L2 = float(d[0] * d[0] + d[1] * d[1])  # no BLAS: exact and the same as the C++
        if L2 > 0:
            t = np.clip(((uu - p0[0]) * d[0] + (vv - p0[1]) * d[1]) / L2, 0.0, 1.0)
        else:
            t = np.zeros(uu.shape)
        du = uu - (p0[0] + t * d[0])
        dv = vv - (p0[1] + t * d[1])
        dist = np.sqrt(du * du + dv * dv)
        cov = np.clip(r - dist, 0.0, 1.0)
        val = np.floor(255.0 * cov + 0.5).astype(np.uint8)
        region = bitmap[v0 : v1 + 1, u0 : u1 + 1]
        np.maximum(region, val, out=region)
    return bitmap
