"""Bench entry of the plane family (cpp/include/camproj/plane.hpp): the depth-only support
plane of a 640x480 frame (the synthetic table scene of
``camproj.reference.cloud.make_table_scene``: a table seen at 35°, objects, a wall facing
the camera, holes). Goal: <= 2 ms, one thread.

No OpenCV peer: OpenCV-Python has no plane RANSAC over a depth map (its 3-D modules with
one, ``ppf_match_3d`` and ``rgbd``, are contrib modules absent from opencv-python-headless).
The peer is Open3D's ``segment_plane`` (RANSAC, 3-point hypotheses, 1 cm, 100 iterations,
as ours) on the same depth map, the cloud built from it inside the call as a user would
(every valid pixel back-projected); where the ``[baselines]`` extra is absent the peer is
null.
"""

from __future__ import annotations

import numpy as np
from harness import Case, entry

from camproj import _core

try:
    import open3d
except ImportError:  # the [baselines] extra is optional
    open3d = None


def depth_cloud(depth_m: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(N, 3) camera-frame points of the valid pixels of a depth map (float64)."""
    H, W = depth_m.shape
    v, u = np.mgrid[0:H, 0:W]
    ok = depth_m > 0
    z = depth_m[ok].astype(np.float64)
    return np.column_stack([(u[ok] - K[0, 2]) / K[0, 0] * z, (v[ok] - K[1, 2]) / K[1, 1] * z, z])


def _open3d_plane(depth_m: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Open3D's plane of the frame: cloud, segment_plane(1 cm, 3, 100), seeded."""
    pcd = open3d.geometry.PointCloud(open3d.utility.Vector3dVector(depth_cloud(depth_m, K)))
    open3d.utility.random.seed(0)
    model, _ = pcd.segment_plane(0.01, 3, 100)
    return np.asarray(model)


@entry("fit_support_plane_640x480")
def _fit_support_plane() -> Case:
    """fit_support_plane: 100 RANSAC hypotheses on the 8-px grid, two SVD refinements over
    the full image."""
    from camproj.reference import cloud as ref_cloud
    from camproj.reference import plane as ref

    sc = ref_cloud.make_table_scene()

    def off_deg(n: np.ndarray) -> float:
        n = np.asarray(n[:3], float) / np.linalg.norm(n[:3])
        return float(np.degrees(np.arccos(min(1.0, abs(float(n @ sc.plane[:3]))))))

    res = _core.fit_support_plane(sc.depth_m, sc.K)
    note = f"{res['inliers']} inliers, normal {off_deg(res['plane']):.3f} deg off the truth"
    peers = {}
    if open3d is not None:
        o3d_model = _open3d_plane(sc.depth_m, sc.K)
        note += f"; open3d segment_plane {off_deg(o3d_model):.3f} deg off"
        peers["open3d"] = lambda: _open3d_plane(sc.depth_m, sc.K)
    return Case(
        cpp=lambda: _core.fit_support_plane(sc.depth_m, sc.K),
        reference=lambda: ref.fit_support_plane(sc.depth_m, sc.K),
        peer=None,
        peers=peers,
        note=note + "; goal <= 2 ms; no plane RANSAC in opencv-python",
        input_bytes=sc.depth_m.nbytes,
    )


@entry("remove_flying_pixels_640x480")
def _remove_flying_pixels() -> Case:
    """The depth-only path's flying-pixel and speckle filter on the synthetic table with a
    recorded frame's defects (mixed returns at edges, speckle, holes, NaN, mm rounding)."""
    from camproj.reference import plane as ref

    z = ref.defective_table_depth(0)
    a, b = _core.remove_flying_pixels(z), ref.remove_flying_pixels(z)
    assert np.array_equal(a, b), "twin disagrees with C++"
    return Case(
        cpp=lambda: _core.remove_flying_pixels(z),
        reference=lambda: ref.remove_flying_pixels(z),
        peer=None,
        note=f"{int(np.count_nonzero(z > 0) - np.count_nonzero(a))} readings dropped; no "
        "OpenCV or Open3D equivalent of this rule (the twin is the numpy the path ran)",
        input_bytes=z.nbytes,
    )
