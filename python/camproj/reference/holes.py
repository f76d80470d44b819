"""Numpy twin of ``camproj._core.fill_surface_holes`` (cpp/include/camproj/holes.hpp).

Step 2 of the depth-only path (``camproj.perception.support``, docs/recorded.md): a blind
patch of a recorded depth map whose rim fits one plane is filled from that plane. This is
the numpy code the path ran before the C++ kernel (all holes at once: labels, two 5x5
dilations, per-hole normal equations from ``np.bincount``), with two changes that fix
what it left to OpenCV: the holes are labelled by :func:`camproj.reference.cloud.label8`
and numbered in raster order of their first pixel (``cv2.connectedComponentsWithStats``
numbers them in its own block order, which decides which two holes a pixel on three rims
is given to), and the 5x5 dilations are numpy shifts. The sums are accumulated in the
same order as the C++ kernel's, so they are equal bit for bit; the 3x3 solves differ by
rounding (LAPACK's LU here, Cramer's rule there).
"""

from __future__ import annotations

import math

import numpy as np

from camproj.reference._checks import require as _require
from camproj.reference.cloud import label8


def _dilate5(img: np.ndarray, fill: float, op: np.ufunc) -> np.ndarray:
    """``op`` (np.maximum or np.minimum) over each pixel's 5x5 window, ``fill`` outside."""
    H, W = img.shape
    pad = np.full((H + 4, W + 4), fill, img.dtype)
    pad[2:-2, 2:-2] = img
    rows = pad[:, 0:W].copy()
    for d in range(1, 5):
        op(rows, pad[:, d : d + W], out=rows)
    out = rows[0:H].copy()
    for d in range(1, 5):
        op(out, rows[d : d + H], out=out)
    return out


def fill_surface_holes(
    depth_m: np.ndarray, *, max_hole_px: int = 2500, hole_fit_rms_m: float = 0.006
) -> np.ndarray:
    """Numpy twin of ``camproj._core.fill_surface_holes``: each hole inside one surface filled.

    A hole is an 8-connected region of pixels with no reading (``z <= 0``; NaN is neither a
    hole nor a reading). One of at most ``max_hole_px`` pixels whose bounding box does not
    touch the image border is filled when its rim — the readings (``z > 0``) within 2 px
    of it (Chebyshev), a reading on several rims given to the holes of largest and smallest
    number — fits a plane ``z = a u + b v + c``: a least-squares fit (normal equations)
    over the whole rim, then again over the rim readings within ``5 hole_fit_rms_m`` of the
    first fit; filled when both fits had >= 6 readings and a non-singular system, the
    second kept >= 90 % of the rim and its RMS is <= ``hole_fit_rms_m``. Its pixels take
    the second plane's depth (computed in float64, stored as float32).

    Parameters
    ----------
    depth_m : (H, W) float32 array
        Depth in metres; ``z <= 0``: a hole. ``+inf`` is refused (ValueError).
    max_hole_px : int
        The largest hole filled, pixels (>= 0).
    hole_fit_rms_m : float
        RMS of the rim about its plane below which a hole is filled, metres (finite, >= 0).

    Returns
    -------
    (H, W) float32 array
        A copy of ``depth_m`` with the filled holes' depths. Equal to the C++ kernel's
        within rounding of the plane solves (docs/recorded.md; tests/test_holes.py).

    References
    ----------
    The seed's Sec. 3.3 detector (seed 000) segments the depth map into regions, and a
    blind patch on a shiny face would cut one in two; the rule is this project's own for
    recorded Kinect frames (docs/recorded.md, "The support plane from depth alone"). The
    rim plane is the least-squares plane of Hartley and Zisserman, *Multiple View
    Geometry*, 2nd ed., Sec. A5.1 (normal equations).
    """
    z = _require(depth_m, "depth_m", np.float32, 2)
    if isinstance(max_hole_px, bool) or not isinstance(max_hole_px, (int, np.integer)):
        raise TypeError("max_hole_px: expected an int")
    if max_hole_px < 0:
        raise ValueError("max_hole_px: must be >= 0")
    if not (math.isfinite(hole_fit_rms_m) and hole_fit_rms_m >= 0):
        raise ValueError("hole_fit_rms_m: must be finite and >= 0")
    if np.isposinf(z).any():
        raise ValueError("depth_m: +inf is not a reading (use 0 for no reading)")
    z = z.copy()
    H, W = z.shape
    hole = z <= 0
    holes = np.flatnonzero(hole)  # raster order
    if holes.size == 0:
        return z
    first = label8(hole).reshape(-1)[holes]  # raster index of each hole's first pixel
    starts, hole_lab = np.unique(first, return_inverse=True)
    hole_lab = hole_lab.reshape(-1) + 1  # 1..n-1 in raster order of first pixels
    n = starts.size + 1
    hv, hu = np.divmod(holes, W)
    area = np.bincount(hole_lab, minlength=n)
    big_i = np.iinfo(np.int64)
    u0 = np.full(n, big_i.max)
    v0 = np.full(n, big_i.max)
    u1 = np.full(n, -1)
    v1 = np.full(n, -1)
    np.minimum.at(u0, hole_lab, hu)
    np.minimum.at(v0, hole_lab, hv)
    np.maximum.at(u1, hole_lab, hu)
    np.maximum.at(v1, hole_lab, hv)
    ok = (area <= max_hole_px) & (u0 > 0) & (v0 > 0) & (u1 < W - 1) & (v1 < H - 1)
    ok[0] = False
    # each reading within 2 px of a hole is on its rim; one on several rims is given to
    # the largest and the smallest hole number of its 5x5 neighbourhood
    ids = np.arange(n, dtype=np.int64)
    lab_ok = np.zeros(H * W, np.int64)
    lab_ok[holes] = np.where(ok, ids, 0)[hole_lab]
    lab_min = np.full(H * W, n, np.int64)
    lab_min[holes] = np.where(ok, ids, n)[hole_lab]
    big = _dilate5(lab_ok.reshape(H, W), 0, np.maximum)
    small = _dilate5(lab_min.reshape(H, W), n, np.minimum)
    vv, uu = np.nonzero((z > 0) & (big > 0))
    rim_lab = big[vv, uu]
    two = small[vv, uu]
    extra = (two < n) & (two != rim_lab)
    vv = np.concatenate([vv, vv[extra]])
    uu = np.concatenate([uu, uu[extra]])
    rim_lab = np.concatenate([rim_lab, two[extra]])
    zr = z[vv, uu].astype(np.float64)
    u, v = uu.astype(np.float64), vv.astype(np.float64)

    def fit(keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per hole, the least-squares plane z = a u + b v + c of its kept rim readings
        (normal equations from sums) and how many readings it had."""
        L = rim_lab[keep]
        cols = (u[keep], v[keep], np.ones(int(keep.sum())))
        M = np.zeros((n, 3, 3))
        r = np.zeros((n, 3))
        for i in range(3):
            r[:, i] = np.bincount(L, cols[i] * zr[keep], minlength=n)
            for j in range(i, 3):
                M[:, i, j] = M[:, j, i] = np.bincount(L, cols[i] * cols[j], minlength=n)
        count = M[:, 2, 2].copy()
        good = count >= 6
        good &= np.abs(np.linalg.det(np.where(good[:, None, None], M, np.eye(3)))) > 1e-9
        coef = np.zeros((n, 3))
        coef[good] = np.linalg.solve(M[good], r[good][:, :, None])[:, :, 0]
        return np.where(good[:, None], coef, np.nan), count

    every = np.ones(len(zr), bool)
    coef, count = fit(every)
    res = coef[rim_lab, 0] * u + coef[rim_lab, 1] * v + coef[rim_lab, 2] - zr
    keep = np.abs(res) < 5 * hole_fit_rms_m  # a stray speckle on the rim (nan: False)
    coef2, kept = fit(keep)
    res2 = coef2[rim_lab, 0] * u + coef2[rim_lab, 1] * v + coef2[rim_lab, 2] - zr
    sq = np.bincount(rim_lab[keep], res2[keep] ** 2, minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(sq / kept)
    fill = ok & (count >= 6) & (kept >= np.maximum(6, 0.9 * count)) & (rms <= hole_fit_rms_m)
    fill &= np.all(np.isfinite(coef2), axis=1)
    sel = fill[hole_lab]
    fu, fv = hu[sel], hv[sel]
    c = coef2[hole_lab[sel]]
    z[fv, fu] = (c[:, 0] * fu + c[:, 1] * fv + c[:, 2]).astype(np.float32)
    return z
