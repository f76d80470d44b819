"""The Kinect depth model: its statistics match what docs/rig.md says it does."""

import numpy as np
import pytest

from camproj.recorded.io import depth_to_png_mm
from camproj.sim.depth_model import KinectDepthModel


@pytest.mark.parametrize("z_m", [0.7, 1.0, 1.5, 2.5])
def test_noise_grows_with_z_squared_as_documented(z_m):
    model = KinectDepthModel(ir_shadow=False, edge_dropout=0.0)
    z = np.full((200, 300), z_m, dtype=np.float32)
    out = model.apply(z, np.random.default_rng(1)).astype(np.float64)
    assert np.all(out > 0)
    err = out - z_m
    sigma = float(model.sigma_m(z_m))
    step = float(model.quantisation_step_m(z_m))
    # Gaussian noise then uniform-like quantisation: variances add
    expected_std = np.sqrt(sigma**2 + step**2 / 12.0)
    assert abs(err.std() - expected_std) < 0.1 * expected_std
    assert abs(err.mean()) < 0.1 * expected_std + 1e-4
    # readings sit on the disparity grid
    fb = model.focal_px * model.baseline_m
    disparity_steps = 8 * fb / out
    assert np.allclose(disparity_steps, np.round(disparity_steps), atol=1e-3)


def test_noise_is_larger_far_away():
    model = KinectDepthModel(ir_shadow=False, edge_dropout=0.0)
    rng = np.random.default_rng(0)
    near = model.apply(np.full((100, 100), 0.8, np.float32), rng) - 0.8
    far = model.apply(np.full((100, 100), 2.4, np.float32), rng) - 2.4
    assert far.std() > 4 * near.std()


def test_out_of_range_and_invalid_give_no_reading():
    model = KinectDepthModel()
    z = np.array([[0.3, 0.0, np.nan, 5.0, 1.0, 1.0, 1.0, 1.0]], dtype=np.float32)
    out = model.apply(np.repeat(z, 4, axis=0), np.random.default_rng(0))
    assert np.all(out[:, :4] == 0)


def test_ir_shadow_band_left_of_a_near_object():
    model = KinectDepthModel(edge_dropout=0.0, sigma_a_m=0.0, sigma_b_per_m=0.0)
    z_bg, z_fg = 1.5, 1.0
    z = np.full((40, 300), z_bg, dtype=np.float32)
    z[:, 150:200] = z_fg
    out = model.apply(z, np.random.default_rng(0))
    fb = model.focal_px * model.baseline_m
    band = fb * (1.0 / z_fg - 1.0 / z_bg)  # about 14.5 px
    holes = np.where(out[20] == 0)[0]
    assert holes.size > 0
    assert holes.max() < 150 and holes.min() >= 150 - band - 1.5
    assert abs(holes.size - band) <= 2
    assert np.all(out[:, 150:200] > 0)  # the near object itself is seen
    assert np.all(out[:, 200:] > 0)  # nothing missing on its right


def test_edge_dropout_only_at_discontinuities():
    model = KinectDepthModel(ir_shadow=False, edge_dropout=1.0)
    z = np.full((50, 100), 1.2, dtype=np.float32)
    z[20:30, 40:60] = 0.9
    out = model.apply(z, np.random.default_rng(0))
    holes = out == 0
    assert holes[19:31, 39:61].any()
    inner = np.ones_like(holes)
    inner[17:33, 37:63] = False
    assert not holes[inner].any()


def test_seeded():
    model = KinectDepthModel()
    z = np.random.default_rng(5).uniform(0.8, 1.6, (60, 80)).astype(np.float32)
    a = model.apply(z, np.random.default_rng(7))
    b = model.apply(z, np.random.default_rng(7))
    c = model.apply(z, np.random.default_rng(8))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_png_millimetres():
    mm = depth_to_png_mm(np.array([[0.0, 1.2344, 0.9876, np.nan, 70.0]]))
    assert mm.dtype == np.uint16
    assert mm.tolist() == [[0, 1234, 988, 0, 65535]]
