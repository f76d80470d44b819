"""Hole filling of recorded depth (cpp/include/camproj/holes.hpp) against its numpy twin
(camproj.reference.holes): the same holes filled, the depths within 1 µm (the twin solves
its 3x3 systems with LAPACK, the kernel by its own elimination: rounding only), every
other pixel bit for bit; on a simulated Kinect frame of the default scene with a recorded
frame's defects (the depth-only path's input: mm depth, flying pixels removed) and on the
synthetic defective table. Bad input raises the same errors from both."""

import numpy as np
import pytest

from camproj import _core
from camproj.reference import holes as ref
from camproj.reference import plane as ref_plane

KERNELS = [_core.fill_surface_holes, ref.fill_surface_holes]
FILL_ATOL_M = 1e-6


@pytest.fixture(scope="module")
def kinect_with_holes():
    """The default scene's blanked Kinect frame, recorded (mm), through RealDefects, with
    the flying pixels removed: what fill_surface_holes gets on the depth-only path."""
    from camproj.perception.live import capture_blanked
    from camproj.recorded.io import as_recorded
    from camproj.scenes import default_scene_path
    from camproj.sim.defects import RealDefects
    from camproj.sim.rig import SimRig
    from camproj.sim.scene import load_scene

    with SimRig(load_scene(default_scene_path())) as rig:
        frame = as_recorded(capture_blanked(rig))
    bad = RealDefects().apply(frame, np.random.default_rng([0, 7]))
    return _core.remove_flying_pixels(np.ascontiguousarray(bad.depth_m, dtype=np.float32))


def _assert_same_fills(z, **kw):
    a = _core.fill_surface_holes(z, **kw)
    b = ref.fill_surface_holes(z, **kw)
    assert a.dtype == np.float32 and a.shape == z.shape
    hole = z <= 0
    np.testing.assert_array_equal(a[~hole], z[~hole])  # readings (and NaN) untouched
    np.testing.assert_array_equal(a[hole] > 0, b[hole] > 0)  # the same holes filled
    np.testing.assert_allclose(a[hole], b[hole], rtol=0, atol=FILL_ATOL_M)
    return int(np.count_nonzero(hole & (a > 0))), int(np.count_nonzero(hole))


def test_kinect_frame_fills_equal_the_twin(kinect_with_holes):
    filled, holes = _assert_same_fills(kinect_with_holes)
    assert 0 < filled < holes  # some holes filled, the shadows beside depth jumps not


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("kw", [{}, dict(max_hole_px=4, hole_fit_rms_m=0.002)])
def test_defective_table_fills_equal_the_twin(seed, kw):
    z = _core.remove_flying_pixels(ref_plane.defective_table_depth(seed))
    filled, holes = _assert_same_fills(z, **kw)
    assert 0 < filled < holes


def test_nan_is_neither_hole_nor_reading():
    z = np.full((40, 50), 1.0, np.float32)
    z[10:14, 10:14] = 0  # a hole in a flat surface: filled
    z[25:29, 30:34] = 0  # the same, with a NaN on its rim: not on the rim, still filled
    z[24, 29] = np.nan
    z[5, 40] = np.nan  # alone: stays NaN
    for kernel in KERNELS:
        out = kernel(z)
        np.testing.assert_allclose(out[10:14, 10:14], 1.0, atol=1e-6)
        np.testing.assert_allclose(out[25:29, 30:34], 1.0, atol=1e-6)
        assert np.isnan(out[24, 29]) and np.isnan(out[5, 40])
    _assert_same_fills(z)


def test_a_hole_on_the_border_or_too_big_or_across_a_jump_stays():
    z = np.full((60, 80), 1.0, np.float32)
    z[:, 40:] = 0.7  # a step of 30 cm
    z[0:5, 10:15] = 0  # touches the top border
    z[20:30, 15:25] = 0  # 100 px
    z[45:50, 37:43] = 0  # across the step
    for kernel in KERNELS:
        assert np.all(kernel(z)[0:5, 10:15] == 0)
        assert np.all(kernel(z)[45:50, 37:43] == 0)
        assert np.all(kernel(z, max_hole_px=99)[20:30, 15:25] == 0)
        np.testing.assert_allclose(kernel(z, max_hole_px=100)[20:30, 15:25], 1.0, atol=1e-6)
    _assert_same_fills(z)


@pytest.mark.parametrize("kernel", KERNELS)
def test_no_holes_and_empty_frames(kernel):
    z = np.full((7, 9), 2.0, np.float32)
    np.testing.assert_array_equal(kernel(z), z)
    assert kernel(np.zeros((0, 5), np.float32)).shape == (0, 5)
    np.testing.assert_array_equal(kernel(np.zeros((6, 6), np.float32)), 0)  # one border hole


@pytest.mark.parametrize("kernel", KERNELS)
def test_bad_input_raises(kernel):
    z = np.ones((8, 8), np.float32)
    with pytest.raises(TypeError, match="depth_m"):
        kernel(z.astype(np.float64))
    with pytest.raises(TypeError, match="depth_m"):
        kernel(z.tolist())
    with pytest.raises(ValueError, match="depth_m"):
        kernel(np.ones((2, 8, 8), np.float32))
    with pytest.raises(ValueError, match="depth_m"):
        kernel(np.ones((8, 16), np.float32)[:, ::2])
    inf = z.copy()
    inf[3, 3] = np.inf
    with pytest.raises(ValueError, match="depth_m"):
        kernel(inf)
    with pytest.raises(ValueError, match="max_hole_px"):
        kernel(z, max_hole_px=-1)
    with pytest.raises(ValueError, match="hole_fit_rms_m"):
        kernel(z, hole_fit_rms_m=float("nan"))
    with pytest.raises(ValueError, match="hole_fit_rms_m"):
        kernel(z, hole_fit_rms_m=-0.1)
