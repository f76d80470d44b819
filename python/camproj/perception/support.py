"""Detection without a projector calibration: the support plane and workspace from depth.

The seed (Sec. 3.2) takes the table plane π from the projected checkerboard's corners.
A recording made without the projector has no such corners, so here:

1. **Flying pixels and speckle** (:func:`remove_flying_pixels`): a depth reading with a
   neighbour that disagrees with it and fewer than ``min_support`` of its 8 neighbours on
   the same surface (within ``max(support_abs_m, support_rel * z)`` of its depth) is
   dropped. A flying pixel, mixed between a near border and the far surface behind it,
   agrees with neither; a speckle agrees with nothing around it. Every pixel of a real
   surface, its border included, has at least 3 such neighbours; a lone reading among
   holes (a dark surface returning a few pixels) disagrees with nothing and stays.
2. **Holes inside a surface** (:func:`fill_surface_holes`): a blind patch whose rim fits
   one plane is filled from that plane, so that a shiny spot does not cut an object's
   region in two; holes beside depth jumps stay holes.
3. **Support plane** (:func:`camproj._core.fit_support_plane`, cpp/include/camproj/plane.hpp):
   RANSAC over a strided cloud, the dominant plane below the camera (its normal has an
   image-up component: ``ny <= max_normal_y``), refined by the seed's Sec. 3.2 SVD on its
   inliers. A wall behind the table or a floor seen through gaps is never the support
   while the table is the larger plane below the camera.
4. **Table frame and workspace**: ``T_w_table`` by the calibration's own rule
   (:func:`camproj.calib.procedure.table_frame`: origin where the optical axis meets π,
   x the camera's x projected on π); the workspace is the support as seen — the
   ``extent_percentile``..(100 - it) range of its inliers' table-frame x and y — grown by
   ``workspace_margin_m`` and capped at ``max_workspace_half_m`` from the origin. Anything
   beyond it or higher than ``DetectionParams.max_height_m`` above π is background (the
   seed's Sec. 3.3 range alternative): walls, chairs and cabinets beyond the table's edge.
   On a floor the support's extent is bounded by the cap, which is the stated range.

The rest is :func:`camproj.perception.detect.detect`, unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from camproj import _core
from camproj.errors import InputError
from camproj.perception.detect import Detection, DetectionParams, TablePlane, detect
from camproj.rig.protocols import RGBDFrame


@dataclass(frozen=True)
class SupportParams:
    """Parameters of the depth-only support plane and workspace (units in the names)."""

    support_abs_m: float = 0.006
    support_rel: float = 0.01
    min_support: int = 2
    stride_px: int = 8
    iterations: int = 100
    inlier_m: float = 0.01
    max_normal_y: float = -0.5
    refine_iterations: int = 2
    seed: int = 0
    extent_percentile: float = 1.0
    workspace_margin_m: float = 0.0
    max_workspace_half_m: float = 0.35
    max_hole_px: int = 2500
    hole_fit_rms_m: float = 0.006


@dataclass
class Support:
    table: TablePlane
    workspace_x_m: tuple[float, float]
    workspace_y_m: tuple[float, float]
    inliers: int
    rms_m: float


def remove_flying_pixels(
    depth_m: np.ndarray, sp: SupportParams | None = None, kernel: object = None
) -> np.ndarray:
    """``depth_m`` (float32 m, 0 = hole) with the flying and speckle pixels set to 0.

    ``kernel``: ``camproj._core.remove_flying_pixels`` (default; cpp/include/camproj/plane.hpp)
    or its numpy twin ``camproj.reference.plane.remove_flying_pixels``."""
    sp = sp or SupportParams()
    kernel = kernel or _core.remove_flying_pixels
    z = np.ascontiguousarray(depth_m, dtype=np.float32)
    return kernel(
        z, support_abs_m=sp.support_abs_m, support_rel=sp.support_rel, min_support=sp.min_support
    )


def fill_surface_holes(
    depth_m: np.ndarray, sp: SupportParams | None = None, kernel: object = None
) -> np.ndarray:
    """``depth_m`` with each hole that lies inside one surface filled from that surface.

    A hole (an 8-connected region of no reading, at most ``max_hole_px`` pixels, not
    touching the image border) is filled when the readings on its rim (the valid pixels
    within 2 px of it; 90 % of them after dropping those 5 ``hole_fit_rms_m`` off a first
    fit) fit one plane ``z = a u + b v + c`` to ``hole_fit_rms_m`` RMS: a
    blind patch in the middle of a table or of an object's face. A hole whose rim spans
    two surfaces (an IR shadow, an edge dropout beside a depth jump) stays a hole: its
    depth is unknown, and filling it would invent a surface between them.

    ``kernel``: ``camproj._core.fill_surface_holes`` (default; cpp/include/camproj/holes.hpp)
    or its numpy twin ``camproj.reference.holes.fill_surface_holes`` (the numpy code this
    function ran before, issue #18)."""
    sp = sp or SupportParams()
    kernel = kernel or _core.fill_surface_holes
    z = np.ascontiguousarray(depth_m, dtype=np.float32)
    return kernel(z, max_hole_px=sp.max_hole_px, hole_fit_rms_m=sp.hole_fit_rms_m)


def fit_support(
    depth_m: np.ndarray, K: np.ndarray, sp: SupportParams | None = None, fit: object = None
) -> Support:
    """The support plane, table frame and workspace of a depth map (module docstring).

    ``fit``: ``camproj._core.fit_support_plane`` (default) or its numpy twin. Raises
    :class:`InputError` when no plane below the camera is found."""
    from camproj.calib.plane import table_frame
    from camproj.errors import CalibrationError

    sp = sp or SupportParams()
    fit = fit or _core.fit_support_plane
    K = np.ascontiguousarray(K, dtype=np.float64)
    depth = np.ascontiguousarray(depth_m, dtype=np.float32)
    res = fit(
        depth, K, stride_px=sp.stride_px, iterations=sp.iterations, inlier_m=sp.inlier_m,
        max_normal_y=sp.max_normal_y, refine_iterations=sp.refine_iterations, seed=sp.seed,
    )  # fmt: skip
    if not res["found"]:
        raise InputError("depth", "no support plane below the camera in the depth map")
    plane = np.asarray(res["plane"], dtype=np.float64)
    try:
        T = table_frame(plane)
    except CalibrationError as e:
        raise InputError("depth", "the camera's axis never meets the support plane") from e
    # the support as seen: its inliers on the sampling grid, in the table frame
    s = sp.stride_px
    H, W = depth.shape
    zz = depth[::s, ::s].astype(np.float64)
    u = (np.arange(0, W, s) - K[0, 2]) / K[0, 0]
    v = (np.arange(0, H, s) - K[1, 2]) / K[1, 1]
    X = np.stack([zz * u[None, :], zz * v[:, None], zz], axis=-1).reshape(-1, 3)
    ok = (zz.reshape(-1) > 0) & (np.abs(X @ plane[:3] + plane[3]) < sp.inlier_m)
    P = (X[ok] - T[:3, 3]) @ T[:3, :3]
    q, cap, m = sp.extent_percentile, sp.max_workspace_half_m, sp.workspace_margin_m

    def span(c: np.ndarray) -> tuple[float, float]:
        lo, hi = np.percentile(c, [q, 100 - q]) if len(c) else (0.0, 0.0)
        return float(max(lo - m, -cap)), float(min(hi + m, cap))

    return Support(TablePlane(K, plane, T), span(P[:, 0]), span(P[:, 1]),
                   int(res["inliers"]), float(res["rms_m"]))  # fmt: skip


def detect_depth_only(
    frame: RGBDFrame,
    params: DetectionParams | None = None,
    sp: SupportParams | None = None,
    kernels: object = _core,
    fit: object = None,
) -> tuple[Detection, Support]:
    """Detection of one frame with the support plane from its depth (module docstring)."""
    import time

    p = params or DetectionParams()
    t0 = time.perf_counter()
    depth = remove_flying_pixels(frame.depth_m, sp)
    t1 = time.perf_counter()
    depth = fill_surface_holes(depth, sp)
    t2 = time.perf_counter()
    support = fit_support(depth, frame.intrinsics.K, sp, fit)
    t3 = time.perf_counter()
    p = replace(p, workspace_x_m=support.workspace_x_m, workspace_y_m=support.workspace_y_m)
    cleaned = RGBDFrame(rgb=frame.rgb, depth_m=depth, intrinsics=frame.intrinsics)
    det = detect(cleaned, support.table, p, kernels)
    # the stages before detect(), beside its own (detections.json's timing_ms)
    det.timing_ms.update(
        flying_pixels=round(1e3 * (t1 - t0), 3),
        hole_filling=round(1e3 * (t2 - t1), 3),
        support_plane=round(1e3 * (t3 - t2), 3),
        total_with_support=round(1e3 * (t3 - t0) + det.timing_ms["total"], 3),
    )
    return det, support
