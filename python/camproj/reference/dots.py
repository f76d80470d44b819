"""Numpy twin of ``camproj._core.recentre_on_dots`` (cpp/include/camproj/dots.hpp).

The servo's re-centring of its tracked points on the projected dots (seed Sec. 4.3 and
5.3; :func:`camproj.servo.dots.recentre_on_dots`): each point moved to the intensity
centroid of its dot, the window's background the median of its border. This is the numpy
code the servo ran before the C++ kernel (issue #18): one
:func:`camproj.servo.dots.dot_centroid` per point. On a uint8 image every weight is a
multiple of 1/4 and every sum is exact in double, so the C++ kernel's result equals this
one bit for bit (tests/test_dots.py).
"""

from __future__ import annotations

import math

import numpy as np

from camproj.reference._checks import require as _require


def recentre_on_dots(
    img: np.ndarray, px: np.ndarray, radius_px: np.ndarray, *, min_peak: float = 0.0
) -> np.ndarray:
    """See ``camproj._core.recentre_on_dots`` and dots.hpp."""
    from camproj.servo.dots import dot_centroid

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
