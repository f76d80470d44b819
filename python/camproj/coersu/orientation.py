"""COERSU's pose detection: the principal axis of a segmented object and its yaw on the
table (seed 002, Sec. 3.6, Eq. 7).

The slope of the principal axis in the image comes from the central moments (Eqs. 4-5):

    theta = 1/2 atan2(2 mu11, mu20 - mu02)                              (Eq. 7)

(x right, y down; the seed writes tan^-1 of the ratio, atan2 keeps the quadrant). The
image is a perspective view, so an image angle is not a table angle: two points along
the axis, the centroid c and c + L (cos theta, sin theta), are mapped onto the plane of
the object's centroid by the coarse image-to-table mapping
(:meth:`camproj.coersu.geometry.CoarseCamera.map_pixels`), and the yaw is the
direction between them, folded to (-90, 90] degrees (an axis, not a vector). The
fingers are set parallel to the principal axis, closing along the minimal axis (the
perpendicular): the closing direction's yaw is the axis yaw + 90 degrees.

References
----------
Seed 002, Sec. 3.6, Eq. 7; Schilling, *Fundamentals of Robotics*, 1990 (moments).
"""

from __future__ import annotations

import numpy as np

from camproj.coersu.geometry import CoarseCamera


def fold_axis_deg(a_deg: float) -> float:
    """An axis direction folded to (-90, 90] degrees."""
    a = (a_deg + 90.0) % 180.0 - 90.0
    return 90.0 if a == -90.0 else a


def principal_axis(moments_row: np.ndarray) -> tuple[np.ndarray, float]:
    """(centroid (x, y) px, theta rad) from one row of ``_core.coersu_region_moments``."""
    m = np.asarray(moments_row, float)
    c = np.array([m[1] / m[0], m[2] / m[0]])
    return c, 0.5 * float(np.arctan2(2.0 * m[4], m[3] - m[5]))


def table_yaw_deg(
    cam: CoarseCamera,
    centroid_px: np.ndarray,
    theta_rad: float,
    h_m: float,
    length_px: float = 20.0,
) -> float:
    """Yaw (degrees, (-90, 90]) on the plane z = h_m of the image axis through
    ``centroid_px`` at slope ``theta_rad``, by mapping two points along it."""
    c = np.asarray(centroid_px, float)
    d = length_px * np.array([np.cos(theta_rad), np.sin(theta_rad)])
    a, b = cam.map_pixels(np.array([c - d, c + d]), h_m)
    return fold_axis_deg(float(np.degrees(np.arctan2(b[1] - a[1], b[0] - a[0]))))


def finger_yaw_deg(axis_yaw_deg: float) -> float:
    """Yaw of the fingers' closing direction: across the principal axis."""
    return fold_axis_deg(axis_yaw_deg + 90.0)
