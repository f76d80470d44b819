"""The nine parameters of COERSU's region-edge segmentation, their bounds, and the
segmentation error that the genetic tuner minimises (seed 002, Sec. 3.1, Eq. 1).

The seed tunes "nine parameters of the visual perception that are mainly related to
the region-edge segmentation" without naming them. Ours are the nine knobs of the C++
kernel ``camproj._core.coersu_segment`` (``cpp/include/camproj/coersu.hpp``), in the
order of the chromosome:

==  ===============  ===========================================================
 1  ``zoom``         zoom-out factor: block averaging, the seed's "averaging (zoom
                     out)" pre-processing (integer)
 2  ``sigma_px``     Gaussian pre-smoothing (working pixels)
 3  ``edge_low``     hysteresis low threshold on the Sobel colour gradient
 4  ``edge_high``    hysteresis high threshold (the Sobel edge detector of Fig. 5)
 5  ``color_tol``    region growing: largest channel step between neighbours
 6  ``min_area_px``  smallest region and smallest object (working pixels, integer)
 7  ``bg_tol``       background: distance of a region's mean colour to the border's
 8  ``sat_gate``     background only below this saturation (a coloured region near
                     the table's colour stays an object)
 9  ``grow_px``      edge absorption: steps of growth of the objects into the edge
                     band and small regions (integer)
==  ===============  ===========================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from camproj import _core
from camproj.reference import coersu as reference_coersu


@dataclass(frozen=True)
class Gene:
    """One tuned parameter: its name, bounds and whether it is an integer."""

    name: str
    low: float
    high: float
    integer: bool = False


GENES: tuple[Gene, ...] = (
    Gene("zoom", 1, 3, integer=True),
    Gene("sigma_px", 0.0, 3.0),
    Gene("edge_low", 0.0, 200.0),
    Gene("edge_high", 10.0, 400.0),
    Gene("color_tol", 0.5, 20.0),
    Gene("min_area_px", 5, 400, integer=True),
    Gene("bg_tol", 2.0, 80.0),
    Gene("sat_gate", 0.05, 1.0),
    Gene("grow_px", 0, 6, integer=True),
)

# The kernel's own defaults: the untuned baseline the tuner is measured against.
DEFAULT_PARAMS: dict = dict(reference_coersu.DEFAULTS)  # one table, with the twin's

# The genetic tuner's result (python -m camproj.coersu.tune, seed 0, on the view seeds
# 0-9; docs/coersu.md "Measured", docs/parameters.md): the pick's default.
TUNED_PARAMS: dict = {
    "zoom": 1,
    "sigma_px": 0.73,
    "edge_low": 96.0,
    "edge_high": 288.0,
    "color_tol": 5.2,
    "min_area_px": 43,
    "bg_tol": 21.0,
    "sat_gate": 0.33,
    "grow_px": 1,
}

EDGE_TOL_PX = 1  # Eq. 1's mismatch: an edge within 1 px (Chebyshev) of the other's matches


def decode(chromosome: Sequence[float], genes: Sequence[Gene] = GENES) -> dict:
    """The parameter dict of a chromosome: each gene clipped to its bounds, integer genes
    rounded to the nearest integer."""
    out = {}
    for g, v in zip(genes, chromosome):
        v = float(np.clip(v, g.low, g.high))
        out[g.name] = int(round(v)) if g.integer else v
    return out


def encode(params: dict, genes: Sequence[Gene] = GENES) -> np.ndarray:
    """The chromosome (float array, gene order) of a parameter dict."""
    return np.array([float(params[g.name]) for g in genes])


# Objects: the kernel's regions joined across gaps of up to GROUP_GAP_PX and their holes
# filled (group_objects; chosen on the recognition study's tuning seed 0, docs/parameters.md)
GROUP_GAP_PX = 4


def segment(rgb: np.ndarray, params: dict) -> tuple[np.ndarray, int, np.ndarray]:
    """Segment an (H, W, 3) uint8 image: (labels int32, n objects, edges uint8)."""
    return _core.coersu_segment(rgb, **params)


def group_objects(
    labels: np.ndarray, n: int, gap_px: int = GROUP_GAP_PX, fill_holes: bool = True
) -> tuple[np.ndarray, int]:
    """The objects of a segmentation: regions closer than ``gap_px`` joined, holes filled.

    The region-edge segmentation (Sec. 3.1) cuts an object wherever its shading makes an
    edge inside it: a specular highlight on the banana's skin, the dark and bright
    faces of a steel handle under an oblique light. The seed takes each segmented
    object whole for its features (Sec. 3.2) and its principal axis (Sec. 3.6); a
    fragment has the area, perimeter and axis of a smaller, other object. Here the
    object mask (labels > 0) is dilated by a disc of radius ``gap_px``, its 8-connected
    components are the objects (only the original object pixels keep the label), and
    each object's holes (background pixels it encloses) are given to it.

    Parameters
    ----------
    labels : (H, W) int32
        The kernel's labels, 0 background, 1..n objects.
    n : int
        Number of labels.
    gap_px : int
        Largest gap (pixels) bridged between two regions of one object. Objects on the
        table closer than this become one.
    fill_holes : bool
        Give each object the background it encloses.

    Returns
    -------
    labels : (H, W) int32
        Object labels 1..m in raster order of their first pixel (dilated), 0 elsewhere.
    m : int
        Number of objects.

    References
    ----------
    Seed 002, Secs. 3.1-3.2 (the segmented objects whose features are taken); Serra,
    *Image Analysis and Mathematical Morphology*, 1982 (closing, hole filling).
    """
    import cv2

    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise ValueError(f"labels: expected (H, W), got shape {labels.shape}")
    if gap_px < 0:
        raise ValueError(f"gap_px: must be >= 0, got {gap_px}")
    mask = (labels > 0).astype(np.uint8)
    if n == 0 or not mask.any():
        return np.zeros(labels.shape, np.int32), 0
    grown = mask
    if gap_px > 0:
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * gap_px + 1, 2 * gap_px + 1))
        grown = cv2.dilate(mask, disc)
    m, comp = cv2.connectedComponents(grown, connectivity=8)
    out = np.where(mask > 0, comp, 0).astype(np.int32)
    if fill_holes:
        for i in range(1, m):
            ys, xs = np.nonzero(out == i)
            y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
            box = (out[y0:y1, x0:x1] == i).astype(np.uint8)
            outside = np.pad(1 - box, 1, constant_values=1)
            ff = np.zeros((outside.shape[0] + 2, outside.shape[1] + 2), np.uint8)
            cv2.floodFill(outside, ff, (0, 0), 2)
            hole = (outside[1:-1, 1:-1] == 1) & (out[y0:y1, x0:x1] == 0)
            out[y0:y1, x0:x1][hole] = i
    return out, m - 1


def complete_objects(labels: np.ndarray, rgb: np.ndarray, bg_tol: float) -> np.ndarray:
    """The object mask (H, W) bool: the kernel's objects and the background pixels unlike
    the table that touch them.

    The kernel decides "table" per region (Sec. 3.1 step 7: a region's mean colour near
    the border's median) and drops regions below its smallest area first. Under an
    oblique light a lit, curved surface (the banana's lit flank, a steel handle's bright
    face) shades so steeply that the region growing breaks it into specks below that
    area: they fall to the background though their colour is nothing like the table's.
    Here a background pixel unlike the table joins the objects when it is 8-connected
    to one through such pixels. With t the border's median colour and p the pixel's,
    k = p.t / t.t is its brightness relative to the table and p - k t its colour
    difference; the pixel is unlike the table when that difference's largest channel
    exceeds ``bg_tol`` (the kernel's own table tolerance) or it is brighter than the
    table by more than ``bg_tol`` grey levels (k > 1 + bg_tol / max(t)). A shadow on the
    table — the table's colour, darker — stays table.

    Parameters
    ----------
    labels : (H, W) int
        The kernel's labels (0: background).
    rgb : (H, W, 3) uint8
        The image they were segmented from.
    bg_tol : float
        Table tolerance (grey levels), the segmentation's ``bg_tol``.

    Returns
    -------
    (H, W) bool
        The completed object mask.

    References
    ----------
    Seed 002, Sec. 3.1 (region-edge segmentation, the table as background).
    """
    import cv2

    rgb = np.asarray(rgb)
    obj = np.asarray(labels) > 0
    border = np.concatenate([rgb[0], rgb[-1], rgb[:, 0], rgb[:, -1]]).astype(float)
    table = np.median(border, axis=0)
    p = rgb.astype(float)
    k = (p @ table) / float(table @ table)  # brightness relative to the table
    chroma = np.abs(p - k[..., None] * table).max(axis=2)  # colour unlike the table's
    unlike = (chroma > bg_tol) | (k > 1.0 + bg_tol / float(table.max()))
    cand = obj | unlike
    m, comp = cv2.connectedComponents(cand.astype(np.uint8), connectivity=8)
    keep = np.zeros(m, bool)
    keep[np.unique(comp[obj])] = True
    keep[0] = False
    return keep[comp]


def segment_objects(rgb: np.ndarray, params: dict) -> tuple[np.ndarray, int, np.ndarray]:
    """Segment (the C++ kernel), complete (:func:`complete_objects`) and group
    (:func:`group_objects`): (labels, n objects, edges)."""
    labels, n, edges = _core.coersu_segment(rgb, **params)
    mask = complete_objects(labels, rgb, float(params["bg_tol"]))
    labels, n = group_objects(mask.astype(np.int32), int(mask.any()))
    return labels, n, edges


def segmentation_error(
    images: Sequence[np.ndarray],
    truths: Sequence[np.ndarray],
    params: dict,
    tol_px: int = EDGE_TOL_PX,
) -> int:
    """Eq. 1's error: mismatching edge pixels of the segmentation with ``params``,
    summed over the ground-truth images (see ``_core.coersu_edge_mismatch``)."""
    total = 0
    for rgb, truth in zip(images, truths):
        _, _, edges = _core.coersu_segment(rgb, **params)
        total += int(_core.coersu_edge_mismatch(edges, truth, tol_px=tol_px))
    return total
