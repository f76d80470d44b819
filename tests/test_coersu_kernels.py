"""COERSU's C++ kernels against their numpy twin and OpenCV (seed 002, Sec. 3.1-3.2, 3.6)."""

import cv2
import numpy as np
import pytest

from camproj import _core
from camproj.reference import coersu as ref


def synthetic_scene(seed, h=120, w=160):
    """A beige table with a brightness ramp, coloured ellipses and rectangles, noise."""
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, 3), np.float64)
    img[:] = np.array([184, 168, 143])
    img *= np.linspace(0.9, 1.1, w)[None, :, None]
    img = img.astype(np.uint8)
    for k in range(4):
        colour = tuple(int(v) for v in rng.integers(20, 240, 3))
        c = (int(rng.integers(20, w - 20)), int(rng.integers(20, h - 20)))
        if k % 2:
            ax = (int(rng.integers(5, 25)), int(rng.integers(3, 10)))
            cv2.ellipse(img, c, ax, float(rng.uniform(0, 180)), 0, 360, colour, -1)
        else:
            cv2.rectangle(img, c, (c[0] + int(rng.integers(4, 18)), c[1] + 9), colour, -1)
    noisy = img.astype(np.float64) + rng.normal(0, 2.0, img.shape)
    return np.clip(np.round(noisy), 0, 255).astype(np.uint8)


PARAMS = [
    {},
    {"zoom": 2, "sigma_px": 0.7, "edge_low": 10, "edge_high": 40, "grow_px": 2},
    {"zoom": 3, "sigma_px": 2.2, "color_tol": 3.0, "min_area_px": 10, "sat_gate": 0.3},
    {"sigma_px": 0.0, "edge_low": 80, "edge_high": 30, "bg_tol": 10.0, "grow_px": 0},
]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("params", PARAMS)
def test_segment_equals_twin(seed, params):
    rgb = synthetic_scene(seed)
    labels, n, edges = _core.coersu_segment(rgb, **params)
    rl, rn, re = ref.segment(rgb, **params)
    assert n == rn
    np.testing.assert_array_equal(labels, rl)
    np.testing.assert_array_equal(edges, re)
    np.testing.assert_array_equal(edges, _core.coersu_label_edges(labels))


def test_segment_finds_the_objects():
    rgb = np.full((100, 140, 3), (184, 168, 143), np.uint8)
    cv2.circle(rgb, (40, 50), 15, (200, 30, 30), -1)
    cv2.rectangle(rgb, (80, 30), (120, 45), (30, 60, 200), -1)
    labels, n, _ = _core.coersu_segment(rgb)
    assert n == 2
    # numbered in raster order of the first pixel: the rectangle (row 30) before the disc
    assert labels[37, 100] == 1 and labels[50, 40] == 2 and labels[5, 5] == 0
    # the untuned defaults leave the disc short of the edge band's outer pixels
    # (grow_px = 1 of a band about 3 px wide): a radius between 12.5 and 16 px
    assert np.pi * 12.5**2 < np.count_nonzero(labels == 2) < np.pi * 16**2


@pytest.mark.parametrize("tol", [0, 1, 2])
def test_edge_mismatch_equals_twin_and_counts(tol):
    rng = np.random.default_rng(3)
    a = (rng.uniform(size=(60, 80)) < 0.05).astype(np.uint8)
    b = (rng.uniform(size=(60, 80)) < 0.05).astype(np.uint8)
    assert _core.coersu_edge_mismatch(a, b, tol_px=tol) == ref.edge_mismatch(a, b, tol_px=tol)
    if tol == 0:
        assert _core.coersu_edge_mismatch(a, b, tol_px=0) == np.count_nonzero(a != b)


def test_edge_mismatch_tolerance():
    t = np.zeros((20, 20), np.uint8)
    t[10, 3:17] = 1
    shifted = np.roll(t, 1, axis=0)
    assert _core.coersu_edge_mismatch(shifted, t, tol_px=1) == 0
    assert _core.coersu_edge_mismatch(shifted, t, tol_px=0) == 28
    far = np.roll(t, 3, axis=0)
    assert _core.coersu_edge_mismatch(far, t, tol_px=2) == 28
    assert _core.coersu_edge_mismatch(t, t, tol_px=0) == 0


def _labels_and_rgb(seed):
    rgb = synthetic_scene(seed, 140, 180)
    labels = np.zeros(rgb.shape[:2], np.int32)
    cv2.ellipse(labels, (60, 70), (40, 12), 30.0, 0, 360, 1, -1)
    cv2.rectangle(labels, (120, 20), (150, 110), 2, -1)
    cv2.circle(labels, (130, 120), 9, 3, -1)
    labels[0:3, 0:5] = 4  # at the image border
    return labels, rgb


@pytest.mark.parametrize("seed", [0, 1])
def test_moments_equal_twin_and_opencv(seed):
    labels, rgb = _labels_and_rgb(seed)
    m = _core.coersu_region_moments(labels, 5, rgb)
    r = ref.region_moments(labels, 5, rgb)
    np.testing.assert_allclose(m, r, rtol=1e-12, atol=1e-12)
    assert np.all(m[4] == 0)  # label 5 is empty
    for lab in range(1, 5):
        mask = (labels == lab).astype(np.uint8)
        cm = cv2.moments(mask, binaryImage=True)
        row = m[lab - 1]
        got = dict(zip(ref.MOMENT_COLUMNS, row))
        # OpenCV forms the central moments from the raw ones: cancellation leaves it an
        # absolute error of about 1e-12 of the second moments' size
        scale = {"m": cm["m10"] + cm["m01"], "u": cm["mu20"] + cm["mu02"]}
        scale["n"] = cm["nu20"] + cm["nu02"]
        for k in ("m00", "m10", "m01", "mu20", "mu11", "mu02", "nu20", "nu11", "nu02"):
            tol = 1e-9 * scale[k[1] if k[0] == "m" and k[1] == "u" else k[0]]
            assert got[k] == pytest.approx(cm[k], rel=1e-9, abs=tol), k
        hu = cv2.HuMoments(cm).ravel()
        assert got["A"] == pytest.approx(hu[0], rel=1e-9)  # Eq. 2 = Hu's phi1
        assert got["B"] == pytest.approx(hu[1], rel=1e-9, abs=1e-15)  # Eq. 3 = phi2
        theta = 0.5 * np.arctan2(2 * cm["mu11"], cm["mu20"] - cm["mu02"])
        if got["B"] > 1e-6:  # a disc has no principal axis: atan2 of two rounding errors
            assert got["theta_rad"] == pytest.approx(theta, abs=1e-9)
        np.testing.assert_allclose(row[14:], rgb[labels == lab].mean(axis=0), rtol=1e-12)


def test_moments_perimeter_and_axis():
    labels = np.zeros((30, 40), np.int32)
    labels[5:15, 10:30] = 1  # 10 x 20 rectangle
    m = _core.coersu_region_moments(labels, 1, np.zeros((30, 40, 3), np.uint8))[0]
    assert m[12] == 2 * (10 + 20) and m[13] == 200
    assert m[11] == pytest.approx(0.0)  # long axis along x
    assert _core.coersu_region_moments(labels.T.copy(), 1, np.zeros((40, 30, 3), np.uint8))[0][
        11
    ] == pytest.approx(np.pi / 2)


def test_bad_input_raises():
    rgb = synthetic_scene(0)
    with pytest.raises(TypeError, match="rgb"):
        _core.coersu_segment(rgb.astype(np.float32))
    with pytest.raises(ValueError, match="rgb"):
        _core.coersu_segment(rgb[:, :, :2].copy())
    with pytest.raises(ValueError, match="zoom"):
        _core.coersu_segment(rgb, zoom=0)
    with pytest.raises(ValueError, match="sigma_px"):
        _core.coersu_segment(rgb, sigma_px=float("nan"))
    with pytest.raises(ValueError, match="sat_gate"):
        _core.coersu_segment(rgb, sat_gate=1.5)
    with pytest.raises(ValueError, match="min_area_px"):
        ref.segment(rgb, min_area_px=0)
    with pytest.raises(ValueError, match="truth"):
        _core.coersu_edge_mismatch(np.zeros((4, 4), np.uint8), np.zeros((4, 5), np.uint8))
    with pytest.raises(ValueError, match="tol_px"):
        _core.coersu_edge_mismatch(
            np.zeros((4, 4), np.uint8), np.zeros((4, 4), np.uint8), tol_px=-1
        )
    labels = np.full((4, 4), 3, np.int32)
    with pytest.raises(ValueError, match="labels"):
        _core.coersu_region_moments(labels, 2, np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(ValueError, match="rgb"):
        _core.coersu_region_moments(labels, 3, np.zeros((4, 5, 3), np.uint8))
