"""Bench entry of the plane family (cpp/include/camproj/plane.hpp): the depth-only support
plane of a 640x480 frame (the synthetic table scene of
``camproj.reference.cloud.make_table_scene``: a table seen at 35°, objects, a wall facing
the camera, holes). Goal: <= 2 ms, one thread.

No OpenCV peer: OpenCV-Python has no plane RANSAC over a depth map (its 3-D modules with
one, ``ppf_match_3d`` and ``rgbd``, are contrib modules absent from opencv-python-headless);
the reference is the numpy twin.
"""

from __future__ import annotations

import numpy as np
from harness import Case, entry

from camproj import _core


@entry("fit_support_plane_640x480")
def _fit_support_plane() -> Case:
    """fit_support_plane: 100 RANSAC hypotheses on the 8-px grid, two SVD refinements over
    the full image."""
    from camproj.reference import cloud as ref_cloud
    from camproj.reference import plane as ref

    sc = ref_cloud.make_table_scene()
    res = _core.fit_support_plane(sc.depth_m, sc.K)
    err = float(np.degrees(np.arccos(min(1.0, abs(float(res["plane"][:3] @ sc.plane[:3]))))))
    return Case(
        cpp=lambda: _core.fit_support_plane(sc.depth_m, sc.K),
        reference=lambda: ref.fit_support_plane(sc.depth_m, sc.K),
        peer=None,
        note=f"{res['inliers']} inliers, normal {err:.3f} deg off the truth; goal <= 2 ms; "
        "peer null (no plane RANSAC in opencv-python)",
    )
