"""Numpy twins of camproj._core.arrow_features and klt_track (cpp/include/camproj/track.hpp).

Seed §4.3: the arrow is the difference of the image with the pattern and the image just
before it is projected; its segments ab, ac, ad are found by the Hough transform and meet
at the vertex a. §5.3: the four points are tracked by KLT. The math, step by step, is in
the header; these functions follow it in the same order, in double, without OpenCV.
"""

from __future__ import annotations

import numpy as np

_NAN2 = np.array([np.nan, np.nan])


def _failed(reason: str) -> dict:
    return {
        "a": _NAN2.copy(),
        "b": _NAN2.copy(),
        "c": _NAN2.copy(),
        "d": _NAN2.copy(),
        "segments": np.full((3, 2, 2), np.nan),
        "ok": False,
        "reason": reason,
    }


def _tls(x: np.ndarray, y: np.ndarray):
    """(centroid, dir, normal, rho) of the total-least-squares line; None for < 2 points."""
    if x.size < 2:
        return None
    mx, my = x.sum() / x.size, y.sum() / y.size
    dx, dy = x - mx, y - my
    phi = 0.5 * np.arctan2(2.0 * np.sum(dx * dy), np.sum(dx * dx) - np.sum(dy * dy))
    c = np.array([mx, my])
    d = np.array([np.cos(phi), np.sin(phi)])
    n = np.array([-d[1], d[0]])
    return c, d, n, n[0] * mx + n[1] * my


def _intersect(lines: list) -> np.ndarray | None:
    M = np.zeros((2, 2))
    r = np.zeros(2)
    for _, _, n, rho in lines:
        M[0, 0] += n[0] * n[0]
        M[0, 1] += n[0] * n[1]
        M[1, 1] += n[1] * n[1]
        r[0] += n[0] * rho
        r[1] += n[1] * rho
    tr = M[0, 0] + M[1, 1]
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[0, 1]
    lmin = 0.5 * (tr - np.sqrt(max(tr * tr - 4.0 * det, 0.0)))
    if not lmin >= 0.05:
        return None
    return np.array(
        [(M[1, 1] * r[0] - M[0, 1] * r[1]) / det, (M[0, 0] * r[1] - M[0, 1] * r[0]) / det]
    )


def _longest_run(bins: np.ndarray, max_gap: int):
    occ = np.unique(bins)
    breaks = np.nonzero(np.diff(occ) - 1 > max_gap)[0]
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [occ.size - 1]])
    lengths = occ[ends] - occ[starts]
    j = int(np.argmax(lengths))  # first on ties
    return int(occ[starts[j]]), int(occ[ends[j]])


def arrow_features(
    diff: np.ndarray,
    *,
    threshold: int = 40,
    band: float = 3.0,
    min_votes: int = 30,
    min_length: float = 15.0,
    max_gap: int = 3,
    theta_bins: int = 180,
) -> dict:
    """Twin of ``camproj._core.arrow_features`` (see cpp/include/camproj/track.hpp)."""
    diff = np.asarray(diff)
    if diff.dtype != np.uint8 or diff.ndim != 2:
        raise TypeError("diff: expected an (H, W) uint8 array")
    H, W = diff.shape
    ys, xs = np.nonzero(diff >= threshold)
    x = xs.astype(np.float64)
    y = ys.astype(np.float64)
    N = x.size
    if N < 3 * min_votes:
        return _failed("too few pixels above the threshold")
    if N > 200000:
        return _failed("too many pixels above the threshold")

    T = theta_bins
    D = int(np.ceil(np.hypot(float(W), float(H))))
    R = 2 * D + 1
    th = np.arange(T) * np.pi / T
    ct, st = np.cos(th), np.sin(th)
    # x cos + y sin + 0.5 + D > 0: the truncation (as the C++ does it) is the floor
    rho_bin = (x[:, None] * ct[None, :] + y[:, None] * st[None, :] + 0.5 + D).astype(np.int64)
    cells = rho_bin + (np.arange(T) * R)[None, :]
    acc = np.bincount(cells.ravel(), minlength=T * R).astype(np.int64)
    alive = np.ones(N, bool)

    def remove(idx: np.ndarray) -> None:
        acc[:] -= np.bincount(cells[idx].ravel(), minlength=T * R)
        alive[idx] = False

    def in_band(n: np.ndarray, rho: float, b: float) -> np.ndarray:
        return np.nonzero(alive & (np.abs(n[0] * x + n[1] * y - rho) <= b))[0]

    segs = []
    for _ in range(9):
        if len(segs) >= 3:
            break
        flat = int(np.argmax(acc))
        if acc[flat] < min_votes:
            break
        k = flat // R
        n = np.array([ct[k], st[k]])
        rho = float(flat % R - D)
        idx = in_band(n, rho, band)
        c = np.zeros(2)
        d = np.array([-st[k], ct[k]])
        for _r in range(2):
            fit = _tls(x[idx], y[idx])
            if fit is None:
                break
            c, d, n, rho = fit
            idx = in_band(n, rho, band)
        if idx.size == 0:
            remove(in_band(np.array([ct[k], st[k]]), float(flat % R - D), 0.5))
            continue
        t = d[0] * (x[idx] - c[0]) + d[1] * (y[idx] - c[1])
        bins = np.floor(t - t.min()).astype(np.int64)
        s0, s1 = _longest_run(bins, max_gap)
        sel = (bins >= s0) & (bins <= s1)
        remove(idx[sel])
        if s1 - s0 + 1 < min_length:
            continue
        tr = t[sel]
        segs.append(((c, d, n, rho), c + tr.min() * d, c + tr.max() * d))
    if len(segs) < 3:
        return _failed(f"found {len(segs)} line segments, need 3")

    lines = [s[0] for s in segs]
    a = _intersect(lines)
    if a is None:
        return _failed("no intersection: the lines are near-parallel")
    for _, _, n, rho in lines:
        if abs(n @ a - rho) > 3.0 * band:
            return _failed("the three lines do not meet at one point")
    e = []
    for _, e0, e1 in segs:
        d0, d1 = np.hypot(*(e0 - a)), np.hypot(*(e1 - a))
        e.append(e0 if d0 > d1 else e1)
        if min(d0, d1) > 0.35 * max(d0, d1) + 2.0 * band:
            return _failed("the segments do not meet at their ends")
    e = np.array(e)

    # refinement: nearest segment [a, e_i] within band, away from the vertex
    ev = e - a
    lens = np.hypot(ev[:, 0], ev[:, 1])
    uv = ev / lens[:, None]
    phi_min = min(
        np.arccos(np.clip(uv[i] @ uv[j], -1.0, 1.0)) for i in range(3) for j in range(i + 1, 3)
    )
    if not phi_min > 1e-3:
        return _failed("two segments overlap")
    r_ex = min(band / np.sin(0.5 * phi_min), 0.4 * lens.min())
    px, py = x - a[0], y - a[1]
    l2 = ev[:, 0] * ev[:, 0] + ev[:, 1] * ev[:, 1]
    u = np.clip((px[:, None] * ev[None, :, 0] + py[:, None] * ev[None, :, 1]) / l2, 0.0, 1.0)
    ddx = px[:, None] - u * ev[None, :, 0]
    ddy = py[:, None] - u * ev[None, :, 1]
    dist = np.sqrt(ddx * ddx + ddy * ddy)
    # the C++ keeps the last segment among equal distances (<=): argmin of the reversed order
    best = 2 - np.argmin(dist[:, ::-1], axis=1)
    ok_px = (dist[np.arange(N), best] <= band) & (px * px + py * py >= r_ex * r_ex)
    assigned = [np.nonzero(ok_px & (best == s))[0] for s in range(3)]
    for s in range(3):
        fit = _tls(x[assigned[s]], y[assigned[s]])
        if fit is None:
            return _failed("a segment lost its pixels")
        lines[s] = fit
    a = _intersect(lines)
    if a is None:
        return _failed("no intersection: the lines are near-parallel")

    us, ends = [], []
    for s in range(3):
        _, d, n, rho = lines[s]
        us_ = d if d @ (e[s] - a) >= 0.0 else -d
        xi, yi = x[assigned[s]], y[assigned[s]]
        t = us_[0] * (xi - a[0]) + us_[1] * (yi - a[1])
        central = np.abs(n[0] * xi + n[1] * yi - rho) <= 1.0
        if not central.any():
            return _failed("a segment has no end")
        t_ext = t[central].max()
        if not t_ext > 0.0:
            return _failed("a segment has no end")
        count = int(np.count_nonzero((t >= 0.25 * t_ext) & (t <= 0.75 * t_ext)))
        w = count / (0.5 * t_ext)
        us.append(us_)
        ends.append(a + (t_ext - 0.5 * w) * us_)

    scores = []
    for s in range(3):
        bis = us[(s + 1) % 3] + us[(s + 2) % 3]
        nb = np.hypot(*bis)
        scores.append(us[s] @ bis / nb if nb > 0.0 else -1.0)
    shaft = int(np.argmax(scores))
    b = ends[shaft]
    h1, h2 = ends[(shaft + 1) % 3], ends[(shaft + 2) % 3]

    def cross(p: np.ndarray, q: np.ndarray) -> float:
        return p[0] * q[1] - p[1] * q[0]

    c1, c2 = cross(b - a, h1 - a), cross(b - a, h2 - a)
    if not c1 * c2 < 0.0:
        return _failed("the head segments lie on one side of the shaft")
    c, d = (h1, h2) if c1 < 0.0 else (h2, h1)
    return {
        "a": a,
        "b": b,
        "c": c,
        "d": d,
        "segments": np.array([[a, b], [a, c], [a, d]]),
        "ok": True,
        "reason": "",
    }


# ---------------------------------------------------------------------------------------
# KLT

_K5 = np.array([1, 4, 6, 4, 1], np.int64)


def pyr_down(img: np.ndarray) -> np.ndarray:
    """5x5 binomial pyrDown, BORDER_REFLECT_101, (sum + 128) >> 8 (OpenCV's cv::pyrDown)."""
    H, W = img.shape
    h2, w2 = (H + 1) // 2, (W + 1) // 2

    def reflect(i: np.ndarray, n: int) -> np.ndarray:
        if n == 1:
            return np.zeros_like(i)
        i = np.abs(i)
        return np.where(i >= n, 2 * (n - 1) - i, i)

    src = img.astype(np.int64)
    cols = reflect(2 * np.arange(w2)[:, None] + np.arange(-2, 3)[None, :], W)  # (w2, 5)
    rows = reflect(2 * np.arange(h2)[:, None] + np.arange(-2, 3)[None, :], H)
    hsum = (src[:, cols] * _K5).sum(axis=2)  # (H, w2)
    vsum = (hsum[rows] * _K5[None, :, None]).sum(axis=1)  # (h2, w2)
    return ((vsum + 128) >> 8).astype(np.uint8)


def pyramid(img: np.ndarray, levels: int) -> list:
    out = [img]
    for _ in range(levels):
        out.append(pyr_down(out[-1]))
    return out


def _sample(img: np.ndarray, x: float, y: float, half: int) -> np.ndarray:
    """Bilinear samples at (x + j, y + i), |i|, |j| <= half, clamped (replicated border)."""
    Hl, Wl = img.shape
    fx0, fy0 = np.floor(x), np.floor(y)
    ax, ay = x - fx0, y - fy0
    w00, w01 = (1.0 - ax) * (1.0 - ay), ax * (1.0 - ay)
    w10, w11 = (1.0 - ax) * ay, ax * ay
    off = np.arange(-half, half + 1)
    xs0 = np.clip(int(fx0) + off, 0, Wl - 1)
    xs1 = np.clip(int(fx0) + off + 1, 0, Wl - 1)
    ys0 = np.clip(int(fy0) + off, 0, Hl - 1)
    ys1 = np.clip(int(fy0) + off + 1, 0, Hl - 1)
    f = img.astype(np.float64)
    r0, r1 = f[ys0], f[ys1]
    return w00 * r0[:, xs0] + w01 * r0[:, xs1] + w10 * r1[:, xs0] + w11 * r1[:, xs1]


def _outside(x: float, y: float, W: int, H: int) -> bool:
    return not (x >= 0.0 and y >= 0.0 and x <= W - 1.0 and y <= H - 1.0)


def klt_track(
    prev: np.ndarray,
    next: np.ndarray,  # noqa: A002  (the C++ keyword)
    points: np.ndarray,
    *,
    window: int = 21,
    levels: int = 3,
    iterations: int = 20,
    epsilon: float = 0.01,
    min_eigen: float = 1e-2,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Twin of ``camproj._core.klt_track`` (see cpp/include/camproj/track.hpp)."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    pp, pn = pyramid(np.asarray(prev), levels), pyramid(np.asarray(next), levels)
    h, nw = window // 2, window
    area = float(nw * nw)
    out = pts.copy()
    status = np.zeros(len(pts), bool)
    error = np.full(len(pts), np.nan)
    # farther out, a point is lost at the top level anyway (its window reads only border)
    reach = 2.0**levels * (max(np.shape(prev)[:2]) + window + 4)
    for q, (px, py) in enumerate(pts):
        if not (np.isfinite(px) and np.isfinite(py)):
            continue
        if not (abs(px) <= reach and abs(py) <= reach):
            continue
        gx = gy = 0.0
        for level in range(levels, -1, -1):
            ip, im = pp[level], pn[level]
            Hl, Wl = ip.shape
            s = 2.0**-level
            Px, Py = px * s, py * s
            E = _sample(ip, Px, Py, h + 1)
            A = E[1:-1, 1:-1]
            Ix = 0.5 * (E[1:-1, 2:] - E[1:-1, :-2])
            Iy = 0.5 * (E[2:, 1:-1] - E[:-2, 1:-1])
            gxx, gxy, gyy = np.sum(Ix * Ix), np.sum(Ix * Iy), np.sum(Iy * Iy)
            tr, det = gxx + gyy, gxx * gyy - gxy * gxy
            lmin = 0.5 * (tr - np.sqrt(max(tr * tr - 4.0 * det, 0.0)))

            vx = vy = 0.0
            lost = False
            if not (lmin / area >= min_eigen) or not det > 0.0:
                lost = True
            else:
                for _ in range(iterations):
                    qx, qy = Px + gx + vx, Py + gy + vy
                    if _outside(qx, qy, Wl, Hl):
                        lost = True
                        break
                    dk = A - _sample(im, qx, qy, h)
                    bx, by = np.sum(dk * Ix), np.sum(dk * Iy)
                    ex, ey = (gyy * bx - gxy * by) / det, (gxx * by - gxy * bx) / det
                    vx += ex
                    vy += ey
                    if ex * ex + ey * ey < epsilon * epsilon:
                        break
                if not lost and _outside(Px + gx + vx, Py + gy + vy, Wl, Hl):
                    lost = True
            if lost or level == 0:
                out[q] = ((Px + gx + vx) / s, (Py + gy + vy) / s)
                if not lost:
                    B = _sample(im, Px + gx + vx, Py + gy + vy, h)
                    error[q] = np.sum(np.abs(A - B)) / area
                    status[q] = True
                break
            gx, gy = 2.0 * (gx + vx), 2.0 * (gy + vy)
    return out, status, error
