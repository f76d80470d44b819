"""Separation of touching objects, between the regions and the object frames.

The seed (Sec. 3.3, Fig. 3 f) takes each connected region of the thresholded saliency as
one object, so objects that touch or hide one another in the image come out as one
region: its open problem (Table I: 82.4 % with occlusion, 90.5 % without). Objects on a
table are apart on the table even where they overlap in the image. This step drops each
region's points onto the table plane π (Sec. 3.2) and clusters them on a top-down
occupancy grid — the 2-D, table-plane form of Euclidean cluster extraction on a voxel
grid (Rusu 2009, PhD thesis, TU München; PCL's ``EuclideanClusterExtraction``) — so
that each object gets its own region, frame (Sec. 3.4) and pattern. Clusters too small
to be an object are dropped. The kernel is ``_core.separate_regions`` (``cpp/include/camproj/
separate.hpp``), its numpy twin ``camproj.reference.separate``; docs/perception.md,
"Separation of touching objects", gives the choices and the measurements.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SeparationParams:
    """The separation's thresholds (units in the names)."""

    cell_m: float = 0.008  # top-down grid cell side on the table plane
    min_cell_points: int = 1  # points that make a cell occupied
    min_core_cells: int = 6  # bridge splitting: smallest core after one erosion (0: off)
    # pieces of one object cut apart by a nearer one: merged when their tops are within
    # this height of each other and the gap between them is hidden (< 0: no merging)
    merge_height_m: float = 0.015
    depth_margin_m: float = 0.015  # depth tolerance of the seen-free / hidden tests


def separate_regions(
    labels: np.ndarray,
    n: int,
    depth: np.ndarray,
    K: np.ndarray,
    plane: np.ndarray,
    params: SeparationParams | None,
    min_points: int,
    kernels: object,
) -> tuple[np.ndarray, int]:
    """``labels`` (1..n) split into the objects they hold (1..m); ``params`` None: as is.

    ``min_points``: the smallest object, in pixels with a depth (the detector's area
    threshold); ``kernels``: ``camproj._core`` or the numpy twins (detect.reference_kernels).
    """
    if params is None or n == 0:
        return labels, n
    return kernels.separate_regions(
        depth, K, plane, labels, n,
        cell_m=params.cell_m, min_cell_points=params.min_cell_points,
        min_core_cells=params.min_core_cells, min_points=min_points,
        merge_height_m=params.merge_height_m, depth_margin_m=params.depth_margin_m,
    )  # fmt: skip
