"""Numpy twin of ``camproj._core.recentre_on_dots`` (cpp/include/camproj/dots.hpp).

The servo's re-centring of its tracked points on the projected dots (seed Sec. 4.3 and
5.3; :func:`camproj.servo.dots.recentre_on_dots`): each point moved to the intensity
centroid of its dot, the window's background the median of its border. This is the numpy
code the servo ran before the C++ kernel (issue #18): one :func:`dot_centroid` per point
(defined here, below the servo's layer, which imports it). On a uint8 image every weight is a
multiple of 1/4 and every sum is exact in double, so the C++ kernel's result equals this
one bit for bit (tests/test_dots.py).
"""

from __future__ import annotations

import math

import numpy as np

from camproj.reference._checks import require as _require


def dot_centroid(
    img: np.ndarray, x: float, y: float, r: int, background: float | None = 0.0,
    min_peak: float = 0.0,
) -> np.ndarray | None:  # fmt: skip
    """The intensity centroid of the dot in the (2r+1)² window of ``img`` about (x, y):
    the part standing above half way from the background to the peak (the dot, not its
    halo). ``background``: a level (0 for a difference image), or None for the median of
    the window's border (the table around a dot). None where the window leaves the image,
    holds no light, or its peak is less than ``min_peak`` above the background."""
    x0, y0 = int(round(x)) - r, int(round(y)) - r
    x1, y1 = x0 + 2 * r + 1, y0 + 2 * r + 1
    H, W = img.shape
    if x0 < 0 or y0 < 0 or x1 > W or y1 > H:
        return None
    win = img[y0:y1, x0:x1].astype(np.float64)
    if background is None:
        border = np.concatenate([win[0], win[-1], win[1:-1, 0], win[1:-1, -1]])
        background = float(np.median(border))
    if float(win.max()) - background < min_peak:
        return None
    w = np.clip(win - 0.5 * (win.max() + background), 0.0, None)
    m = float(w.sum())
    if m <= 0:
        return None
    ys, xs = np.mgrid[y0:y1, x0:x1]
    return np.array([(xs * w).sum() / m, (ys * w).sum() / m])


def recentre_on_dots(
    img: np.ndarray, px: np.ndarray, radius_px: np.ndarray, *, min_peak: float = 0.0
) -> np.ndarray:
    """See ``camproj._core.recentre_on_dots`` and dots.hpp."""
    img = _require(img, "img", np.uint8, 2)
    px = _require(px, "px", np.float64, (-1, 2))
    r = _require(radius_px, "radius_px", np.int32, (len(px),))
    if not math.isfinite(min_peak):
        raise ValueError("min_peak: must be finite")
    if np.any(r < 0):
        raise ValueError("radius_px: must be >= 0")
    out = px.copy()
    for i, ((x, y), ri) in enumerate(zip(px, r)):
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        c = dot_centroid(img, x, y, int(ri), background=None, min_peak=min_peak)
        if c is not None:
            out[i] = c
    return out
