"""The grasp arrow (seed Sec. 3.4, 4.1, 4.3): fitted to the goal view, found in the wrist view."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import cv2
import numpy as np

from camproj import _core
from camproj.calib.calibration import Calibration
from camproj.feedback.design import (
    DesignLimits,
    PatternSpec,
    TableCoords,
    arrow_segments,
    design,
    finalise,
)
from camproj.frames import inv_T
from camproj.perception.detect import DetectedObject
from camproj.rig.protocols import Rig
from camproj.servo.dots import grey
from camproj.servo.failures import GraspFailure
from camproj.servo.goal import GraspGoal, camera_side_direction, goal_image
from camproj.servo.params import DEFAULT, GraspParams
from camproj.servo.pose import pnp_above_table


def arrow_for_grasp(
    obj: DetectedObject, goal: GraspGoal, cal: Calibration, limits: DesignLimits | None = None,
    length_m: float = DEFAULT.arrow.min_length_m, params: GraspParams = DEFAULT,
) -> PatternSpec:  # fmt: skip
    """The arrow of Sec. 3.4 pointing at the object from the side the wrist camera looks
    at at the goal pose (so it stays in view during the approach, Sec. 4.1), at least
    ``length_m`` long; with ``limits`` it goes through the patterns' conflict
    resolution, clear of every other object and on the table."""
    n = cal.plane_w[:3] / np.linalg.norm(cal.plane_w[:3])
    u = camera_side_direction(goal, cal.plane_w)
    ext = np.array(obj.extent_m, dtype=float)
    ext[0] = length_m
    aimed = replace(obj, w_w=u, w_prime_w=np.cross(n, u), extent_m=ext)
    if limits is not None:
        plane = TableCoords(inv_T(cal.T_w_table))
        (spec,) = design([aimed], plane, limits, force_kind="arrow", head_deg=params.arrow.head_deg)
        return replace(spec, stroke_m=params.arrow.stroke_m)
    reach = 0.5 * float(max(obj.extent_m[0], obj.extent_m[1]))
    segs = arrow_segments(length_m, reach + params.arrow.clearance_m, params.arrow.head_deg)
    return finalise(
        PatternSpec(1, "arrow", segs, params.arrow.stroke_m, obj.p_pi_w, u, np.cross(n, u))
    )


def arrow_vertices(spec: PatternSpec) -> np.ndarray:
    """a, b, c, d (Sec. 4.3) of an arrow pattern, in the Kinect frame."""
    segs = spec.segments_w
    return np.array([segs[0][0], segs[0][1], segs[1][1], segs[2][1]])


def fitted_arrows(
    obj: DetectedObject, goal: GraspGoal, T_w_cgoal: np.ndarray, cal: Calibration, K: np.ndarray,
    size_px: tuple, limits: DesignLimits | None = None, params: GraspParams = DEFAULT,
) -> tuple[list[PatternSpec], str]:  # fmt: skip
    """The grasp arrows (``params.arrow.lengths_m``, longest first) that are shown and whose four
    vertices lie inside the goal image with ``params.arrow.goal_margin_px`` to spare (Sec. 4.1: the
    pattern is made so the wrist camera sees it at the goal; a wide target makes the pose
    from four points well conditioned); and why none, if none."""
    W, H = size_px
    why, out = "no arrow length fits", []
    for L in params.arrow.lengths_m:
        spec = arrow_for_grasp(obj, goal, cal, limits, length_m=L, params=params)
        if not spec.shown:
            why = f"no room for the arrow ({spec.adjustment})"
            continue
        px = goal_image(arrow_vertices(spec), T_w_cgoal, K)
        m = params.arrow.goal_margin_px
        if np.all(px >= m) and np.all(px[:, 0] <= W - m) and np.all(px[:, 1] <= H - m):
            out.append(spec)
        else:
            why = "arrow out of the goal view"
    return out, ("" if out else why)


def see_arrow(
    rig: Rig, bitmap: np.ndarray, params: GraspParams = DEFAULT, on_frame: Callable | None = None
) -> dict:
    """The arrow's features in the wrist view: the view with the projector blanked, then
    with the arrow, and the Hough features of their difference (seed Sec. 4.3). The
    Hough band follows the strokes' half width in the image (twice the mean of the
    mask's distance transform: across a stroke it rises evenly from 0 to the half
    width), so a near, thick arrow gives one line per stroke. ``on_frame``: called with
    each wrist frame taken (the safety monitor's camera checks)."""

    def take() -> np.ndarray:
        img = rig.wrist.capture()
        if on_frame is not None:
            on_frame(img)
        return grey(img)

    rig.projector.blank()
    dark = take()
    rig.projector.show(bitmap)
    lit = take()
    diff = np.ascontiguousarray(cv2.absdiff(lit, dark))
    mask = (diff >= params.arrow.hough_threshold).astype(np.uint8)
    dt = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
    half_width = 2.0 * float(dt[mask > 0].mean()) if mask.any() else 0.0
    band = float(np.clip(half_width + 1.0, 3.0, 15.0))
    return _core.arrow_features(
        diff, threshold=params.arrow.hough_threshold, band=band, min_length=max(15.0, 4 * band)
    )


def match_features(
    found: dict, points_w: np.ndarray, K: np.ndarray, dist: np.ndarray
) -> np.ndarray:
    """a, b, c, d from the Hough features, with c and d checked against the arrow's known
    table geometry (the assignment whose PnP reprojection is better wins)."""
    a, b, c, d = (np.asarray(found[k], dtype=float) for k in ("a", "b", "c", "d"))
    best = None
    for cand in (np.array([a, b, c, d]), np.array([a, b, d, c])):
        fit = pnp_above_table(points_w, cand, K, dist)
        if fit is not None and (best is None or fit[0] < best[0]):
            best = (fit[0], cand)
    if best is None or best[0] > 5.0:
        raise GraspFailure("features lost", "the arrow's vertices do not fit its design")
    return best[1]


def locate_arrow(
    rig: Rig, bitmap: np.ndarray, points_w: np.ndarray, K: np.ndarray, dist: np.ndarray,
    params: GraspParams = DEFAULT, on_frame: Callable | None = None,
) -> np.ndarray:  # fmt: skip
    """a, b, c, d in the wrist view (Sec. 4.3), or a GraspFailure saying why not
    (``on_frame``: see :func:`see_arrow`)."""
    found = see_arrow(rig, bitmap, params, on_frame)
    if not found["ok"]:
        raise GraspFailure("features lost", f"arrow not found ({found['reason']})")
    return match_features(found, points_w, K, dist)
