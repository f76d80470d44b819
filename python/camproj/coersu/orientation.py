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

A curved object (our extension, issue 15's fifth pass). Under perspective the image
moments of a region are not the image of its moments on the table: the mapping
stretches the image differently along and across the view direction. For a straight
object, symmetric about its axis, that does not matter (its image axis is the image of
its table axis). For a curved one (the banana: an arc whose 3.5 cm bow is part of its
second moments) it turned the Eq. 7 axis by up to 3 degrees on the tuning views, while
the moments of the whole silhouette mapped onto the table would count the tall objects'
sides seen obliquely (the cucumber's and eggplant's yaw error trebled). So the axis is
taken from the region's centre line (:func:`centre_line`: the centroid of each
one-pixel cross-section across the image axis) mapped onto the plane of the centroid:
Eq. 7 on those points' central moments, weighted by their cross-sections' area on the
plane. A straight object's centre line is its image axis, so its yaw is the same; the
tube's thickness, which the image draws alike in every direction, is left out.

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


def mask_axis(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float, float] | None:
    """(xs, ys, cx, cy, theta): a region's pixels, their centroid and the slope of its
    Eq. 7 axis (radians, from its central second moments); None for an empty mask.

    References
    ----------
    Seed 002, Sec. 3.6, Eq. 7.
    """
    ys, xs = np.nonzero(np.asarray(mask))
    if xs.size == 0:
        return None
    cx, cy = float(xs.mean()), float(ys.mean())
    x, y = xs - cx, ys - cy
    th = 0.5 * float(np.arctan2(2.0 * (x * y).mean(), (x * x).mean() - (y * y).mean()))
    return xs, ys, cx, cy, th


def centre_line(mask: np.ndarray) -> np.ndarray:
    """(N, 3) rows (x px, y px, pixels) of a region's centre line: its pixels binned by
    their position along the Eq. 7 axis (one-pixel bins), each bin's centroid and count.

    References
    ----------
    Seed 002, Sec. 3.6, Eq. 7 (the axis); the centre line is our extension (issue 15).
    """
    axis = mask_axis(mask)
    if axis is None:
        return np.zeros((0, 3))
    xs, ys, cx, cy, th = axis
    along = (xs - cx) * np.cos(th) + (ys - cy) * np.sin(th)
    k = np.floor(along - along.min()).astype(int)
    n = np.bincount(k).astype(float)
    keep = n > 0
    cx = np.bincount(k, xs)[keep] / n[keep]
    cy = np.bincount(k, ys)[keep] / n[keep]
    return np.stack([cx, cy, n[keep]], axis=1)


def table_yaw_deg(
    cam: CoarseCamera,
    centroid_px: np.ndarray,
    theta_rad: float,
    h_m: float,
    length_px: float = 20.0,
    centre_line_px: np.ndarray | None = None,
) -> float:
    """Yaw (degrees, (-90, 90]) on the plane z = h_m of the image axis through
    ``centroid_px`` at slope ``theta_rad``, by mapping two points along it; given the
    region's :func:`centre_line` (at least 3 points), the axis of that line mapped onto
    the plane instead: Eq. 7 on its central moments there, each point weighted by its
    cross-section's area on the plane (its pixels times the mapping's area per pixel,
    so that the end nearer the camera, drawn larger, does not weigh more)."""
    if centre_line_px is not None and len(centre_line_px) >= 3:
        cl = np.asarray(centre_line_px, float)
        uv = cl[:, :2]
        P = cam.map_pixels(uv, h_m)[:, :2]
        du = cam.map_pixels(uv + [1.0, 0.0], h_m)[:, :2] - P
        dv = cam.map_pixels(uv + [0.0, 1.0], h_m)[:, :2] - P
        w = cl[:, 2] * np.abs(du[:, 0] * dv[:, 1] - du[:, 1] * dv[:, 0])  # area on the plane
        d = P - (w[:, None] * P).sum(axis=0) / w.sum()
        mu20, mu02 = (w * d[:, 0] ** 2).sum(), (w * d[:, 1] ** 2).sum()
        mu11 = (w * d[:, 0] * d[:, 1]).sum()
        return fold_axis_deg(float(np.degrees(0.5 * np.arctan2(2.0 * mu11, mu20 - mu02))))
    c = np.asarray(centroid_px, float)
    d = length_px * np.array([np.cos(theta_rad), np.sin(theta_rad)])
    a, b = cam.map_pixels(np.array([c - d, c + d]), h_m)
    return fold_axis_deg(float(np.degrees(np.arctan2(b[1] - a[1], b[0] - a[0]))))


def finger_yaw_deg(axis_yaw_deg: float) -> float:
    """Yaw of the fingers' closing direction: across the principal axis."""
    return fold_axis_deg(axis_yaw_deg + 90.0)
