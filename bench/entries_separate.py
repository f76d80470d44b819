"""Bench entries of the separation family (cpp/include/camproj/separate.hpp).

The input is a 640x480 synthetic table scene (``camproj.reference.cloud.make_table_scene``)
with five objects in two regions, as merged saliency regions hold them: a tall box with a
box behind it that it partly hides, and a long low box that a cylinder in front cuts in
two in the image, plus a separate cylinder; 2 mm depth noise.
"""

from __future__ import annotations

import numpy as np
from entries_cloud import _one_opencv_thread
from harness import Case, entry

from camproj import _core


@entry("separate_regions_640x480")
def _separate_regions() -> Case:
    """separate_regions on two merged regions of five objects (one split into pieces)."""
    from camproj.reference import cloud as ref
    from camproj.reference import separate as rsep

    objects = [
        ref.SceneBox(-0.15, -0.06, 0.0, (0.08, 0.06, 0.14)),
        ref.SceneBox(-0.12, 0.03, np.radians(20.0), (0.10, 0.06, 0.08)),
        ref.SceneBox(0.10, 0.08, 0.0, (0.26, 0.04, 0.04)),
        ref.SceneCylinder(0.10, -0.02, 0.03, 0.16),
        ref.SceneCylinder(0.0, -0.15, 0.035, 0.10),
    ]
    sc = ref.make_table_scene(objects=objects, n_holes=10)
    rng = np.random.default_rng(0)
    depth = (sc.depth_m + rng.normal(0, 0.002, sc.depth_m.shape)).astype(np.float32)
    labels = np.zeros(sc.ids.shape, np.int32)
    labels[np.isin(sc.ids, [3, 4])] = 1
    labels[np.isin(sc.ids, [5, 6])] = 2
    labels[sc.ids == 7] = 3
    note = _one_opencv_thread()
    args = (depth, sc.K, sc.plane, labels, 3)
    out, m = _core.separate_regions(*args)
    ref_out, ref_m = rsep.separate_regions(*args)
    assert ref_m == m and np.array_equal(ref_out, out), "twin disagrees with C++"
    return Case(
        cpp=lambda: _core.separate_regions(*args),
        reference=lambda: rsep.separate_regions(*args),
        peer=None,  # OpenCV has no such step (cv2.connectedComponents covers the grid only)
        note=f"3 regions -> {m} objects, {int((labels > 0).sum())} px; peer null; {note}",
        input_bytes=depth.nbytes + labels.nbytes,
    )
