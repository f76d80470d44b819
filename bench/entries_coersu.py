"""Bench entries of the COERSU family (cpp/include/camproj/coersu.hpp, seed 002).

The input is a 640x480 synthetic table-top view: a beige table with a brightness ramp,
eight coloured ellipses and bars (objects), 1.5 grey levels of noise, and its truth edge
image. ``coersu_segment_fitness`` is one evaluation of the genetic tuner's fitness on one
image (segmentation + Eq. 1's edge mismatch), the unit the tuner repeats 6000 times; its
peer is the OpenCV-Python pipeline a user would write for the same region-edge scheme
(GaussianBlur, Canny, connectedComponents of the non-edge pixels, a background test by
colour, dilation into the edges, connectedComponentsWithStats, the label boundary and a
dilated mismatch count): the same task, not the same arithmetic.
"""

from __future__ import annotations

import cv2
import numpy as np
from entries_cloud import _one_opencv_thread
from harness import Case, entry

from camproj import _core


def _scene(seed: int = 0):
    rng = np.random.default_rng(seed)
    h, w = 480, 640
    img = np.full((h, w, 3), (184.0, 168.0, 143.0)) * np.linspace(0.9, 1.1, w)[None, :, None]
    img = img.astype(np.uint8)
    truth_labels = np.zeros((h, w), np.int32)
    for k in range(8):
        colour = tuple(int(v) for v in rng.integers(20, 240, 3))
        c = (int(rng.integers(60, w - 60)), int(rng.integers(60, h - 60)))
        ax = (int(rng.integers(15, 60)), int(rng.integers(8, 25)))
        ang = float(rng.uniform(0, 180))
        cv2.ellipse(img, c, ax, ang, 0, 360, colour, -1)
        cv2.ellipse(truth_labels, c, ax, ang, 0, 360, k + 1, -1)
    noisy = np.clip(np.round(img + rng.normal(0, 1.5, img.shape)), 0, 255).astype(np.uint8)
    return noisy, _core.coersu_label_edges(truth_labels), truth_labels


PARAMS = {"zoom": 1, "sigma_px": 1.2, "edge_low": 25.0, "edge_high": 70.0, "color_tol": 6.0}
PARAMS.update({"min_area_px": 60, "bg_tol": 30.0, "sat_gate": 1.0, "grow_px": 2})


def _peer(rgb: np.ndarray, truth: np.ndarray) -> int:
    blur = cv2.GaussianBlur(rgb, (0, 0), PARAMS["sigma_px"])
    edges = cv2.Canny(cv2.cvtColor(blur, cv2.COLOR_RGB2GRAY), 25, 70) > 0
    n, regions, stats, _ = cv2.connectedComponentsWithStats((~edges).astype(np.uint8), 4)
    border = np.concatenate([blur[0], blur[-1], blur[:, 0], blur[:, -1]])
    bg = np.median(border, axis=0)
    means = np.array([cv2.mean(blur, (regions == i).astype(np.uint8))[:3] for i in range(n)])
    objectlike = np.linalg.norm(means - bg, axis=1) > PARAMS["bg_tol"]
    objectlike &= stats[:, cv2.CC_STAT_AREA] >= PARAMS["min_area_px"]
    objectlike[0] = False
    mask = objectlike[regions].astype(np.uint8)
    grown = cv2.dilate(mask, np.ones((3, 3), np.uint8), iterations=PARAMS["grow_px"])
    mask = np.where(edges, grown, mask)
    _, labels = cv2.connectedComponents(mask, connectivity=8)
    grad = cv2.morphologyEx(labels.astype(np.float32), cv2.MORPH_GRADIENT, np.ones((3, 3)))
    pred = (grad != 0).astype(np.uint8)
    k = np.ones((3, 3), np.uint8)
    return int(
        np.count_nonzero(pred & (cv2.dilate(truth, k) == 0))
        + np.count_nonzero(truth & (cv2.dilate(pred, k) == 0))
    )


@entry("coersu_segment_fitness_640x480")
def _segment_fitness() -> Case:
    """One fitness evaluation: coersu_segment + coersu_edge_mismatch (tol 1 px)."""
    from camproj.reference import coersu as ref

    rgb, truth, _ = _scene()
    note = _one_opencv_thread()
    lab, n, e = _core.coersu_segment(rgb, **PARAMS)
    rl, rn, re = ref.segment(rgb, **PARAMS)
    assert n == rn and np.array_equal(lab, rl), "twin disagrees with C++"
    err = _core.coersu_edge_mismatch(e, truth, tol_px=1)
    assert err == ref.edge_mismatch(re, truth, tol_px=1)

    def cpp():
        return _core.coersu_edge_mismatch(_core.coersu_segment(rgb, **PARAMS)[2], truth, tol_px=1)

    def reference():
        return ref.edge_mismatch(ref.segment(rgb, **PARAMS)[2], truth, tol_px=1)

    return Case(
        cpp=cpp,
        reference=reference,
        peer=lambda: _peer(rgb, truth),
        note=f"{n} objects, error {err} px (peer's {_peer(rgb, truth)}); {note}",
        input_bytes=rgb.nbytes + truth.nbytes,
    )


@entry("coersu_region_moments_640x480")
def _moments() -> Case:
    """Eqs. 2-5 and 7 for eight labelled objects; peer: cv2.moments + HuMoments per label."""
    from camproj.reference import coersu as ref

    rgb, _, labels = _scene(1)
    note = _one_opencv_thread()
    m = _core.coersu_region_moments(labels, 8, rgb)
    assert np.allclose(m, ref.region_moments(labels, 8, rgb), rtol=1e-12, atol=1e-12)

    def peer():
        out = []
        for i in range(1, 9):
            mask = (labels == i).astype(np.uint8)
            cm = cv2.moments(mask, binaryImage=True)
            out.append((cv2.HuMoments(cm)[:2], cv2.mean(rgb, mask)))
        return out

    return Case(
        cpp=lambda: _core.coersu_region_moments(labels, 8, rgb),
        reference=lambda: ref.region_moments(labels, 8, rgb),
        peer=peer,
        note=f"8 labels, {int((labels > 0).sum())} px; {note}",
        input_bytes=labels.nbytes + rgb.nbytes,
    )
