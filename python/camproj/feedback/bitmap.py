"""From designed patterns to the projector's bitmap (seed Sec. 3.4, M_pi and m_pi).

Each vertex, designed in F_π and lifted into the Kinect frame, is carried into the
projector by the calibrated ``[R_p T_p]`` (``Calibration.T_p_w``) and projected with the
projector's calibrated intrinsics. The stroke, given in millimetres on the table, is
converted per segment to projector pixels from the local scale at its endpoints. The
kernels are C++ (``camproj._core.project_to_projector``, ``draw_segments``) with numpy
twins in :mod:`camproj.reference.raster`.
"""

from __future__ import annotations

import cv2
import numpy as np

from camproj._core import draw_segments, project_to_projector
from camproj.calib.calibration import Calibration
from camproj.feedback.design import DesignLimits, PatternSpec, TableCoords
from camproj.frames import inv_T


def segments_px(spec: PatternSpec, cal: Calibration) -> tuple[np.ndarray, np.ndarray]:
    """Projector-pixel segments (M, 2, 2) and stroke widths (M,) of one pattern."""
    segs = np.ascontiguousarray(spec.segments_w.reshape(-1, 3), dtype=np.float64)
    K = cal.projector.K
    px = project_to_projector(segs, cal.T_p_w, K).reshape(-1, 2, 2)
    # local scale: a stroke-long step across each segment on the table, in pixels
    d = spec.segments_w[:, 1] - spec.segments_w[:, 0]
    n = cal.plane_w[:3]
    across = np.cross(n, d)
    across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-12)
    mids = 0.5 * (spec.segments_w[:, 0] + spec.segments_w[:, 1])
    ends = np.concatenate([mids, mids + spec.stroke_m * across])
    q = project_to_projector(np.ascontiguousarray(ends), cal.T_p_w, K)
    widths = np.linalg.norm(q[len(mids) :] - q[: len(mids)], axis=1)
    return px, widths


def render_bitmap(patterns: list[PatternSpec], cal: Calibration) -> tuple[np.ndarray, dict]:
    """The projector image (black, white anti-aliased strokes) and each shown pattern's
    projector-pixel segments, by number."""
    bitmap = np.zeros((cal.projector.height, cal.projector.width), np.uint8)
    per = {}
    all_px, all_w = [], []
    for spec in patterns:
        if not spec.shown:
            continue
        px, widths = segments_px(spec, cal)
        per[spec.number] = px
        all_px.append(px)
        all_w.append(widths)
    if all_px:
        draw_segments(bitmap, np.ascontiguousarray(np.concatenate(all_px)), np.concatenate(all_w))
    return bitmap, per


def design_limits(cal: Calibration, depth_m: np.ndarray, margin_px: int = 12) -> DesignLimits:
    """Where patterns may go: the table seen in the depth map (points within 1 cm of π),
    inside the projector's frustum less ``margin_px`` (a convex polygon in the
    calibration's table frame), and where they may not: every depth point standing on the
    table, whether or not it was detected as an object."""
    plane = TableCoords(inv_T(cal.T_w_table))
    K = cal.kinect.K
    z = depth_m[::4, ::4]
    v, u = np.mgrid[0 : depth_m.shape[0] : 4, 0 : depth_m.shape[1] : 4]
    ok = z > 0
    X = np.column_stack(
        [(u[ok] - K[0, 2]) / K[0, 0] * z[ok], (v[ok] - K[1, 2]) / K[1, 1] * z[ok], z[ok]]
    )
    h = X @ cal.plane_w[:3] + cal.plane_w[3]
    table = plane.to_2d(X[np.abs(h) < 0.01]).astype(np.float32)
    # what stands on the table (1.5 cm up to 35 cm), detected or not, dropped onto it
    occupied = plane.to_2d(X[(h > 0.015) & (h < 0.35)])
    if len(table) < 3:
        return DesignLimits(np.zeros((0, 2)))
    table_hull = cv2.convexHull(table).reshape(-1, 2)
    # the projector's frustum on the plane: its bitmap corners, less a margin, projected out
    P = cal.projector
    m, u1, v1 = margin_px, P.width - 1 - margin_px, P.height - 1 - margin_px
    corners = np.array([[m, m], [u1, m], [u1, v1], [m, v1]], dtype=float)
    rays_p = np.column_stack(
        [(corners[:, 0] - P.cx) / P.fx, (corners[:, 1] - P.cy) / P.fy, np.ones(4)]
    )
    T_w_p = inv_T(cal.T_p_w)
    o = T_w_p[:3, 3]
    dirs = rays_p @ T_w_p[:3, :3].T
    n, d = cal.plane_w[:3], cal.plane_w[3]
    t = -(o @ n + d) / (dirs @ n)
    frustum = plane.to_2d(o + t[:, None] * dirs).astype(np.float32)
    frustum = cv2.convexHull(frustum).reshape(-1, 2)
    area, inter = cv2.intersectConvexConvex(table_hull, frustum)
    if area <= 0 or inter is None:
        return DesignLimits(np.zeros((0, 2)))
    poly = cv2.convexHull(inter.reshape(-1, 2).astype(np.float32)).reshape(-1, 2)
    return DesignLimits(poly.astype(np.float64), occupied)
