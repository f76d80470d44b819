"""Numpy twins of the point-cloud kernels of ``camproj._core`` (cpp/include/camproj/cloud.hpp).

Seed §3.2 (table plane π), §3.3 (table and background removal of the disparity map,
Mᵢᵀπ ≤ 0; histogram maximum; range threshold), §3.4 (Mahalanobis outlier removal with
threshold T, PCA axes, p_π, x_πi = N_π × (x_i × N_π), Eq. (2) for w, w′ = N_π × w).

Conventions: camera optical frame x right, y down, z forward; pixel ``(u, v)`` centred at
image coordinate ``(u, v)``; ``K = [[fx,0,cx],[0,fy,cy],[0,0,1]]``. ``plane = [nx,ny,nz,d]``
has a unit normal ``N`` toward the camera side (``d > 0``), so ``h(X) = N·X + d`` is the
height of a camera-frame point above the table. ``T_w_table`` is the table frame in the
camera frame (``p_w = T_w_table @ p_table``; z = ``N``, origin on the plane).

1. :func:`preprocess_disparity`: per pixel with a valid depth ``z`` (finite, > 0), in float32
   with per-column / per-row constants computed in float64 and rounded once:
   ``disparity = 1 / z``; ``h = z * (f(nx a_u) + f(ny b_v + nz)) + f(d)`` with
   ``a_u = (u - cx) / fx``, ``b_v = (v - cy) / fy``; the table rule (Mᵢᵀπ ≤ 0 with a margin)
   zeroes ``h <= table_margin_m``. Background: (a) the histogram maximum of the nonzero
   table-removed disparities (``histogram_bins`` bins over [min, max]) is the wall when its
   bin's upper edge is below ``1 / Zmax``, ``Zmax`` the largest camera z of the workspace
   box's 8 corners; then disparities ``<= edge`` are removed. (b) pixels outside the
   workspace box (table-frame x, y ranges; ``h > max_height_m``) are removed. Given a
   consistent plane / ``T_w_table`` every pixel (a) removes is outside the box as well, so
   (b) decides the final map; :func:`histogram_background_cut` exposes (a) on its own.
2. :func:`segment_regions`: region = upsampled mask ∧ disparity > 0, 8-connected components
   (:func:`label8`: min-label propagation with pointer jumping, pure numpy), components
   smaller than ``min_area_px`` dropped, the rest numbered in raster order of their first
   pixel.
3. :func:`region_points`: ``X = z * (f(a_u), f(b_v), 1)`` per labelled valid pixel, grouped by
   label, raster order within a label.
4. :func:`object_frames`: Mahalanobis outlier removal (covariance ``(1/m)``, ridge
   ``1e-6 tr/3 + 1e-12``), PCA of the inliers (``x3`` most aligned with ``N``; the seed's
   "smallest inner product" cannot give the up axis its method needs), signs, ``p_π``,
   ``x_πi``, Eq. (2) ``w``, ``w' = N × w``, extents.

The float32 arithmetic of 1-3 is evaluated in the same order as in C++, so the maps, labels
and points equal the C++ ones exactly; 4 agrees to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Sequence, Tuple

import numpy as np

from camproj.reference._checks import require as _require

UNIT_TOLERANCE = 1e-6
AXIS_COS_TOLERANCE = 0.999
ON_PLANE_M = 0.01
RIDGE_REL = 1e-6
RIDGE_ABS = 1e-12
MAX_HISTOGRAM_BINS = 1 << 20

_F = np.float32
_FMAX = np.float32(np.finfo(np.float32).max)
_FMAX64 = float(_FMAX)


# ---------------------------------------------------------------------------------------
# argument checks (the messages of bindings/ndarray.hpp and cloud.cpp)


def _pinhole(K: np.ndarray) -> Tuple[float, float, float, float]:
    if not np.all(np.isfinite(K)):
        raise ValueError("K: must be finite")
    if K[0, 1] != 0 or K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
        raise ValueError("K: must be a pinhole matrix [[fx,0,cx],[0,fy,cy],[0,0,1]]")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise ValueError("K: fx and fy must be > 0")
    return float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])


def _check_plane(plane: np.ndarray) -> None:
    if not np.all(np.isfinite(plane)):
        raise ValueError("plane: must be finite")
    norm = float(np.linalg.norm(plane[:3]))
    if not abs(norm - 1.0) <= UNIT_TOLERANCE:
        raise ValueError(f"plane: the normal [nx, ny, nz] must be a unit vector, got norm {norm}")
    if not plane[3] > 0:
        raise ValueError(
            "plane: d must be > 0 (the normal points toward the camera side; flip the plane)"
        )


def _check_table_frame(T: np.ndarray, plane: np.ndarray) -> None:
    if not np.all(np.isfinite(T)):
        raise ValueError("T_w_table: must be finite")
    if T[3, 0] != 0 or T[3, 1] != 0 or T[3, 2] != 0 or T[3, 3] != 1:
        raise ValueError("T_w_table: last row must be [0, 0, 0, 1]")
    R = T[:3, :3]
    if not (np.abs(R.T @ R - np.eye(3)).max() <= 1e-5 and np.linalg.det(R) > 0):
        raise ValueError(
            "T_w_table: rotation block must be orthonormal with determinant +1 (a rigid transform)"
        )
    n = plane[:3]
    if not float(R[:, 2] @ n) >= AXIS_COS_TOLERANCE:
        raise ValueError("T_w_table: its z axis must be the plane normal")
    if not abs(float(n @ T[:3, 3]) + plane[3]) <= ON_PLANE_M:
        raise ValueError("T_w_table: its origin must lie on the plane")


def _range(value: object, name: str) -> Tuple[float, float]:
    """A (lo, hi) pair of real numbers: TypeError for a non-sequence or a non-number (a
    string included), ValueError for another length."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise TypeError(f"{name}: expected a (lo, hi) pair of floats")
    seq = list(value)  # type: ignore[call-overload]
    if len(seq) != 2:
        raise ValueError(f"{name}: expected a (lo, hi) pair, got {len(seq)} values")
    if any(isinstance(x, (str, bytes)) or not hasattr(x, "__float__") for x in seq):
        raise TypeError(f"{name}: expected a (lo, hi) pair of floats")
    return float(seq[0]), float(seq[1])


def _finite32(x: float) -> bool:
    return abs(x) <= _FMAX64


def _ray(count: int, c: float, f: float, scale: float, offset: float) -> np.ndarray:
    """``f(scale * (i - c) / f + offset)`` for i = 0..count-1: the float32 ray constants."""
    a = (np.arange(count, dtype=np.float64) - c) / f
    return (scale * a + offset).astype(np.float32)


def _valid(z: np.ndarray) -> np.ndarray:
    return (z > 0) & (z <= _FMAX)


# ---------------------------------------------------------------------------------------
# 1. preprocess_disparity


@dataclass
class BackgroundCut:
    """Rule (a): whether it applied, the peak bin (-1: no nonzero pixel), its upper edge and
    the workspace's smallest disparity (1/m)."""

    applied: bool
    peak_bin: int
    peak_upper_edge: float
    workspace_min_disparity: float


def workspace_min_disparity(
    T_w_table: np.ndarray,
    workspace_x_m: Tuple[float, float],
    workspace_y_m: Tuple[float, float],
    max_height_m: float,
) -> float:
    """``1 / Zmax``, Zmax the largest camera z of the 8 corners of the workspace box
    (``inf`` when Zmax <= 0)."""
    R, t = T_w_table[:3, :3], T_w_table[:3, 3]
    r20, r21, r22, t2 = float(R[2, 0]), float(R[2, 1]), float(R[2, 2]), float(t[2])
    zmax = -np.inf
    for x in workspace_x_m:
        for y in workspace_y_m:
            for z in (0.0, max_height_m):
                zmax = max(zmax, r20 * x + r21 * y + r22 * z + t2)
    return 1.0 / zmax if zmax > 0 else float("inf")


def histogram_background_cut(
    disparity_table_removed: np.ndarray, workspace_min_disparity: float, histogram_bins: int
) -> BackgroundCut:
    """The seed's histogram maximum (rule (a)) on a table-removed disparity map."""
    vals = disparity_table_removed[disparity_table_removed != 0]
    if vals.size == 0:
        return BackgroundCut(False, -1, 0.0, workspace_min_disparity)
    mn, mx = float(vals.min()), float(vals.max())
    if mx > mn:
        scale = histogram_bins / (mx - mn)
        idx = ((vals.astype(np.float64) - mn) * scale).astype(np.int64)
        idx = np.minimum(idx, histogram_bins - 1)
        hist = np.bincount(idx, minlength=histogram_bins)
        peak = int(np.argmax(hist))  # the first fullest bin
        edge = mn + (peak + 1) * (mx - mn) / histogram_bins
    else:
        peak, edge = 0, mx
    return BackgroundCut(edge < workspace_min_disparity, peak, edge, workspace_min_disparity)


def preprocess_disparity(
    depth_m: np.ndarray,
    K: np.ndarray,
    plane: np.ndarray,
    T_w_table: np.ndarray,
    *,
    table_margin_m: float = 0.01,
    max_height_m: float = 0.35,
    workspace_x_m: Sequence[float] = (-0.30, 0.30),
    workspace_y_m: Sequence[float] = (-0.22, 0.22),
    histogram_bins: int = 128,
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Twin of ``_core.preprocess_disparity``: (disparity_raw, disparity_table_removed,
    disparity_background_removed), (H,W) float32."""
    depth_m = _require(depth_m, "depth_m", np.float32, (-1, -1))
    K = _require(K, "K", np.float64, (3, 3))
    plane = _require(plane, "plane", np.float64, (4,))
    T_w_table = _require(T_w_table, "T_w_table", np.float64, (4, 4))
    x_lo, x_hi = _range(workspace_x_m, "workspace_x_m")
    y_lo, y_hi = _range(workspace_y_m, "workspace_y_m")
    if not isinstance(histogram_bins, (int, np.integer)) or isinstance(histogram_bins, bool):
        raise TypeError("histogram_bins: expected an int")
    H, W = depth_m.shape
    if H < 1 or W < 1:
        raise ValueError("depth_m: must not be empty")
    fx, fy, cx, cy = _pinhole(K)
    _check_plane(plane)
    _check_table_frame(T_w_table, plane)
    table_margin_m, max_height_m = float(table_margin_m), float(max_height_m)
    if not _finite32(table_margin_m):
        raise ValueError("table_margin_m: must be finite")
    if not (_finite32(max_height_m) and max_height_m > table_margin_m):
        raise ValueError("max_height_m: must be finite and > table_margin_m")
    if not (_finite32(x_lo) and _finite32(x_hi) and x_lo < x_hi):
        raise ValueError("workspace_x_m: must be finite (lo, hi) with lo < hi")
    if not (_finite32(y_lo) and _finite32(y_hi) and y_lo < y_hi):
        raise ValueError("workspace_y_m: must be finite (lo, hi) with lo < hi")
    if not 1 <= histogram_bins <= MAX_HISTOGRAM_BINS:
        raise ValueError(f"histogram_bins: must be in [1, {MAX_HISTOGRAM_BINS}]")

    R, t = T_w_table[:3, :3], T_w_table[:3, 3]
    nx, ny, nz, d = (float(x) for x in plane)
    Rf = [[float(R[i, j]) for j in range(3)] for i in range(3)]
    tf = [float(x) for x in t]
    rtt0 = Rf[0][0] * tf[0] + Rf[1][0] * tf[1] + Rf[2][0] * tf[2]
    rtt1 = Rf[0][1] * tf[0] + Rf[1][1] * tf[1] + Rf[2][1] * tf[2]
    hA, hB = _ray(W, cx, fx, nx, 0.0), _ray(H, cy, fy, ny, nz)
    xA, xB = _ray(W, cx, fx, Rf[0][0], 0.0), _ray(H, cy, fy, Rf[1][0], Rf[2][0])
    yA, yB = _ray(W, cx, fx, Rf[0][1], 0.0), _ray(H, cy, fy, Rf[1][1], Rf[2][1])

    z = depth_m
    with np.errstate(all="ignore"):
        valid = _valid(z)
        disp = _F(1) / z
        h = z * (hA[None, :] + hB[:, None]) + _F(d)
        xt = z * (xA[None, :] + xB[:, None]) - _F(rtt0)
        yt = z * (yA[None, :] + yB[:, None]) - _F(rtt1)
        keep = valid & (h > _F(table_margin_m))
        inside = (
            (xt >= _F(x_lo))
            & (xt <= _F(x_hi))
            & (yt >= _F(y_lo))
            & (yt <= _F(y_hi))
            & (h <= _F(max_height_m))
        )
    zero = _F(0)
    raw = np.where(valid, disp, zero).astype(np.float32)
    tab = np.where(keep, disp, zero).astype(np.float32)
    bg = np.where(inside, tab, zero).astype(np.float32)
    dmin = workspace_min_disparity(T_w_table, (x_lo, x_hi), (y_lo, y_hi), max_height_m)
    cut = histogram_background_cut(tab, dmin, int(histogram_bins))
    if cut.applied:
        bg[(bg != 0) & (bg.astype(np.float64) <= cut.peak_upper_edge)] = 0
    return raw, tab, bg


# ---------------------------------------------------------------------------------------
# 2. segment_regions


def label8(region: np.ndarray) -> np.ndarray:
    """8-connected components of a boolean (H,W) image, pure numpy.

    Each region pixel starts with its own raster index; repeatedly every pixel takes the
    smallest label of its 3x3 neighbourhood (region pixels only), then pointer jumping
    (``label = label[label]``) shortcuts chains, until nothing changes. At the fixed point
    a component's label is the raster index of its first pixel. Returns (H,W) int64, -1 off
    the region.
    """
    H, W = region.shape
    idx = np.flatnonzero(region)  # raster order
    m = idx.size
    out = np.full(H * W, -1, np.int64)
    if m == 0:
        return out.reshape(H, W)
    compact = np.full(H * W, -1, np.int64)
    compact[idx] = np.arange(m)
    v, u = np.divmod(idx, W)
    nbrs = []
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            if dv == 0 and du == 0:
                continue
            vv, uu = v + dv, u + du
            inside = (vv >= 0) & (vv < H) & (uu >= 0) & (uu < W)
            j = np.where(inside, compact[np.where(inside, vv * W + uu, 0)], -1)
            j = np.where(j >= 0, j, np.arange(m))  # no neighbour there: the pixel itself
            nbrs.append(j)
    lab = np.arange(m)
    while True:
        new = lab.copy()
        for j in nbrs:
            np.minimum(new, lab[j], out=new)
        while True:  # pointer jumping
            jumped = new[new]
            if np.array_equal(jumped, new):
                break
            new = jumped
        if np.array_equal(new, lab):
            break
        lab = new
    out[idx] = idx[lab]
    return out.reshape(H, W)


def segment_regions(
    saliency_mask: np.ndarray, disparity: np.ndarray, *, min_area_px: int = 150
) -> Tuple[np.ndarray, int]:
    """Twin of ``_core.segment_regions``: (labels (H,W) int32, n)."""
    saliency_mask = _require(saliency_mask, "saliency_mask", np.uint8, (-1, -1))
    disparity = _require(disparity, "disparity", np.float32, (-1, -1))
    if not isinstance(min_area_px, (int, np.integer)) or isinstance(min_area_px, bool):
        raise TypeError("min_area_px: expected an int")
    h, w = saliency_mask.shape
    H, W = disparity.shape
    if h < 1 or w < 1:
        raise ValueError("saliency_mask: must not be empty")
    if H < 1 or W < 1:
        raise ValueError("disparity: must not be empty")
    if H % h != 0 or W % w != 0 or H // h != W // w:
        raise ValueError(
            "saliency_mask: (h, w) must divide disparity's (H, W) by one integer factor k"
        )
    if min_area_px < 0:
        raise ValueError("min_area_px: must be >= 0")
    k = H // h
    up = np.repeat(np.repeat(saliency_mask != 0, k, axis=0), k, axis=1)
    roots = label8(up & (disparity > 0)).ravel()
    on = roots >= 0
    first, area = np.unique(roots[on], return_counts=True)  # sorted: raster order
    kept = first[area >= max(min_area_px, 1)]
    lut = np.zeros(H * W, np.int32)
    lut[kept] = np.arange(1, kept.size + 1, dtype=np.int32)
    labels = np.zeros(H * W, np.int32)
    labels[on] = lut[roots[on]]
    return labels.reshape(H, W), int(kept.size)


# ---------------------------------------------------------------------------------------
# 3. region_points


def region_points(
    depth_m: np.ndarray, K: np.ndarray, labels: np.ndarray, n: int
) -> Tuple[np.ndarray, np.ndarray]:
    """Twin of ``_core.region_points``: (points (N,3) float32, offsets (n+1,) int64)."""
    depth_m = _require(depth_m, "depth_m", np.float32, (-1, -1))
    K = _require(K, "K", np.float64, (3, 3))
    H, W = depth_m.shape
    labels = _require(labels, "labels", np.int32, (H, W))
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool):
        raise TypeError("n: expected an int")
    if not 0 <= n <= H * W:
        raise ValueError(f"n: must be in [0, H * W], got {n}")
    fx, fy, cx, cy = _pinhole(K)
    lab = labels.ravel()
    if lab.size and (lab.min() < 0 or lab.max() > n):
        raise ValueError(f"labels: must lie in [0, n] (n = {n})")
    z = depth_m.ravel()
    idx = np.flatnonzero((lab != 0) & _valid(z))
    idx = idx[np.argsort(lab[idx], kind="stable")]
    counts = np.bincount(lab[idx], minlength=n + 1)[1:]
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    a, b = _ray(W, cx, fx, 1.0, 0.0), _ray(H, cy, fy, 1.0, 0.0)
    v, u = np.divmod(idx, W)
    zi = z[idx]
    points = np.stack([zi * a[u], zi * b[v], zi], axis=1).astype(np.float32)
    return points, offsets


# ---------------------------------------------------------------------------------------
# 4. object_frames

FRAME_KEYS = (
    "mean",
    "axes",
    "eigenvalues",
    "inliers",
    "p_pi",
    "x_pi1",
    "x_pi2",
    "w",
    "w_prime",
    "extent_m",
    "valid",
)


def object_frames(
    points: np.ndarray,
    offsets: np.ndarray,
    plane: np.ndarray,
    *,
    mahalanobis_T: float = 2.5,
    min_points: int = 30,
) -> Dict[str, np.ndarray]:
    """Twin of ``_core.object_frames``: a dict of (n, ...) arrays (see the module doc)."""
    points = _require(points, "points", np.float32, (-1, 3))
    offsets = _require(offsets, "offsets", np.int64, (-1,))
    plane = _require(plane, "plane", np.float64, (4,))
    if not isinstance(min_points, (int, np.integer)) or isinstance(min_points, bool):
        raise TypeError("min_points: expected an int")
    if offsets.size < 1:
        raise ValueError("offsets: must have n + 1 >= 1 entries")
    N = points.shape[0]
    if offsets.min() < 0 or offsets.max() > N:
        raise ValueError(f"offsets: must lie in [0, N] (N = {N} points)")
    if np.any(np.diff(offsets) < 0):
        raise ValueError("offsets: must be non-decreasing")
    _check_plane(plane)
    T = float(mahalanobis_T)
    if not (T > 0 and np.isfinite(T)):
        raise ValueError("mahalanobis_T: must be finite and > 0")
    if min_points < 1:
        raise ValueError("min_points: must be >= 1")

    n = offsets.size - 1
    out = {k: np.zeros((n, 3)) for k in FRAME_KEYS}
    out["axes"] = np.zeros((n, 3, 3))
    out["inliers"] = np.zeros(n, np.int64)
    out["valid"] = np.zeros(n, bool)
    Np, d = plane[:3].astype(np.float64), float(plane[3])
    for r in range(n):
        P = points[offsets[r] : offsets[r + 1]].astype(np.float64)
        m = P.shape[0]
        if m == 0:
            continue
        if not np.all(np.isfinite(P)):
            raise ValueError(f"points: must be finite (region {r + 1})")
        # Mahalanobis distance to O (seed §3.4), one pass, ridge-regularised covariance.
        mu = P.mean(axis=0)
        C = P - mu
        cov = C.T @ C / m
        cov += (RIDGE_REL * np.trace(cov) / 3.0 + RIDGE_ABS) * np.eye(3)
        d2 = np.einsum("ij,jk,ik->i", C, np.linalg.inv(cov), C)
        Q = P[d2 < T * T]
        mi = Q.shape[0]
        out["inliers"][r] = mi
        if mi < min_points:
            continue
        # PCA of the inliers
        mean = Q.mean(axis=0)
        Cq = Q - mean
        lam, V = np.linalg.eigh(Cq.T @ Cq / mi)  # ascending
        # x3: most aligned with N (the seed's "smallest inner product" would not give the up
        # axis that its in-plane construction of x_pi1, x_pi2 needs)
        i3 = int(np.argmax(np.abs(V.T @ Np)))
        i2, i1 = [i for i in range(3) if i != i3]  # ascending: x1 has the larger eigenvalue
        x3, x1 = V[:, i3], V[:, i1]
        if x3 @ Np < 0:
            x3 = -x3
        if x1 @ mean > 0:  # x1 . (-mean) >= 0
            x1 = -x1
        x2 = np.cross(x3, x1)
        a1, a2 = Q @ x1, Q @ x2
        heights = Q @ Np + d
        # table-plane quantities, Eq. (2)
        p_pi = mean - (Np @ mean + d) * Np
        xp = []
        for x in (x1, x2):
            v = np.cross(Np, np.cross(x, Np))
            v = v / np.linalg.norm(v)
            xp.append(-v if v @ p_pi > 0 else v)  # x_pi . (-p_pi) >= 0
        c = -p_pi + (Np @ p_pi) * Np
        cn = np.linalg.norm(c)
        c = c / cn if cn > 0 else np.zeros(3)
        w = xp[0] if xp[0] @ c >= xp[1] @ c else xp[1]
        out["mean"][r] = mean
        out["axes"][r] = np.stack([x1, x2, x3], axis=1)
        out["eigenvalues"][r] = (lam[i1], lam[i2], lam[i3])
        out["p_pi"][r] = p_pi
        out["x_pi1"][r], out["x_pi2"][r] = xp
        out["w"][r] = w
        out["w_prime"][r] = np.cross(Np, w)
        out["extent_m"][r] = (np.ptp(a1), np.ptp(a2), heights.max())
        out["valid"][r] = True
    return out


# ---------------------------------------------------------------------------------------
# Synthetic table scene for the tests and the bench (ray cast exactly in float64)

ID_NONE, ID_TABLE, ID_WALL = 0, 1, 2


@dataclass(frozen=True)
class SceneBox:
    """A box standing on the table: centre (x, y) in the table frame, yaw about z (rad),
    size (length along its own x, width, height), metres."""

    x: float
    y: float
    yaw: float
    size: Tuple[float, float, float]


@dataclass(frozen=True)
class SceneCylinder:
    """A vertical cylinder standing on the table: centre (x, y), radius, height, metres."""

    x: float
    y: float
    radius: float
    height: float


@dataclass
class TableScene:
    """``depth_m`` (H,W) float32 with holes; ``ids`` (H,W) int: what each pixel sees
    (ID_NONE, ID_TABLE, ID_WALL, 3 + object index); ``points_c`` (H,W,3) float64 exact hit
    points in the camera frame; K, plane, T_w_table; the objects; ``holes`` (H,W) bool."""

    depth_m: np.ndarray
    ids: np.ndarray
    points_c: np.ndarray
    K: np.ndarray
    plane: np.ndarray
    T_w_table: np.ndarray
    objects: List[object] = field(default_factory=list)
    holes: np.ndarray | None = None

    def object_id(self, index: int) -> int:
        return 3 + index


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def make_table_scene(
    width: int = 640,
    height: int = 480,
    f: float = 525.0,
    distance_m: float = 0.9,
    elevation_deg: float = 35.0,
    wall_y_m: float = 0.6,
    wall_facing_camera: bool = True,
    objects: Sequence[object] | None = None,
    n_holes: int = 40,
    seed: int = 0,
) -> TableScene:
    """A camera ``distance_m`` from the table-frame origin, its optical axis ``elevation_deg``
    below the table plane (the table seen tilted by that angle), a table z = 0 (x in
    [-0.8, 0.8], y in [-0.8, wall_y_m]), a wall behind it rising from the line y = wall_y_m,
    and boxes / cylinders on the table; ``n_holes`` random 3x3 holes (depth 0) plus a few
    NaN pixels. The wall faces the camera (perpendicular to the optical axis, one depth, as
    the background of the seed's Fig. 3 is seen) or, with ``wall_facing_camera=False``,
    stands vertical (its depth then spreads over many histogram bins)."""
    if objects is None:
        objects = default_objects()
    e = np.radians(elevation_deg)
    cam = np.array([0.0, -distance_m * np.cos(e), distance_m * np.sin(e)])
    zc = -cam / np.linalg.norm(cam)
    xc = np.array([1.0, 0.0, 0.0])
    yc = np.cross(zc, xc)
    R_tc = np.stack([xc, yc, zc], axis=1)  # camera axes in the table frame
    K = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
    u, v = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    rays_c = np.stack([(u - K[0, 2]) / f, (v - K[1, 2]) / f, np.ones_like(u)], axis=-1)
    d = rays_c @ R_tc.T  # table-frame directions; the parameter t is the camera z
    o = cam
    best = np.full(u.shape, np.inf)
    ids = np.zeros(u.shape, np.int64)

    def take(t: np.ndarray, ident: int) -> None:
        better = (t > 1e-6) & (t < best)
        best[better] = t[better]
        ids[better] = ident

    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[2] / d[..., 2]
        p = o + t[..., None] * d
        ok = (np.abs(p[..., 0]) <= 0.8) & (p[..., 1] >= -0.8) & (p[..., 1] <= wall_y_m)
        take(np.where(ok, t, np.inf), ID_TABLE)
        if wall_facing_camera:  # (p - p_w) . z_c = 0: t is the camera z of p_w for every ray
            t = np.full(u.shape, float((np.array([0.0, wall_y_m, 0.0]) - o) @ zc))
        else:
            t = (wall_y_m - o[1]) / d[..., 1]
        p = o + t[..., None] * d
        ok = (np.abs(p[..., 0]) <= 1.2) & (p[..., 2] >= 0) & (p[..., 2] <= 1.2)
        take(np.where(ok, t, np.inf), ID_WALL)
        for i, ob in enumerate(objects):
            if isinstance(ob, SceneBox):
                Rz = _rot_z(ob.yaw)
                ob_o = Rz.T @ (o - np.array([ob.x, ob.y, 0.0]))
                ob_d = d @ Rz  # Rz^T d per pixel
                L, Wd, Hh = ob.size
                lo = np.array([-L / 2, -Wd / 2, 0.0])
                hi = np.array([L / 2, Wd / 2, Hh])
                t1 = (lo - ob_o) / ob_d
                t2 = (hi - ob_o) / ob_d
                t_in = np.minimum(t1, t2).max(axis=-1)
                t_out = np.maximum(t1, t2).min(axis=-1)
                take(np.where((t_in <= t_out) & (t_in > 0), t_in, np.inf), 3 + i)
            else:
                ox, oy = o[0] - ob.x, o[1] - ob.y
                a = d[..., 0] ** 2 + d[..., 1] ** 2
                b = 2 * (ox * d[..., 0] + oy * d[..., 1])
                c = ox**2 + oy**2 - ob.radius**2
                disc = b * b - 4 * a * c
                ts = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
                zs = o[2] + ts * d[..., 2]
                take(np.where((disc >= 0) & (zs >= 0) & (zs <= ob.height), ts, np.inf), 3 + i)
                tc = (ob.height - o[2]) / d[..., 2]
                pc = o + tc[..., None] * d
                r2 = (pc[..., 0] - ob.x) ** 2 + (pc[..., 1] - ob.y) ** 2
                take(np.where(r2 <= ob.radius**2, tc, np.inf), 3 + i)
    hit = np.isfinite(best)
    depth = np.where(hit, best, 0.0)
    points_c = rays_c * depth[..., None]
    rng = np.random.default_rng(seed)
    holes = ~hit
    for _ in range(n_holes):
        hv, hu = rng.integers(1, height - 1), rng.integers(1, width - 1)
        holes[hv - 1 : hv + 2, hu - 1 : hu + 2] = True
    depth32 = np.where(holes, 0.0, depth).astype(np.float32)
    nan_at = rng.integers(0, height * width, size=20)
    depth32.ravel()[nan_at] = np.nan
    holes.ravel()[nan_at] = True
    R_ct = R_tc.T
    T_w_table = np.eye(4)
    T_w_table[:3, :3] = R_ct
    T_w_table[:3, 3] = -R_ct @ cam
    normal = R_ct[:, 2]
    plane = np.array([*normal, -float(normal @ T_w_table[:3, 3])])
    return TableScene(depth32, ids, points_c, K, plane, T_w_table, list(objects), holes)


def default_objects() -> List[object]:
    """Three objects in the default workspace (a flat box of yaw 25°, a taller box, a
    cylinder), a tiny box (a region under 150 px) and a far clutter box outside the
    workspace's x range."""
    return [
        SceneBox(-0.14, 0.02, np.radians(25.0), (0.18, 0.09, 0.025)),
        SceneBox(0.14, -0.10, np.radians(-10.0), (0.10, 0.07, 0.09)),
        SceneCylinder(0.04, 0.14, 0.035, 0.12),
        SceneBox(-0.03, -0.16, 0.0, (0.015, 0.015, 0.015)),
        SceneBox(0.45, 0.05, 0.0, (0.06, 0.06, 0.08)),
    ]


def coarse_saliency(ids: np.ndarray, object_ids: Sequence[int], k: int = 4) -> np.ndarray:
    """A stand-in for the thresholded saliency map: the pixels of ``object_ids`` pooled to a
    1/k grid (any pixel in a cell), dilated by one cell; (H/k, W/k) uint8 0 / 255."""
    H, W = ids.shape
    on = np.isin(ids, object_ids).reshape(H // k, k, W // k, k).any(axis=(1, 3))
    pad = np.pad(on, 1)
    out = np.zeros_like(on)
    for dv in range(3):
        for du in range(3):
            out |= pad[dv : dv + on.shape[0], du : du + on.shape[1]]
    return (out * 255).astype(np.uint8)
