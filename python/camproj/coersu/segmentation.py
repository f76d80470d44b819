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


def segment(rgb: np.ndarray, params: dict) -> tuple[np.ndarray, int, np.ndarray]:
    """Segment an (H, W, 3) uint8 image: (labels int32, n objects, edges uint8)."""
    return _core.coersu_segment(rgb, **params)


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
