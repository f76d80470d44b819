"""The footprint rectangle that p_π and w are read from (detect.py, "facing from the
footprint").

The minimum-area rectangle (``cv2.minAreaRect``, rotating calipers: Toussaint, "Solving
geometric problems with the rotating calipers", MELECON 1983) is exact for a box, but for
a footprint with rounded ends it is ill-posed: a mug's body with its handle is a teardrop
whose minimum-area and minimum-width rectangles lie flush with either tangent from the
handle to the body, 20–30° off the mug's axis, and a lying cylinder's stadium has a flat
range of near-minimal widths. The orientation taken here is the middle of the range of
directions in which the footprint's width is within ``WIDTH_TOL`` of its minimum (a circular
mean with period 90°): a box's sharp minimum is kept, a rounded footprint gets its axis of
symmetry.
"""

from __future__ import annotations

import numpy as np

WIDTH_TOL = 0.06  # directions whose width is within 6 % of the minimum
STEP_DEG = 0.5


def footprint_rectangle(
    uv: np.ndarray,
) -> tuple[tuple[float, float], tuple[float, float], float]:
    """The bounding rectangle of the (K, 2) points ``uv`` in the robust minimum-width
    orientation, as ``cv2.minAreaRect`` returns one: centre, (side along the angle, the
    other side), angle in degrees."""
    uv = np.asarray(uv, dtype=np.float64)
    th = np.radians(np.arange(0.0, 90.0, STEP_DEG))
    c, s = np.cos(th), np.sin(th)
    a = uv[:, 0:1] * c + uv[:, 1:2] * s  # (K, T): along each direction
    b = -uv[:, 0:1] * s + uv[:, 1:2] * c  # and across it
    wa, wb = np.ptp(a, axis=0), np.ptp(b, axis=0)
    width = np.minimum(wa, wb)
    near = width <= width.min() * (1.0 + WIDTH_TOL)
    z = np.exp(4j * th[near]).mean()
    t = (np.angle(z) / 4.0) % (np.pi / 2)
    ct, st = np.cos(t), np.sin(t)
    pa = uv[:, 0] * ct + uv[:, 1] * st
    pb = -uv[:, 0] * st + uv[:, 1] * ct
    ma, mb = (pa.max() + pa.min()) / 2, (pb.max() + pb.min()) / 2
    centre = (float(ma * ct - mb * st), float(ma * st + mb * ct))
    return centre, (float(np.ptp(pa)), float(np.ptp(pb))), float(np.degrees(t))
