"""Splitting a depth region where its colours say two objects touch (issues #14, #20).

Objects of different colours that touch, or stand closer on the table than the separation
grid's cell (perception/separate.py), stay one region of the pre-processed disparity: depth
has no edge between them. Their colours do. The seed's detector is built on the colour
cue (Itti's colour-opponency channels, seed Sec. 2.1 and 3.3: R−G and B−Y), so each
region is cut here in that same feature: its pixels' opponency, divided by their intensity
(so a face in shade and one in light of one object agree), is split in two by 2-means;
the split is kept when the two colours are far apart *and* well separated against their
spread (Fisher's criterion), and each colour forms a spatially coherent piece of at least
the region area threshold. Pieces are split again until no split holds.

Pure numpy + OpenCV (connected components), on the regions after separation.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class ColourSplitParams:
    """Thresholds of :func:`colour_split` (units: opponency over intensity, unitless)."""

    min_distance: float = 0.5  # between the two colours' means
    min_fisher: float = 4.0  # squared distance over the sum of the two variances
    max_depth: int = 4  # splits of one region, nested


def opponency(rgb: np.ndarray) -> np.ndarray:
    """Itti's colour-opponency channels R−G and B−Y of each pixel, divided by its intensity.

    Parameters
    ----------
    rgb : (..., 3) uint8 or float
        Colour pixels.

    Returns
    -------
    (..., 2) float32
        (R − G, B − Y) / I with R = r − (g + b)/2, G = g − (r + b)/2, B = b − (r + g)/2,
        Y = (r + g)/2 − |r − g|/2 − b and I = (r + g + b)/3 (at least 1 % of full scale).

    References
    ----------
    Seed 000, Sec. 2.1 (the colour feature maps RG and BY of Itti, Koch and Niebur, IEEE
    PAMI 20(11), 1998, Sec. II.A); the division by I is Itti's own normalisation of hue.
    """
    c = np.asarray(rgb, np.float32)
    r, g, b = c[..., 0], c[..., 1], c[..., 2]
    i = np.maximum((r + g + b) / 3.0, 0.01 * (255.0 if c.max() > 1.0 else 1.0))
    R, G, B = r - (g + b) / 2, g - (r + b) / 2, b - (r + g) / 2
    Y = (r + g) / 2 - np.abs(r - g) / 2 - b
    return np.stack([(R - G) / i, (B - Y) / i], axis=-1).astype(np.float32)


def _two_means(x: np.ndarray, iters: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """2-means of the (K, 2) points, started at the extremes of their principal axis."""
    d = x - x.mean(axis=0)
    _, _, vt = np.linalg.svd(d[:: max(1, len(d) // 2000)], full_matrices=False)
    t = d @ vt[0]
    c = np.stack([x[np.argmin(t)], x[np.argmax(t)]])
    for _ in range(iters):
        lab = (np.sum((x - c[1]) ** 2, axis=1) < np.sum((x - c[0]) ** 2, axis=1)).astype(int)
        for k in (0, 1):
            if np.any(lab == k):
                c[k] = x[lab == k].mean(axis=0)
    return lab, c


def _split_once(
    mask: np.ndarray, opp: np.ndarray, min_area_px: int, p: ColourSplitParams
) -> list[np.ndarray]:
    """The region ``mask`` cut into its colours' pieces, or ``[mask]`` if no split holds."""
    vs, us = np.nonzero(mask)
    if len(vs) < 2 * min_area_px:
        return [mask]
    x = opp[vs, us]
    lab, c = _two_means(x)
    n1 = int(lab.sum())
    if min(n1, len(lab) - n1) < min_area_px:
        return [mask]
    dist2 = float(np.sum((c[1] - c[0]) ** 2))
    var = sum(float(np.sum(np.var(x[lab == k], axis=0))) for k in (0, 1))
    if dist2 < p.min_distance**2 or dist2 < p.min_fisher * max(var, 1e-12):
        return [mask]
    pieces = []
    for k in (0, 1):
        part = np.zeros(mask.shape, np.uint8)
        part[vs[lab == k], us[lab == k]] = 1
        n, comp, stats, _ = cv2.connectedComponentsWithStats(part, connectivity=8)
        for j in range(1, n):
            if stats[j, cv2.CC_STAT_AREA] >= min_area_px:
                pieces.append(comp == j)
    return pieces if len(pieces) >= 2 else [mask]


def colour_split(
    labels: np.ndarray, n: int, rgb: np.ndarray, min_area_px: int, params: ColourSplitParams
) -> tuple[np.ndarray, int]:
    """Each region of ``labels`` cut where its colours say objects touch (module doc).

    Parameters
    ----------
    labels : (H, W) int32
        Regions 1..n (0 = none), after the separation step.
    n : int
        Their number.
    rgb : (H, W, 3) uint8
        The colour frame the regions are in.
    min_area_px : int
        Every piece kept is at least this large (the detector's region area threshold);
        smaller pieces of a split (mixed pixels along the seam) are dropped.
    params : ColourSplitParams
        The split's thresholds.

    Returns
    -------
    labels, n
        The regions, split ones replaced by their pieces, relabelled 1..m in order.

    References
    ----------
    Seed 000, Sec. 2.1 and 3.3 (the colour-opponency feature, and the segmentation of the
    conspicuous regions, Fig. 3 f); the split: Lloyd's 2-means with Fisher's linear
    discriminant ratio as the test (Fisher, Ann. Eugenics 7, 1936).
    """
    if n == 0:
        return labels, 0
    opp = opponency(rgb)
    out = np.zeros_like(labels)
    m = 0
    for r in range(1, n + 1):
        todo = [(labels == r, 0)]
        while todo:
            mask, depth = todo.pop()
            pieces = (
                [mask] if depth >= params.max_depth else _split_once(mask, opp, min_area_px, params)
            )
            if len(pieces) == 1:
                m += 1
                out[pieces[0]] = m
            else:
                todo += [(q, depth + 1) for q in pieces]
    return out, m
