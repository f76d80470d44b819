"""The four projected dots the servo tracks (seed Sec. 4.3, 5.3): drawn, found, kept on."""

from __future__ import annotations

import cv2
import numpy as np

from camproj import _core
from camproj.calib.calibration import Calibration
from camproj.reference.dots import dot_centroid
from camproj.rig.protocols import Rig
from camproj.servo.params import DEFAULT, GraspParams


def dots_bitmap(
    points_w: np.ndarray, cal: Calibration, radius_m: float = DEFAULT.dots.radius_m
) -> np.ndarray:
    """The projector bitmap of the four vertices as dots (Sec. 5.3): each the projector
    image of a circle of ``radius_m`` on the table, so the dots are round where they
    land — a disc in the projector lands as an ellipse stretched along the rays at
    grazing incidence, whose bright part sits off its centre."""
    n = cal.plane_w[:3] / np.linalg.norm(cal.plane_w[:3])
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    a = np.linspace(0.0, 2 * np.pi, 32, endpoint=False)
    ring = radius_m * (np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2)
    bitmap = np.zeros((cal.projector.height, cal.projector.width), np.uint8)
    for X in np.asarray(points_w, dtype=float):
        px = cal.project_to_projector(X + ring)
        poly = np.round(px * 16).astype(np.int32)  # 4 fractional bits
        cv2.fillPoly(bitmap, [poly], 255, lineType=cv2.LINE_AA, shift=4)
    return bitmap


def grey(rgb: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))


def _snap(diff: np.ndarray, px: np.ndarray, radius_px: int, iterations: int) -> np.ndarray:
    out = np.array(px, dtype=float)
    for _ in range(iterations):
        for i, (x, y) in enumerate(out):
            c = dot_centroid(diff, x, y, radius_px)
            if c is not None:
                out[i] = c
    return out


def snap_to_dots(lit: np.ndarray, dark: np.ndarray, px: np.ndarray, radius_px: int = 9,
                 iterations: int = 3) -> np.ndarray:  # fmt: skip
    """Each point moved to the intensity centroid of the projected dot around it (the
    difference of the view with the dots and the blanked view, Sec. 4.3's differencing):
    Hough's vertices sit up to half a stroke off the dot centres, and KLT keeps an offset
    it starts with."""
    return _snap(cv2.subtract(lit, dark).astype(np.float32), px, radius_px, iterations)


def dots_fully_lit(
    rig: Rig, cal: Calibration, points_w: np.ndarray, params: GraspParams = DEFAULT
) -> bool:
    """Whether the Kinect sees each of the four dots fully lit: the light of each (lit
    minus blanked, in a window about its centroid near the designed point's image,
    :func:`snap_to_dots`) at least ``params.dots.lit_fraction`` of the brightest one's. A dot
    mostly in an object's shadow (from the projector) or hidden shows less: its centroid
    is not the vertex. (The Kinect's own estimate of where a dot lands, its pixels met
    with the table, is less accurate than the design: 0.55 mm mean, outliers of 3 mm,
    against 0.35 mm over scenes 7000–7009; the design is used.)"""
    kinect = rig.kinect
    rig.projector.blank()
    dark = grey(kinect.capture().rgb)
    rig.projector.show(dots_bitmap(points_w, cal, params.dots.radius_m))
    lit = grey(kinect.capture().rgb)
    rvec, _ = cv2.Rodrigues(np.eye(3))
    uv0, _ = cv2.projectPoints(points_w, rvec, np.zeros(3), cal.kinect.K, cal.kinect_dist)
    uv0 = uv0.reshape(-1, 2)
    r = params.dots.kinect_window_px
    diff = cv2.subtract(lit, dark).astype(np.float32)
    uv = _snap(diff, uv0, r, 3)
    ij = np.round(uv).astype(int)
    mass = np.array(
        [diff[max(0, v - r) : v + r + 1, max(0, u - r) : u + r + 1].sum() for u, v in ij]
    )
    seen = np.linalg.norm(uv - uv0, axis=1) < r
    return bool(np.all(seen) and mass.min() >= params.dots.lit_fraction * mass.max())


def recentre_on_dots(
    img: np.ndarray, px: np.ndarray, radius_px: np.ndarray, params: GraspParams = DEFAULT,
    kernel: object = None,
) -> np.ndarray:  # fmt: skip
    """Each tracked point moved to the intensity centroid of its dot in ``img`` alone (the
    window's background the median of its border, :func:`dot_centroid`). KLT runs frame
    to frame, so its small errors add up over a servo run (about 1 px in 100 steps while
    the dots grow); this keeps the points on the dots. A window without a clear dot (its
    peak less than half the arrow's Hough threshold above the background) leaves its
    point as KLT put it.

    ``img``: the grey uint8 view. ``kernel``: ``camproj._core.recentre_on_dots`` (default;
    cpp/include/camproj/dots.hpp) or its numpy twin
    ``camproj.reference.dots.recentre_on_dots`` (one :func:`dot_centroid` per point, the
    code this function ran before issue #18); they agree bit for bit."""
    kernel = kernel or _core.recentre_on_dots
    r = np.asarray(radius_px, dtype=int).astype(np.int32)
    pts = np.ascontiguousarray(px, dtype=np.float64)
    return kernel(img, pts, r, min_peak=params.arrow.hough_threshold / 2)


def find_dots(
    lit: np.ndarray, dark: np.ndarray, px_guess: np.ndarray, params: GraspParams = DEFAULT
) -> np.ndarray:
    """The four projected dots near the Hough estimates of a, b, c, d: the blobs of the
    lit-minus-blanked view (connected components), each estimate moved to the nearest
    unclaimed blob within ``params.dots.search_px``, then refined to its intensity centroid
    (:func:`snap_to_dots`). A vertex Hough placed off its dot (an end of a stroke fading
    with the projector's fall-off) gets its own dot back."""
    diff = cv2.subtract(lit, dark)
    thr = max(params.arrow.hough_threshold // 2, int(0.3 * diff.max()))
    n, _, stats, cents = cv2.connectedComponentsWithStats((diff >= thr).astype(np.uint8))
    blobs = [cents[i] for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= 3]
    out = np.array(px_guess, dtype=float)
    if blobs:
        B = np.array(blobs)
        d = np.linalg.norm(out[:, None, :] - B[None], axis=2)
        taken: set[int] = set()
        for i in np.argsort(d.min(axis=1)):  # the surest first
            for j in np.argsort(d[i]):
                if d[i, j] > params.dots.search_px:
                    break
                if j not in taken:
                    taken.add(int(j))
                    out[i] = B[j]
                    break
    return snap_to_dots(lit, dark, out)
