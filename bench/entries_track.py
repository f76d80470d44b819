"""Bench entries of the track family (cpp/include/camproj/track.hpp), seed §4.3 and §5.3.

arrow_features_640x480: one synthetic arrow difference image of tests/test_track.py's kind
(perspective, noise, clutter), the peer a cv2.HoughLinesP-based extraction (threshold,
HoughLinesP, the three longest segments, their least-squares vertex; no subpixel ends).
klt_4_points_640x480: four points on a smooth random texture moved by (7.3, -4.2) px; the
pyramids are built inside every call (C++, twin and cv2.calcOpticalFlowPyrLK alike).
C++ builds its pyramid levels itself, lazily by row bands (cpp/src/track.cpp); the OpenCV
thread count is set to one as in entries_cloud (for the peer and the other kernels).
"""

from __future__ import annotations

import numpy as np
from entries_cloud import _one_opencv_thread
from harness import Case, cv2, entry

from camproj import _core
from camproj.feedback.design import arrow_segments
from camproj.reference import track as ref

H, W = 480, 640


def _arrow_diff() -> np.ndarray:
    rng = np.random.default_rng(0)
    L = 0.08
    segs_w = arrow_segments(L, 0.0) - np.array([L / 2, 0.0])
    a = 0.7
    Hm = np.array(
        [
            [2000 * np.cos(a), -2000 * np.sin(a), 330.0],
            [2000 * np.sin(a), 2000 * np.cos(a), 230.0],
            [0.8, -0.6, 1.0],
        ]
    )
    p = segs_w.reshape(-1, 2)
    q = np.column_stack([p[:, 1], p[:, 0], np.ones(len(p))]) @ Hm.T
    segs = (q[:, :2] / q[:, 2:]).reshape(3, 2, 2)
    art = np.zeros((H, W), np.uint8)
    _core.draw_segments(art, np.ascontiguousarray(segs), np.full(3, 4.0))
    yy, xx = np.mgrid[0:H, 0:W]
    diff = 0.8 * art + np.abs(rng.normal(0, 4, (H, W))) + 12 * (1 + np.sin(xx / 5.0 + yy / 9.0))
    for _ in range(8):
        cx, cy, r = rng.uniform(0, W), rng.uniform(0, H), rng.uniform(1.5, 3.5)
        diff[(xx - cx) ** 2 + (yy - cy) ** 2 <= r * r] = 200
    return np.clip(np.rint(diff), 0, 255).astype(np.uint8)


def _hough_peer(diff: np.ndarray):
    """The peer: threshold, cv2.HoughLinesP, the three longest segments, LS vertex."""
    mask = (diff >= 40).astype(np.uint8) * 255
    lines = cv2.HoughLinesP(mask, 1, np.pi / 180, 30, minLineLength=15, maxLineGap=3)
    if lines is None or len(lines) < 3:
        return None
    seg = np.asarray(lines, np.float64).reshape(-1, 4)
    seg = seg[np.argsort(-np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]))[:3]]
    d = seg[:, 2:] - seg[:, :2]
    n = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(d[:, 0], d[:, 1])[:, None]
    rho = np.sum(n * seg[:, :2], axis=1)
    return np.linalg.lstsq(n, rho, rcond=None)[0]


@entry("arrow_features_640x480")
def _arrow_features() -> Case:
    """arrow_features on one 640x480 difference image (one arrow, noise, clutter)."""
    note = _one_opencv_thread()
    diff = _arrow_diff()
    return Case(
        cpp=lambda: _core.arrow_features(diff),
        reference=lambda: ref.arrow_features(diff),
        peer=(lambda: _hough_peer(diff)) if cv2 is not None else None,
        note=note + "; peer: cv2.HoughLinesP, 3 longest, LS vertex",
        input_bytes=diff.nbytes,
    )


@entry("klt_4_points_640x480")
def _klt_4_points() -> Case:
    """klt_track of 4 points, window 21, levels 3, pyramids built in the call."""
    note = _one_opencv_thread()
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    k = 40
    fx, fy = rng.uniform(-0.25, 0.25, (2, k))
    ph = rng.uniform(0, 2 * np.pi, k)
    amp = rng.uniform(5, 15, k)

    def f(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        v = 128 + sum(amp[i] * np.sin(fx[i] * x + fy[i] * y + ph[i]) for i in range(k))
        return np.clip(np.rint(v * 0.6 + 51), 0, 255).astype(np.uint8)

    prev, nxt = f(xx, yy), f(xx - 7.3, yy + 4.2)
    pts = np.array([[200.0, 150.0], [420.0, 180.0], [260.0, 330.0], [450.0, 360.0]])
    p32 = pts.astype(np.float32).reshape(-1, 1, 2)
    crit = (
        (3, 20, 0.01)
        if cv2 is None
        else (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 0.01)
    )

    def peer():
        return cv2.calcOpticalFlowPyrLK(
            prev, nxt, p32, None, winSize=(21, 21), maxLevel=3, criteria=crit
        )

    return Case(
        cpp=lambda: _core.klt_track(prev, nxt, pts),
        reference=lambda: ref.klt_track(prev, nxt, pts),
        peer=peer if cv2 is not None else None,
        note=note + "; peer: cv2.calcOpticalFlowPyrLK",
        input_bytes=prev.nbytes + nxt.nbytes,
    )
