"""Numpy twin of ``camproj._core.separate_regions`` (cpp/include/camproj/separate.hpp).

Each region's points are dropped onto the table plane π (seed Sec. 3.2) and clustered on
a top-down occupancy grid: the 8-connected components of the occupied cells (the table-
plane form of Euclidean cluster extraction on a voxel grid, Rusu 2009, PhD thesis). Same
steps and the same float / double arithmetic as the C++ kernel, so the labels are equal.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from camproj.reference._checks import require as _require
from camproj.reference.cloud import _check_plane, _pinhole, _ray, _valid, label8

MAX_GRID_CELLS = 1 << 24


def _int_arg(x: object, name: str) -> int:
    if not isinstance(x, (int, np.integer)) or isinstance(x, bool):
        raise TypeError(f"{name}: expected an int")
    return int(x)


def table_basis(plane: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The in-plane unit vectors e1 = N_π × r / |N_π × r|, e2 = N_π × e1 of separate.hpp."""
    n = np.asarray(plane[:3], dtype=np.float64)
    r = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    c = np.cross(n, r)
    e1 = c / np.linalg.norm(c)
    return e1, np.cross(n, e1)


def split_bridges(occupied: np.ndarray, comp: np.ndarray, min_core: int) -> np.ndarray:
    """Twin of separate.cpp's bridge splitting: ``comp`` (label8's labels, -1 empty) with
    each component of two or more cores (3x3-eroded components of >= ``min_core`` cells)
    cut into one part per core, every cell to its nearest core cell (ties: the first in
    raster order). Returns labels that are equal per part, -1 empty."""
    pad = np.pad(occupied, 1)
    gi, gj = occupied.shape
    eroded = np.ones_like(occupied)
    for dv in range(3):
        for du in range(3):
            eroded &= pad[dv : dv + gi, du : du + gj]
    core = label8(eroded).ravel()
    flat = comp.ravel()
    ids, size = np.unique(core[core >= 0], return_counts=True)
    big = np.isin(core, ids[size >= min_core])
    core_cells = np.flatnonzero(big)  # raster order
    out = flat.copy()
    for c in np.unique(flat[flat >= 0]):
        mine = core_cells[flat[core_cells] == c]
        if np.unique(core[mine]).size < 2:
            continue
        cells = np.flatnonzero(flat == c)
        r, q = np.divmod(cells, gj)
        kr, kq = np.divmod(mine, gj)
        d2 = (r[:, None] - kr[None, :]) ** 2 + (q[:, None] - kq[None, :]) ** 2
        # a part's label: its core's label shifted past every component label
        out[cells] = gi * gj + core[mine[np.argmin(d2, axis=1)]]
    return out.reshape(gi, gj)


def separate_regions(
    depth_m: np.ndarray,
    K: np.ndarray,
    plane: np.ndarray,
    labels: np.ndarray,
    n: int,
    *,
    cell_m: float = 0.008,
    min_cell_points: int = 1,
    min_core_cells: int = 6,
    min_points: int = 150,
    merge_height_m: float = 0.015,
    depth_margin_m: float = 0.015,
) -> Tuple[np.ndarray, int]:
    """Twin of ``_core.separate_regions``: (labels (H, W) int32, m)."""
    depth_m = _require(depth_m, "depth_m", np.float32, (-1, -1))
    K = _require(K, "K", np.float64, (3, 3))
    plane = _require(plane, "plane", np.float64, (4,))
    H, W = depth_m.shape
    labels = _require(labels, "labels", np.int32, (H, W))
    n = _int_arg(n, "n")
    min_cell_points = _int_arg(min_cell_points, "min_cell_points")
    min_core_cells = _int_arg(min_core_cells, "min_core_cells")
    min_points = _int_arg(min_points, "min_points")
    cell_m = float(cell_m)
    if n < 0:
        raise ValueError("n: must be >= 0")
    if n > depth_m.shape[0] * depth_m.shape[1]:
        raise ValueError(f"n: must be <= H * W ({depth_m.shape[0] * depth_m.shape[1]}), got {n}")
    if not (np.isfinite(cell_m) and cell_m > 0):
        raise ValueError("cell_m: must be finite and > 0")
    if min_cell_points < 1:
        raise ValueError("min_cell_points: must be >= 1")
    if min_core_cells < 0:
        raise ValueError("min_core_cells: must be >= 0")
    if min_points < 0:
        raise ValueError("min_points: must be >= 0")
    merge_height_m, depth_margin_m = float(merge_height_m), float(depth_margin_m)
    if not np.isfinite(merge_height_m):
        raise ValueError("merge_height_m: must be finite")
    if not (np.isfinite(depth_margin_m) and depth_margin_m >= 0):
        raise ValueError("depth_margin_m: must be finite and >= 0")
    fx, fy, cx, cy = _pinhole(K)
    _check_plane(plane)
    lab = labels.ravel()
    if lab.size and (lab.min() < 0 or lab.max() > n):
        raise ValueError(f"labels: must lie in [0, n] (n = {n})")
    z = depth_m.ravel()
    idx = np.flatnonzero((lab != 0) & _valid(z))  # raster order
    a, b = _ray(W, cx, fx, 1.0, 0.0), _ray(H, cy, fy, 1.0, 0.0)
    v, u = np.divmod(idx, W)
    zi = z[idx]
    x0 = (zi * a[u]).astype(np.float64)
    x1 = (zi * b[v]).astype(np.float64)
    x2 = zi.astype(np.float64)
    e1, e2 = table_basis(plane)
    ci = np.floor((x0 * e1[0] + x1 * e1[1] + x2 * e1[2]) / cell_m).astype(np.int64)
    cj = np.floor((x0 * e2[0] + x1 * e2[1] + x2 * e2[2]) / cell_m).astype(np.int64)
    li = lab[idx]
    nrm = plane[:3]
    h = x0 * nrm[0] + x1 * nrm[1] + x2 * nrm[2] + plane[3]
    # a cluster's key: its label and the grid raster index of its first cell (< 2**24)
    cluster = np.full(idx.size, -1, np.int64)
    for label in np.unique(li):
        sel = np.flatnonzero(li == label)
        i, j = ci[sel] - ci[sel].min(), cj[sel] - cj[sel].min()
        gi, gj = int(i.max()) + 1, int(j.max()) + 1
        if gi > MAX_GRID_CELLS // gj:
            raise ValueError(
                f"labels: region {label} spans more than {MAX_GRID_CELLS} grid cells "
                "(cell_m too small?)"
            )
        cell = i * gj + j
        counts = np.bincount(cell, minlength=gi * gj)
        occupied = (counts >= min_cell_points).reshape(gi, gj)
        comp = label8(occupied)
        if min_core_cells > 0:
            comp = split_bridges(occupied, comp, min_core_cells)
        comp = comp.ravel()[cell]
        cluster[sel] = np.where(comp >= 0, int(label) * MAX_GRID_CELLS * 2 + comp, -1)
    on = np.flatnonzero(cluster >= 0)
    keys, first, inverse, size = np.unique(
        cluster[on], return_index=True, return_inverse=True, return_counts=True
    )
    kept = np.flatnonzero(size >= max(min_points, 1))
    kept = kept[np.argsort(idx[on][first[kept]], kind="stable")]  # by first pixel
    lut = np.zeros(keys.size, np.int32)
    lut[kept] = np.arange(1, kept.size + 1, dtype=np.int32)
    out = np.zeros(H * W, np.int32)
    out[idx[on]] = lut[inverse.ravel()]
    m = int(kept.size)
    if merge_height_m < 0 or m < 2:
        return out.reshape(H, W), m
    # merging the pieces of one object that a nearer object cuts in two (separate.hpp)
    sel = out[idx] > 0
    q_of = out[idx][sel] - 1
    top = np.full(m, -np.inf)
    np.maximum.at(top, q_of, h[sel])
    cells = []
    for q in range(m):
        c = np.unique(np.stack([ci[sel][q_of == q], cj[sel][q_of == q]], axis=1), axis=0)
        cells.append(c)  # sorted by (i, j)
    parent = list(range(m))

    def root(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    e = (e1, e2, nrm)
    for qa in range(m):
        for qb in range(qa + 1, m):
            if not abs(top[qa] - top[qb]) <= merge_height_m:
                continue
            if _hidden_gap(cells[qa], cells[qb], min(top[qa], top[qb]), qa, qb, out, depth_m,
                           (fx, fy, cx, cy), plane, e, cell_m, depth_margin_m):  # fmt: skip
                ra, rb = root(qa), root(qb)
                parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([root(q) for q in range(m)])
    new = np.zeros(m + 1, np.int32)
    uniq = np.flatnonzero(roots == np.arange(m))
    rank = np.zeros(m, np.int32)
    rank[uniq] = np.arange(1, uniq.size + 1)
    new[1:] = rank[roots]
    out[idx] = new[out[idx]]
    return out.reshape(H, W), int(uniq.size)


def _hidden_gap(
    ca_cells: np.ndarray,
    cb_cells: np.ndarray,
    htop: float,
    qa: int,
    qb: int,
    out: np.ndarray,
    depth_m: np.ndarray,
    pinhole: Tuple[float, float, float, float],
    plane: np.ndarray,
    e: Tuple[np.ndarray, np.ndarray, np.ndarray],
    cell_m: float,
    margin: float,
) -> bool:
    """Whether the gap between two clusters is hidden by a third one and nowhere seen free
    (the merge test of separate.hpp)."""
    fx, fy, cx, cy = pinhole
    e1, e2, nrm = e
    H, W = depth_m.shape
    d2 = ((ca_cells[:, None, :] - cb_cells[None, :, :]) ** 2).sum(axis=2)
    a, b = np.unravel_index(int(np.argmin(d2)), d2.shape)  # first minimum, (a, b) order
    ca, cb = ca_cells[a], cb_cells[b]
    K = max(int(np.ceil(np.sqrt(float(d2[a, b])))) - 1, 1)  # one sample where cells touch
    total = hidden = free = 0
    for kk in range(1, K + 1):
        f = kk / (K + 1)
        si = (ca[0] + 0.5) + f * float(cb[0] - ca[0])
        sj = (ca[1] + 0.5) + f * float(cb[1] - ca[1])
        for lv in (1, 2, 3):
            hh = htop * lv / 4.0
            ps, pt, pn = si * cell_m, sj * cell_m, hh - plane[3]
            X = [ps * e1[r] + pt * e2[r] + pn * nrm[r] for r in range(3)]
            if not X[2] > 0:
                continue
            uf = np.floor(fx * X[0] / X[2] + cx + 0.5)
            vf = np.floor(fy * X[1] / X[2] + cy + 0.5)
            if not (0 <= uf < W and 0 <= vf < H):
                continue
            zm = depth_m[int(vf), int(uf)]
            if not _valid(zm):
                continue
            total += 1  # a sample with a measured depth: one with none tells nothing
            if float(zm) > X[2] + margin:
                free += 1
            elif float(zm) < X[2] - margin:
                lo = int(out[int(vf) * W + int(uf)])
                if lo > 0 and lo - 1 not in (qa, qb):
                    hidden += 1
    return total > 0 and 2 * hidden >= total and 8 * free <= total
