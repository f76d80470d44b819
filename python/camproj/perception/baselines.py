"""Baseline detectors the detection studies score beside ours (issue #14).

Both see what the detector sees — one RGB-D frame and the table plane
(:class:`~camproj.perception.detect.TablePlane`) — and return
:class:`~camproj.perception.detect.DetectedObject` s, so the same numbering, pattern design
and evaluator serve all three.

- :func:`detect_trivial`: what the criterion demands at the least. Every pixel standing
  more than ``table_margin_m`` above the table (below ``max_height_m``, inside the
  workspace) is "object"; its 8-connected blobs of at least ``min_area_px`` pixels are
  objects, each with p_π the centroid of its points dropped onto the table and w the
  direction from p_π to the camera in the table plane. No saliency, no frame, no sides.
- :func:`detect_open3d`: a geometric pipeline as a user would build it with Open3D
  (Zhou, Park and Koltun, "Open3D: A modern library for 3D data processing", 2018): the
  cloud cropped to the workspace box (the calibration's table frame, 5 cm below the
  table to ``max_height_m`` above), voxel-downsampled, the table found by
  ``segment_plane`` (RANSAC, Fischler and Bolles 1981) and its inliers removed, the rest
  above the plane clustered by ``cluster_dbscan`` (Ester et al., KDD 1996), and per
  cluster its oriented bounding box (``get_oriented_bounding_box``: PCA of the hull,
  robust, i.e. joggled): p_π the box centre dropped onto the plane, w the box axis
  nearest the table plane that points most nearly at the camera (the seed's Eq. 2 rule
  applied to the box's axes). Open3D is the optional extra ``camproj[baselines]``;
  :func:`open3d_available` says whether it is installed.

Their parameters (:class:`TrivialParams`, :class:`Open3DParams`) were chosen on the
tuning seeds only (docs/parameters.md).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from camproj.perception.detect import DetectedObject, TablePlane
from camproj.rig.protocols import RGBDFrame


@dataclass
class BaselineDetection:
    """Objects and per-stage timings, the parts of a Detection the studies read."""

    objects: list[DetectedObject]
    timing_ms: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TrivialParams:
    table_margin_m: float = 0.007
    max_height_m: float = 0.35
    workspace_x_m: tuple[float, float] = (-0.30, 0.30)
    workspace_y_m: tuple[float, float] = (-0.22, 0.22)
    min_area_px: int = 150


@dataclass(frozen=True)
class Open3DParams:
    voxel_m: float = 0.004
    plane_distance_m: float = 0.006
    plane_iterations: int = 200
    min_height_m: float = 0.01  # above the fitted plane: object points
    max_height_m: float = 0.35
    workspace_x_m: tuple[float, float] = (-0.30, 0.30)
    workspace_y_m: tuple[float, float] = (-0.22, 0.22)
    dbscan_eps_m: float = 0.012
    dbscan_min_points: int = 8
    min_cluster_points: int = 40
    seed: int = 0


def open3d_available() -> bool:
    try:
        import open3d  # noqa: F401
    except ImportError:
        return False
    return True


def _cloud(frame: RGBDFrame, K: np.ndarray, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points (N, 3) of the valid depth pixels and their flat indices."""
    z = np.asarray(frame.depth_m, dtype=np.float64)
    H, W = z.shape
    v, u = np.mgrid[0:H:stride, 0:W:stride]
    zz = z[::stride, ::stride]
    ok = np.isfinite(zz) & (zz > 0)
    X = np.column_stack(
        [(u[ok] - K[0, 2]) / K[0, 0] * zz[ok], (v[ok] - K[1, 2]) / K[1, 1] * zz[ok], zz[ok]]
    )
    return X, (v[ok] * W + u[ok])


def _dot(X: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``X @ a`` for (N, 3) ``X`` column by column: a BLAS call on an (N, 3) array costs
    hundreds of ms when its threads compete with other processes for the cores."""
    return X[:, 0] * a[0] + X[:, 1] * a[1] + X[:, 2] * a[2]


def _table_xyz(X: np.ndarray, table: TablePlane) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    T = np.asarray(table.T_w_table, float)
    D = X - T[:3, 3]
    return _dot(D, T[:3, 0]), _dot(D, T[:3, 1]), _dot(D, T[:3, 2])


def _in_workspace(X: np.ndarray, table: TablePlane, wx: tuple, wy: tuple) -> np.ndarray:
    x, y, _ = _table_xyz(X, table)
    return (x >= wx[0]) & (x <= wx[1]) & (y >= wy[0]) & (y <= wy[1])


def _object(
    number: int,
    P: np.ndarray,
    plane: np.ndarray,
    p_pi: np.ndarray,
    w: np.ndarray,
    pixels: int,
    bbox: tuple[int, int, int, int],
) -> DetectedObject:
    import cv2

    n = plane[:3]
    w = w - (w @ n) * n
    w = w / max(np.linalg.norm(w), 1e-12)
    wp = np.cross(n, w)
    on = P - np.outer(P @ n + plane[3], n)
    uv = np.column_stack([on @ w, on @ wp]).astype(np.float32)
    hull = cv2.convexHull(uv).reshape(-1, 2).astype(np.float64) if len(uv) >= 3 else uv
    foot = np.outer(hull[:, 0], w) + np.outer(hull[:, 1], wp) - plane[3] * n
    h = P @ n + plane[3]
    return DetectedObject(
        number=number,
        p_pi_w=p_pi,
        w_w=w,
        w_prime_w=wp,
        axes_w=np.column_stack([w, wp, n]),
        mean_w=P.mean(axis=0),
        extent_m=np.array([np.ptp(uv[:, 0]), np.ptp(uv[:, 1]), float(h.max())]),
        eigenvalues_m2=np.zeros(3),
        pixels=pixels,
        bbox_px=bbox,
        label=number,
        footprint_w=foot,
    )


def _to_camera(p: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The direction from the table point ``p`` to the camera (the origin), in the plane."""
    d = -p - (-p @ n) * n
    return d / max(np.linalg.norm(d), 1e-12)


def _number_left_to_right(objs: list[DetectedObject], K: np.ndarray) -> list[DetectedObject]:
    objs.sort(key=lambda o: K[0, 0] * o.p_pi_w[0] / o.p_pi_w[2] + K[0, 2])
    for i, o in enumerate(objs, start=1):
        o.number = i
        o.label = i
    return objs


def detect_trivial(
    frame: RGBDFrame, table: TablePlane, params: TrivialParams | None = None
) -> BaselineDetection:
    """The trivial detector of the module docstring."""
    import cv2

    p = params or TrivialParams()
    t0 = time.perf_counter()
    K, plane = np.asarray(table.K, float), np.asarray(table.plane_w, float)
    n = plane[:3]
    X, idx = _cloud(frame, K)
    h = _dot(X, n) + plane[3]
    keep = (h > p.table_margin_m) & (h < p.max_height_m)
    keep &= _in_workspace(X, table, p.workspace_x_m, p.workspace_y_m)
    H, W = np.asarray(frame.depth_m).shape
    mask = np.zeros(H * W, np.uint8)
    mask[idx[keep]] = 1
    count, lab = cv2.connectedComponents(mask.reshape(H, W), connectivity=8)
    where = np.zeros(H * W, np.int64)
    where[idx] = np.arange(len(idx))
    pix = np.flatnonzero(lab.reshape(-1))
    order = np.argsort(lab.reshape(-1)[pix], kind="stable")
    pix = pix[order]
    bounds = np.searchsorted(lab.reshape(-1)[pix], np.arange(1, count + 1))
    objs = []
    for k in range(count - 1):
        sel = pix[bounds[k] : bounds[k + 1]]
        if len(sel) < p.min_area_px:
            continue
        P = X[where[sel]]
        c = P.mean(axis=0)
        p_pi = c - (c @ n + plane[3]) * n
        vs, us = np.divmod(sel, W)
        bbox = (int(us.min()), int(vs.min()), int(us.max()), int(vs.max()))
        objs.append(_object(0, P, plane, p_pi, _to_camera(p_pi, n), len(sel), bbox))
    objs = _number_left_to_right(objs, K)
    return BaselineDetection(objs, {"total": round(1e3 * (time.perf_counter() - t0), 3)})


def detect_open3d(
    frame: RGBDFrame, table: TablePlane, params: Open3DParams | None = None
) -> BaselineDetection:
    """The Open3D pipeline of the module docstring. The plane it fits itself (the
    calibrated one is used only for the workspace crop and the camera's direction)."""
    import open3d as o3d

    p = params or Open3DParams()
    t0 = time.perf_counter()
    K = np.asarray(table.K, float)
    X, _ = _cloud(frame, K)
    # the region of interest, as an Open3D user crops it: the workspace box in the table
    # frame, from 5 cm below the table to max_height_m above it
    x, y, z = _table_xyz(X, table)
    (x0, x1), (y0, y1) = p.workspace_x_m, p.workspace_y_m
    roi = (z > -0.05) & (z < p.max_height_m) & (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
    X = X[roi]
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(X))
    pcd = pcd.voxel_down_sample(p.voxel_m)
    o3d.utility.random.seed(p.seed)
    model, inliers = pcd.segment_plane(p.plane_distance_m, 3, p.plane_iterations)
    plane = np.asarray(model, float)
    plane /= np.linalg.norm(plane[:3])
    if plane[:3] @ np.asarray(table.plane_w[:3]) < 0:  # its normal up, as the table's
        plane = -plane
    t1 = time.perf_counter()
    rest = pcd.select_by_index(inliers, invert=True)
    P = np.asarray(rest.points)
    h = _dot(P, plane[:3]) + plane[3]
    keep = (h > p.min_height_m) & (h < p.max_height_m)
    keep &= _in_workspace(P, table, p.workspace_x_m, p.workspace_y_m)
    P = P[keep]
    objs = []
    if len(P):
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(P))
        labels = np.asarray(cloud.cluster_dbscan(p.dbscan_eps_m, p.dbscan_min_points))
        t2 = time.perf_counter()
        n = plane[:3]
        for k in range(int(labels.max(initial=-1)) + 1):
            Q = P[labels == k]
            if len(Q) < p.min_cluster_points:
                continue
            box = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(Q)).get_oriented_bounding_box(
                robust=True
            )
            c = np.asarray(box.center)
            p_pi = c - (c @ n + plane[3]) * n
            R = np.asarray(box.R)
            # the two box axes nearest the table plane, signed toward the camera
            axes = sorted(R.T, key=lambda a: abs(a @ n))[:2]
            to_cam = _to_camera(p_pi, n)
            axes = [a - (a @ n) * n for a in axes]
            axes = [a / max(np.linalg.norm(a), 1e-12) for a in axes]
            axes = [a if a @ to_cam >= 0 else -a for a in axes]
            w = max(axes, key=lambda a: float(a @ to_cam))
            objs.append(_object(0, Q, plane, p_pi, w, len(Q), (0, 0, 0, 0)))
    else:
        t2 = time.perf_counter()
    objs = _number_left_to_right(objs, K)
    t3 = time.perf_counter()
    timing = {"plane": 1e3 * (t1 - t0), "clusters": 1e3 * (t2 - t1), "total": 1e3 * (t3 - t0)}
    return BaselineDetection(objs, {k: round(v, 3) for k, v in timing.items()})
