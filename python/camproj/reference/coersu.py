"""Numpy twin of COERSU's kernels (``cpp/include/camproj/coersu.hpp``).

The region-edge segmentation whose nine parameters the genetic tuner sets (seed 002,
Jafari and Jarvis, Sec. 3.1), the edge-mismatch error of the tuner's fitness (Eq. 1)
and the region moments of recognition and orientation (Sec. 3.2, Eqs. 2-5; Sec. 3.6,
Eq. 7). Same steps and the same float32 / float64 arithmetic as the C++ kernel, so
labels, edges and errors are equal and the moments agree to rounding.
"""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np

from camproj.reference._checks import require as _require
from camproj.reference.cloud import label8

MOMENT_COLUMNS = (
    "m00",
    "m10",
    "m01",
    "mu20",
    "mu11",
    "mu02",
    "nu20",
    "nu11",
    "nu02",
    "A",
    "B",
    "theta_rad",
    "perimeter_px",
    "area_px",
    "mean_r",
    "mean_g",
    "mean_b",
)

DEFAULTS = {
    "zoom": 1,
    "sigma_px": 1.0,
    "edge_low": 20.0,
    "edge_high": 60.0,
    "color_tol": 8.0,
    "min_area_px": 40,
    "bg_tol": 30.0,
    "sat_gate": 1.0,
    "grow_px": 1,
}


def _check(p: dict) -> None:
    for key in ("sigma_px", "edge_low", "edge_high", "color_tol", "bg_tol"):
        v = float(p[key])
        if not math.isfinite(v) or v < 0 or v > 1e9:  # 1e9: squared, still a float32
            raise ValueError(f"{key}: must be finite and in [0, 1e9], got {v}")
    if not 1 <= int(p["zoom"]) <= 8:
        raise ValueError(f"zoom: must be in 1..8, got {p['zoom']}")
    if float(p["sigma_px"]) > 10:
        raise ValueError(f"sigma_px: must be <= 10, got {p['sigma_px']}")
    if int(p["min_area_px"]) < 1:
        raise ValueError(f"min_area_px: must be >= 1, got {p['min_area_px']}")
    s = float(p["sat_gate"])
    if not math.isfinite(s) or not 0 <= s <= 1:
        raise ValueError(f"sat_gate: must be in [0, 1], got {s}")
    if not 0 <= int(p["grow_px"]) <= 32:
        raise ValueError(f"grow_px: must be in 0..32, got {p['grow_px']}")


def _zoom_out(rgb: np.ndarray, z: int) -> np.ndarray:
    H, W = rgb.shape[0] // z, rgb.shape[1] // z
    blocks = rgb[: H * z, : W * z].astype(np.int64).reshape(H, z, W, z, 3)
    # the C++ sums dy then dx: integer sums are exact in any order
    s = blocks.sum(axis=(1, 3))
    return (s.astype(np.float32) / np.float32(z * z)).astype(np.float32)


def _gaussian(img: np.ndarray, sigma: float) -> np.ndarray:
    if sigma <= 0:
        return img
    r = int(math.ceil(3.0 * sigma))
    i = np.arange(-r, r + 1)
    kd = np.array([math.exp(-(int(j) * int(j)) / (2.0 * sigma * sigma)) for j in i])
    total = 0.0
    for v in kd:  # the C++ sums the taps in order
        total += v
    k = (kd / total).astype(np.float32)
    h, w = img.shape[:2]
    tmp = np.zeros_like(img)
    for t, off in enumerate(range(-r, r + 1)):
        xs = np.clip(np.arange(w) + off, 0, w - 1)
        tmp = tmp + k[t] * img[:, xs]
    out = np.zeros_like(img)
    for t, off in enumerate(range(-r, r + 1)):
        ys = np.clip(np.arange(h) + off, 0, h - 1)
        out = out + k[t] * tmp[ys]
    return out


def _sobel_g2(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    P = np.pad(img, ((1, 1), (1, 1), (0, 0)), mode="edge")

    def at(dy: int, dx: int) -> np.ndarray:
        return P[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]

    two = np.float32(2.0)
    gx = (at(-1, 1) + two * at(0, 1) + at(1, 1)) - (at(-1, -1) + two * at(0, -1) + at(1, -1))
    gy = (at(1, -1) + two * at(1, 0) + at(1, 1)) - (at(-1, -1) + two * at(-1, 0) + at(-1, 1))
    acc = np.zeros((h, w), np.float32)
    for c in range(img.shape[2]):
        acc = acc + gx[:, :, c] * gx[:, :, c]
        acc = acc + gy[:, :, c] * gy[:, :, c]
    return acc


def _hysteresis(g2: np.ndarray, low2: np.float32, high2: np.float32) -> np.ndarray:
    weak = g2 > low2
    comp = label8(weak)
    strong_roots = np.unique(comp[(g2 > high2) & weak])
    return np.isin(comp, strong_roots) & weak


def _label_graph(mask: np.ndarray, join_r: np.ndarray, join_d: np.ndarray) -> np.ndarray:
    """4-connected components of ``mask`` where right / down neighbours join when
    ``join_r`` (h, w-1) / ``join_d`` (h-1, w) say so; labels are the raster index of each
    component's first pixel (min-label propagation and pointer jumping), -1 off the mask."""
    h, w = mask.shape
    lab = np.where(mask, np.arange(h * w).reshape(h, w), -1).ravel()
    idx = np.flatnonzero(mask)
    jr = np.zeros((h, w), bool)
    jr[:, :-1] = join_r & mask[:, :-1] & mask[:, 1:]
    jd = np.zeros((h, w), bool)
    jd[:-1, :] = join_d & mask[:-1, :] & mask[1:, :]
    a_r = np.flatnonzero(jr)
    a_d = np.flatnonzero(jd)
    src = np.concatenate([a_r, a_d, a_r + 1, a_d + w])
    dst = np.concatenate([a_r + 1, a_d + w, a_r, a_d])
    cur = lab.copy()
    while True:
        new = cur.copy()
        np.minimum.at(new, dst, cur[src])
        while True:
            jumped = new.copy()
            jumped[idx] = new[new[idx]]
            if np.array_equal(jumped, new):
                break
            new = jumped
        if np.array_equal(new, cur):
            break
        cur = new
    return cur.reshape(h, w)


def _renumber(first_index_labels: np.ndarray) -> Tuple[np.ndarray, int]:
    """Labels given as first-pixel raster indices (-1 none) -> 1..n in that order."""
    roots = np.unique(first_index_labels[first_index_labels >= 0])
    out = np.zeros(first_index_labels.shape, np.int32)
    ok = first_index_labels >= 0
    out[ok] = (np.searchsorted(roots, first_index_labels[ok]) + 1).astype(np.int32)
    return out, int(roots.size)


def segment(rgb: np.ndarray, **params: object) -> Tuple[np.ndarray, int, np.ndarray]:
    """Twin of ``_core.coersu_segment``: (labels (H, W) int32, n, edges (H, W) uint8)."""
    _require(rgb, "rgb", np.uint8, (-1, -1, 3))
    for key in params:
        if key not in DEFAULTS:
            raise TypeError(f"unknown parameter {key!r}")
    p = {**DEFAULTS, **params}
    _check(p)
    z = int(p["zoom"])
    H, W = rgb.shape[:2]
    if H < z or W < z:
        raise ValueError("rgb: smaller than one zoom x zoom block")
    img = _gaussian(_zoom_out(rgb, z), float(p["sigma_px"]))
    h, w = img.shape[:2]
    lo = min(float(p["edge_low"]), float(p["edge_high"]))
    hi = float(p["edge_high"])
    E = _hysteresis(_sobel_g2(img), np.float32(lo * lo), np.float32(hi * hi))

    tol = np.float32(float(p["color_tol"]))
    jr = np.all(np.abs(img[:, 1:] - img[:, :-1]) <= tol, axis=2)
    jd = np.all(np.abs(img[1:, :] - img[:-1, :]) <= tol, axis=2)
    reg_first = _label_graph(~E, jr, jd)
    region, nr = _renumber(reg_first)
    flat = region.ravel()
    size = np.bincount(flat, minlength=nr + 1)
    sums = np.stack(
        [np.bincount(flat, weights=img[:, :, c].ravel().astype(np.float64), minlength=nr + 1)
         for c in range(3)],
        axis=1,
    )  # fmt: skip
    ring = np.zeros((h, w), bool)
    ring[0, :] = ring[-1, :] = ring[:, 0] = ring[:, -1] = True
    vals = np.sort(img[ring], axis=0)
    bref = vals[(vals.shape[0] - 1) // 2].astype(np.float64)
    kind = np.zeros(nr + 1, np.uint8)
    min_area = int(p["min_area_px"])
    for r in range(1, nr + 1):
        if size[r] < min_area:
            continue
        mean = sums[r] / float(size[r])
        d2 = 0.0
        for c in range(3):
            d2 += (mean[c] - bref[c]) * (mean[c] - bref[c])
        mx, mn = max(mean), min(mean)
        sat = (mx - mn) / mx if mx > 0 else 0.0
        kind[r] = 1 if (math.sqrt(d2) <= float(p["bg_tol"]) and sat < float(p["sat_gate"])) else 2
    k = np.where(E, 0, kind[region])
    obj = k == 2
    undecided = k == 0

    def grow_once(m: np.ndarray) -> np.ndarray:
        P = np.pad(m, 1)
        near = np.zeros_like(m)
        for dy in range(3):
            for dx in range(3):
                near |= P[dy : dy + h, dx : dx + w]
        return m | (near & undecided)

    for _ in range(int(p["grow_px"])):
        nxt = grow_once(obj)
        if np.array_equal(nxt, obj):
            break
        obj = nxt
    # connected through one more step; numbered by the first object pixel in raster order
    comp = label8(grow_once(obj)).ravel()
    oflat = obj.ravel()
    ocomp = comp[oflat]
    roots, first, osize = np.unique(ocomp, return_index=True, return_counts=True)
    order = np.argsort(first, kind="stable")
    number = {}
    n = 0
    for j in order:
        if osize[j] >= min_area:
            n += 1
            number[int(roots[j])] = n
    work = np.zeros(h * w, np.int32)
    work[oflat] = [number.get(int(c), 0) for c in ocomp]
    work = work.reshape(h, w)
    ys = np.minimum(np.arange(H) // z, h - 1)
    xs = np.minimum(np.arange(W) // z, w - 1)
    labels = np.ascontiguousarray(work[ys][:, xs]).astype(np.int32)
    return labels, n, label_edges(labels)


def label_edges(labels: np.ndarray) -> np.ndarray:
    """Twin of ``_core.coersu_label_edges``: 1 where a 4-neighbour has another label."""
    _require(labels, "labels", np.int32, (-1, -1))
    e = np.zeros(labels.shape, bool)
    dr = labels[:, 1:] != labels[:, :-1]
    dd = labels[1:, :] != labels[:-1, :]
    e[:, :-1] |= dr
    e[:, 1:] |= dr
    e[:-1, :] |= dd
    e[1:, :] |= dd
    return e.astype(np.uint8)


def _dilate(a: np.ndarray, r: int) -> np.ndarray:
    h, w = a.shape
    P = np.pad(a, r)
    out = np.zeros((h, w), bool)
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            out |= P[dy : dy + h, dx : dx + w]
    return out


def edge_mismatch(edges: np.ndarray, truth: np.ndarray, *, tol_px: int = 1) -> int:
    """Twin of ``_core.coersu_edge_mismatch`` (seed 002 Eq. 1's error_i)."""
    _require(edges, "edges", np.uint8, (-1, -1))
    _require(truth, "truth", np.uint8, edges.shape)
    if tol_px < 0:
        raise ValueError(f"tol_px: must be >= 0, got {tol_px}")
    P, T = edges != 0, truth != 0
    if tol_px == 0:
        return int(np.count_nonzero(P ^ T))
    return int(
        np.count_nonzero(P & ~_dilate(T, tol_px)) + np.count_nonzero(T & ~_dilate(P, tol_px))
    )


def region_moments(labels: np.ndarray, n: int, rgb: np.ndarray) -> np.ndarray:
    """Twin of ``_core.coersu_region_moments``: (n, 17) float64, columns
    :data:`MOMENT_COLUMNS` (seed 002 Eqs. 2-5 and 7, perimeter, area, mean colour)."""
    _require(labels, "labels", np.int32, (-1, -1))
    _require(rgb, "rgb", np.uint8, (labels.shape[0], labels.shape[1], 3))
    if not 0 <= n <= labels.size:
        raise ValueError(f"n: must be in [0, H * W] = [0, {labels.size}], got {n}")
    if labels.size and (labels.min() < 0 or labels.max() > n):
        raise ValueError("labels: a label outside [0, n]")
    out = np.zeros((n, len(MOMENT_COLUMNS)))
    H, W = labels.shape
    pad = np.pad(labels, 1, constant_values=-1)
    for lab in range(1, n + 1):
        m = labels == lab
        ys, xs = np.nonzero(m)
        if ys.size == 0:
            continue
        x, y = xs.astype(np.float64), ys.astype(np.float64)
        m00 = float(ys.size)
        m10, m01 = float(x.sum()), float(y.sum())
        xb, yb = m10 / m00, m01 / m00
        dx, dy = x - xb, y - yb
        mu20, mu11, mu02 = float((dx * dx).sum()), float((dx * dy).sum()), float((dy * dy).sum())
        a2 = m00 * m00
        nu20, nu11, nu02 = mu20 / a2, mu11 / a2, mu02 / a2
        c = pad[1:-1, 1:-1] == lab
        per = sum(
            int(np.count_nonzero(c & (pad[1 + dy_ : 1 + dy_ + H, 1 + dx_ : 1 + dx_ + W] != lab)))
            for dy_, dx_ in ((0, 1), (0, -1), (1, 0), (-1, 0))
        )
        col = rgb[m].astype(np.float64)
        out[lab - 1] = [
            m00, m10, m01, mu20, mu11, mu02, nu20, nu11, nu02,
            nu20 + nu02, (nu20 - nu02) ** 2 + 4.0 * nu11 * nu11,
            0.5 * math.atan2(2.0 * mu11, mu20 - mu02),
            float(per), m00, *col.mean(axis=0),
        ]  # fmt: skip
    return out
