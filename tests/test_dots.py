"""The servo's re-centring on its dots (cpp/include/camproj/dots.hpp) against its numpy
twin (the code the servo ran before, one ``dot_centroid`` per point), bit for bit, and
its bad input."""

import numpy as np
import pytest

from camproj import _core
from camproj.reference import dots as ref
from camproj.servo.dots import recentre_on_dots
from camproj.servo.params import DEFAULT

KERNELS = [_core.recentre_on_dots, ref.recentre_on_dots]


def _dots_image(rng, n=4, H=240, W=320):
    """A textured grey table with n blurred dots of random sizes and levels, uint8."""
    v, u = np.mgrid[0:H, 0:W]
    img = 70 + 10 * np.sin(u / 7.0) + rng.normal(0, 3, (H, W))
    centres = rng.uniform([20, 20], [W - 20, H - 20], size=(n, 2))
    for (cx, cy), s, a in zip(centres, rng.uniform(1.5, 6, n), rng.uniform(30, 180, n)):
        img += a * np.exp(-0.5 * ((u - cx) ** 2 + (v - cy) ** 2) / s**2)
    return np.clip(np.round(img), 0, 255).astype(np.uint8), centres


@pytest.mark.parametrize("seed", range(6))
def test_cpp_equals_the_twin_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    img, centres = _dots_image(rng, n=6)
    # near the dots, some windows across the border or outside, radii 0..30, one NaN
    px = np.vstack([centres + rng.normal(0, 2.5, centres.shape), [[3.0, 100.0], [319.5, 5.0]],
                    rng.uniform(-10, 330, (4, 2))])  # fmt: skip
    px[-1] = np.nan
    r = rng.integers(0, 31, len(px)).astype(np.int32)
    r[:3] = [0, 1, 30]
    for min_peak in (0.0, 20.0, 90.0):
        a = _core.recentre_on_dots(img, px, r, min_peak=min_peak)
        b = ref.recentre_on_dots(img, px, r, min_peak=min_peak)
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:6], px[:6])  # the points moved


def test_the_servo_function_uses_the_kernel_and_finds_the_dot_centres():
    rng = np.random.default_rng(11)
    img, centres = _dots_image(rng, n=4)
    px = centres + rng.normal(0, 1.5, centres.shape)
    r_px = np.array([9.7, 12.2, 14.9, 10.0])  # truncated to int, as the servo's loop did
    a = recentre_on_dots(img, px, r_px, DEFAULT)
    b = recentre_on_dots(img, px, r_px, DEFAULT, kernel=ref.recentre_on_dots)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - centres).max() < 0.5


@pytest.mark.parametrize("fn", KERNELS)
def test_bad_input_raises(fn):
    img = np.zeros((20, 20), np.uint8)
    px = np.full((2, 2), 10.0)
    r = np.array([3, 3], np.int32)
    with pytest.raises(TypeError, match="img"):
        fn(img.astype(np.float32), px, r)
    with pytest.raises(ValueError, match="img"):
        fn(np.zeros((20, 20, 3), np.uint8), px, r)
    with pytest.raises(TypeError, match="px"):
        fn(img, px.astype(np.float32), r)
    with pytest.raises(ValueError, match="px"):
        fn(img, np.zeros((2, 3)), r)
    with pytest.raises(TypeError, match="radius_px"):
        fn(img, px, r.astype(np.int64))
    with pytest.raises(ValueError, match="radius_px"):
        fn(img, px, np.array([3], np.int32))
    with pytest.raises(ValueError, match="radius_px"):
        fn(img, px, np.array([3, -1], np.int32))
    with pytest.raises(ValueError, match="min_peak"):
        fn(img, px, r, min_peak=float("nan"))
