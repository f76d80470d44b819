"""The servo's pose estimator (python/camproj/servo/pose.py) against the one of before
issue #18 (camproj.servo.pose_before: cv2.solvePnP, the 4x4 helpers), and its C++ PnP
refinement (cpp/include/camproj/pnp.hpp) against OpenCV's solvePnP."""

import cv2
import numpy as np
import pytest

from camproj import _core
from camproj.frames import make_T, nearest_rotation
from camproj.servo import pose_before as ref
from camproj.servo.pose import PoseEstimator

# the four dots on the table 0.9 m in front of the Kinect (the world frame)
SQUARE = np.array([[0.1, -0.03, 0.9], [0.16, -0.03, 0.9], [0.16, 0.03, 0.9], [0.1, 0.03, 0.9]])
K = np.array([[458.0, 0.0, 319.1], [0.0, 457.7, 239.6], [0.0, 0.0, 1.0]])
DIST = np.array([0.066, 0.023, 0.001, -0.002, 0.004])


def _look_at(eye, target):
    """T_w_c of a camera at ``eye`` looking at ``target`` (z forward, y down)."""
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return make_T(np.column_stack([x, np.cross(z, x), z]), eye)


def _servo_run(seed, steps=12):
    """A camera descending on the square: (px, T_a_c) per step, the arm's frame fixed,
    the points seen with 0.2 px noise."""
    rng = np.random.default_rng(seed)
    T_w_a = make_T(cv2.Rodrigues(rng.normal(0, 0.2, 3))[0], rng.normal(0, 0.3, 3))
    centre = SQUARE.mean(axis=0)
    out = []
    for k in range(steps):
        eye = centre + np.array([-0.25, 0.05, -0.45]) * (1 - 0.05 * k) + rng.normal(0, 0.01, 3)
        T_w_c = _look_at(eye, centre + rng.normal(0, 0.01, 3))
        T_c_w = np.linalg.inv(T_w_c)
        rv = cv2.Rodrigues(T_c_w[:3, :3])[0]
        px, _ = cv2.projectPoints(SQUARE, rv, T_c_w[:3, 3], K, DIST)
        px = px.reshape(-1, 2) + rng.normal(0, 0.2, (4, 2))
        out.append((px, np.linalg.inv(T_w_a) @ T_w_c))
    return out


@pytest.mark.parametrize("seed", range(4))
def test_the_estimator_gives_the_poses_of_before(seed):
    """The same poses to OpenCV's stopping slack: its LM stops at a relative change of the
    parameters of FLT_EPSILON, short of the minimum (by up to 5e-5 in R on a small
    target, test_refine_pose_reaches_opencvs_minimum), ours at a step of 1e-12."""
    new, old = PoseEstimator(SQUARE, K, DIST), ref.PoseEstimator(SQUARE, K, DIST)
    worst = 0.0
    for px, T_a_c in _servo_run(seed):
        a, b = new.update(px, T_a_c), old.update(px, T_a_c)
        worst = max(worst, float(np.abs(a - b).max()))
        assert np.abs(new.last_pnp - old.last_pnp).max() < 2e-4
    assert worst < 1e-4  # rotation elements and metres


def test_the_cv2_fallback_for_other_distortion_models_gives_the_poses_of_before():
    dist8 = np.append(DIST, [0.0, 0.0, 0.0])  # the rational model: not refine_pose's
    new, old = PoseEstimator(SQUARE, K, dist8), ref.PoseEstimator(SQUARE, K, dist8)
    for px, T_a_c in _servo_run(5, steps=4):
        # cv2.solvePnP on both sides, from priors 1e-16 apart (Eigen's SVD for the nearest
        # rotation, LAPACK's before): OpenCV's LM stops 3e-8 apart (measured)
        np.testing.assert_allclose(new.update(px, T_a_c), old.update(px, T_a_c), atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_refine_pose_reaches_opencvs_minimum(seed):
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(-0.05, 0.05, (6, 2)), rng.uniform(-0.01, 0.01, 6)])
    R = cv2.Rodrigues(rng.normal(0, 0.4, 3))[0]
    t = np.array([0.02, -0.01, 0.5]) + rng.normal(0, 0.02, 3)
    px, _ = cv2.projectPoints(X, cv2.Rodrigues(R)[0], t, K, DIST)
    px = px.reshape(-1, 2) + rng.normal(0, 0.5, (6, 2))
    R0 = cv2.Rodrigues(rng.normal(0, 0.03, 3))[0] @ R  # a guess a few degrees off
    t0 = t + rng.normal(0, 0.01, 3)
    ok, Rf, tf, its, rms = _core.refine_pose(X, px, K, DIST, R0, t0)
    _, rv, tv = cv2.solvePnP(X, px, K, DIST, cv2.Rodrigues(R0)[0], t0.reshape(3, 1).copy(),
                             useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)  # fmt: skip
    Ro = cv2.Rodrigues(rv)[0]

    def cost(R, t):
        proj, _ = cv2.projectPoints(X, cv2.Rodrigues(R)[0], t, K, DIST)
        return float(((proj.reshape(-1, 2) - px) ** 2).sum())

    assert ok and its < 50
    # at least as low as OpenCV's (which stops short of the minimum), the same pose to
    # its stopping slack (measured: up to 5e-5 in R, seeds 0-4)
    assert cost(Rf, tf) <= cost(Ro, tv) * (1 + 1e-12)
    assert np.abs(Rf - Ro).max() < 2e-4 and np.abs(tf - tv.reshape(3)).max() < 2e-4
    assert rms == pytest.approx(np.sqrt(cost(Rf, tf) / len(X)), rel=1e-6)


def test_refine_pose_bad_input_raises():
    X, px = SQUARE.copy(), np.full((4, 2), 300.0)
    R0, t0 = np.eye(3), np.array([0.0, 0.0, 0.5])
    with pytest.raises(TypeError, match="points"):
        _core.refine_pose(X.astype(np.float32), px, K, DIST, R0, t0)
    with pytest.raises(ValueError, match="px"):
        _core.refine_pose(X, px[:3], K, DIST, R0, t0)
    with pytest.raises(ValueError, match="px"):
        _core.refine_pose(X[:2], px[:2], K, DIST, R0, t0)
    with pytest.raises(ValueError, match="dist"):
        _core.refine_pose(X, px, K, DIST[:4], R0, t0)
    with pytest.raises(ValueError, match="K"):
        _core.refine_pose(X, px, np.eye(3) * 2, DIST, R0, t0)
    with pytest.raises(ValueError, match="px"):
        _core.refine_pose(X, np.full((4, 2), np.nan), K, DIST, R0, t0)
    with pytest.raises(ValueError, match="max_iterations"):
        _core.refine_pose(X, px, K, DIST, R0, t0, max_iterations=0)


def test_nearest_rotation_is_the_one_of_before_bit_for_bit():
    rng = np.random.default_rng(0)
    for _ in range(50):
        M = rng.normal(size=(3, 3))
        np.testing.assert_array_equal(nearest_rotation(M), ref.nearest_rotation(M))
