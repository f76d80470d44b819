"""Numpy twin of ``camproj._core.fit_support_plane`` (cpp/include/camproj/plane.hpp).

The support plane (a table, a floor) of a depth map without a projector calibration:
RANSAC (Fischler and Bolles, CACM 1981) over a strided sample of the cloud, keeping the
dominant plane below the camera, then the seed's Sec. 3.2 refinement — the plane as the
null space of the stacked inlier points, by SVD — on the full-image inliers. The steps,
the draws (splitmix64, Steele, Lea and Flood, OOPSLA 2014) and the order of the double
arithmetic of the RANSAC scores are those of plane.hpp, so the winning hypothesis and its
score equal the C++ ones exactly; the refined plane agrees to rounding (summation order).
"""

from __future__ import annotations

import math

import numpy as np

from camproj.reference._checks import require as _require
from camproj.reference.cloud import _pinhole, make_table_scene

_MASK64 = (1 << 64) - 1


def splitmix64(state: int) -> tuple[int, int]:
    """One splitmix64 step: (new state, value)."""
    state = (state + 0x9E3779B97F4A7C15) & _MASK64
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return state, z ^ (z >> 31)


def adaptive_iterations(inlier_fraction: float, confidence: float, cap: int) -> int:
    """Hypotheses needed for an all-inlier sample of 3 with probability ``confidence``
    (Hartley and Zisserman, Multiple View Geometry, Sec. 4.7.1), in [1, cap]."""
    w3 = inlier_fraction * inlier_fraction * inlier_fraction
    if not confidence < 1.0 or not w3 > 0.0:
        return cap
    if not w3 < 1.0:
        return 1
    n = math.ceil(math.log(1.0 - confidence) / math.log(1.0 - w3))
    return max(int(n), 1) if n < cap else cap


def _cloud(depth: np.ndarray, K: np.ndarray, stride: int) -> np.ndarray:
    fx, fy, cx, cy = _pinhole(K)
    H, W = depth.shape
    a = (np.arange(0, W, stride, dtype=np.float64) - cx) / fx
    b = (np.arange(0, H, stride, dtype=np.float64) - cy) / fy
    z = depth[::stride, ::stride].astype(np.float64)
    valid = np.isfinite(z) & (z > 0)
    vv, uu = np.nonzero(valid)
    zz = z[vv, uu]
    return np.column_stack([zz * a[uu], zz * b[vv], zz])


def _residual(P: np.ndarray, n: np.ndarray, d: float) -> np.ndarray:
    return P[:, 0] * n[0] + P[:, 1] * n[1] + P[:, 2] * n[2] + d


def fit_support_plane(
    depth_m: np.ndarray,
    K: np.ndarray,
    *,
    stride_px: int = 8,
    iterations: int = 100,
    inlier_m: float = 0.01,
    max_normal_y: float = -0.5,
    refine_iterations: int = 2,
    seed: int = 0,
    confidence: float = 0.999,
) -> dict:
    """See ``camproj._core.fit_support_plane`` and plane.hpp."""
    depth = _require(depth_m, "depth_m", np.float32, (-1, -1))
    K = _require(K, "K", np.float64, (3, 3))
    _pinhole(K)
    if stride_px < 1:
        raise ValueError("stride_px: must be >= 1")
    if not 1 <= iterations <= 100000:
        raise ValueError("iterations: must be in [1, 100000]")
    if not (inlier_m > 0 and np.isfinite(inlier_m)):
        raise ValueError("inlier_m: must be > 0 and finite")
    if not 0 <= refine_iterations <= 100:
        raise ValueError("refine_iterations: must be in [0, 100]")
    if not (0 < confidence <= 1):
        raise ValueError("confidence: must be in (0, 1]")
    out = {"found": False, "plane": np.zeros(4), "hypothesis_inliers": 0, "inliers": 0,
           "rms_m": 0.0}  # fmt: skip
    S = _cloud(depth, K, stride_px)
    n_s = len(S)
    if n_s < 3:
        return out
    state = int(seed) & _MASK64
    best, best_count, needed, it = None, -1, iterations, 0
    while it < min(iterations, needed):
        it += 1
        idx = []
        for _k in range(3):
            state, value = splitmix64(state)
            idx.append(value % n_s)
        i0, i1, i2 = idx
        if i0 == i1 or i0 == i2 or i1 == i2:
            continue
        e1, e2 = S[i1] - S[i0], S[i2] - S[i0]
        n = np.array(
            [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ]
        )
        norm = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        if norm < 1e-12:
            continue
        n = n / norm
        d = -(n[0] * S[i0, 0] + n[1] * S[i0, 1] + n[2] * S[i0, 2])
        if d < 0:
            n, d = -n, -d
        if not n[1] <= max_normal_y:
            continue
        count = int((np.abs(_residual(S, n, d)) < inlier_m).sum())
        if count > best_count:
            best, best_count = np.append(n, d), count
            needed = adaptive_iterations(count / n_s, confidence, iterations)
    if best is None:
        return out
    plane = best.copy()
    out.update(found=True, plane=plane, hypothesis_inliers=best_count)
    P_half, P = _cloud(depth, K, 2), _cloud(depth, K, 1)
    for r in range(refine_iterations):
        n, d = plane[:3], plane[3]
        Q = P_half if r + 1 < refine_iterations else P  # the last pass on the full image
        inl = Q[np.abs(_residual(Q, n, d)) < inlier_m]
        if len(inl) < 3:
            break
        m = inl.mean(axis=0)
        w, V = np.linalg.eigh(np.cov(inl.T, bias=True))
        nn = V[:, 0]
        dd = -float(nn @ m)
        if dd < 0:
            nn, dd = -nn, -dd
        plane = np.append(nn, dd)
        out.update(plane=plane, inliers=len(inl), rms_m=float(np.sqrt(max(w[0], 0.0))))
    return out


_NEIGHBOURS = [(dv, du) for dv in (-1, 0, 1) for du in (-1, 0, 1) if (dv, du) != (0, 0)]


def remove_flying_pixels(
    depth_m: np.ndarray,
    *,
    support_abs_m: float = 0.006,
    support_rel: float = 0.01,
    min_support: int = 2,
) -> np.ndarray:
    """Numpy twin of ``camproj._core.remove_flying_pixels`` (cpp/include/camproj/plane.hpp).

    The flying-pixel and speckle filter of the depth-only path (docs/recorded.md, step 1):
    a reading with a neighbour that disagrees with it and fewer than ``min_support`` of its
    8 neighbours on its surface is dropped.

    Parameters
    ----------
    depth_m : (H, W) float32 array
        Depth in metres; 0, negative or non-finite: no reading.
    support_abs_m, support_rel : float
        Two readings agree when they differ by at most max(support_abs_m, support_rel z)
        (float32, z the centre reading).
    min_support : int
        Agreeing neighbours that keep a reading which some neighbour disagrees with.

    Returns
    -------
    (H, W) float32 array
        The readings kept, 0 elsewhere; equal to the C++ kernel bit for bit (the same
        float32 operations).

    References
    ----------
    The seed's Sec. 3.3 detector needs clean depth; the rule is this project's own for
    recorded Kinect frames (docs/recorded.md, "The support plane from depth alone").
    """
    z = _require(depth_m, "depth_m", np.float32, 2)
    if not (math.isfinite(support_abs_m) and support_abs_m >= 0):
        raise ValueError("support_abs_m: must be finite and >= 0")
    if not (math.isfinite(support_rel) and support_rel >= 0):
        raise ValueError("support_rel: must be finite and >= 0")
    if not 0 <= min_support <= 8:
        raise ValueError("min_support: must be in [0, 8]")
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(z) & (z > 0)
    zc = np.where(valid, z, 0.0).astype(np.float32)
    pad = np.pad(zc, 1)
    tol = np.maximum(np.float32(support_abs_m), np.float32(support_rel) * zc)
    H, W = z.shape
    support = np.zeros(z.shape, np.int8)
    against = np.zeros(z.shape, bool)
    for dv, du in _NEIGHBOURS:
        nb = pad[1 + dv : 1 + dv + H, 1 + du : 1 + du + W]
        agree = np.abs(nb - zc) <= tol
        support += (nb > 0) & agree
        against |= (nb > 0) & ~agree
    return np.where(valid & ((support >= min_support) | ~against), zc, 0.0).astype(np.float32)


def defective_table_depth(seed: int = 0) -> np.ndarray:
    """The synthetic table of ``camproj.reference.cloud.make_table_scene(seed=seed)`` with
    a recorded frame's defects (float32 metres): mixed returns at depth edges, speckle,
    holes, NaN and negative readings, whole-millimetre rounding. Test and bench input."""
    sc = make_table_scene(seed=seed)
    rng = np.random.default_rng(seed)
    z = sc.depth_m.copy()
    near = np.zeros_like(z, bool)
    near[:, 1:] = (z[:, :-1] - z[:, 1:]) > 0.04
    mixed = near & (rng.random(z.shape) < 0.7)
    z[mixed] = (z[mixed] * rng.uniform(0.1, 0.9, int(mixed.sum()))).astype(np.float32)
    speck = rng.random(z.shape) < 0.002
    z[speck] = rng.uniform(0.5, 4.0, int(speck.sum()))
    z[rng.random(z.shape) < 0.01] = 0.0
    z[rng.random(z.shape) < 0.001] = np.nan
    z[rng.random(z.shape) < 0.001] = -1.0
    return (np.round(z * 1000) / 1000).astype(np.float32)
