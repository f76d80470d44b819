"""The grasping stage end to end (seed Sec. 4, 5.3) and its pieces: dot refinement, the
pose estimator, the start poses, named failures with the arm stopped."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from camproj.frames import inv_T, look_at, make_T, rotation_angle_deg
from camproj.scenes import default_scene_path
from camproj.servo.dots import snap_to_dots
from camproj.servo.loop import approach_start, servo_to_goal
from camproj.servo.motion import ArmMotion, within_rate_limits
from camproj.servo.params import DEFAULT
from camproj.servo.pose import PoseEstimator
from camproj.sim.scene import load_scene

Z_TABLE = -0.8
K = np.array([[457.0, 0, 320.0], [0, 457.0, 240.0], [0, 0, 1]])


def _dots(px, shape=(480, 640), sigma=2.5):
    ys, xs = np.mgrid[0 : shape[0], 0 : shape[1]]
    img = np.zeros(shape)
    for x, y in px:
        img += 200 * np.exp(-((xs - x) ** 2 + (ys - y) ** 2) / (2 * sigma**2))
    return np.clip(img + 30, 0, 255).astype(np.uint8)


def test_joint_rates_over_their_limits_are_scaled_as_a_whole_not_clipped_per_joint():
    vmax = np.array([2.175] * 4 + [2.61] * 3)
    inside = np.array([0.5, -1.0, 0.2, 2.0, -2.5, 0.0, 1.0])
    np.testing.assert_array_equal(within_rate_limits(inside, vmax), inside)
    # a hand turn about the tool point: large, opposite rates on several joints
    over = np.array([4.0, -1.0, 0.5, -6.0, 3.0, 0.2, 5.2])
    sent = within_rate_limits(over, vmax)
    assert np.max(np.abs(sent) / vmax) == pytest.approx(1.0)
    # the same direction (clipping each joint would have changed it)
    cos = sent @ over / (np.linalg.norm(sent) * np.linalg.norm(over))
    assert cos == pytest.approx(1.0)
    clipped = np.clip(over, -vmax, vmax)
    assert clipped @ over / (np.linalg.norm(clipped) * np.linalg.norm(over)) < 0.99


def test_snap_to_dots_finds_the_dot_centres():
    true = np.array([[100.3, 200.7], [320.5, 240.2], [500.9, 80.4], [410.0, 400.6]])
    lit, dark = _dots(true), np.full((480, 640), 30, np.uint8)
    start = true + [[3.0, -2.0], [-2.5, 2.5], [2.0, 3.0], [-3.0, -1.0]]
    got = snap_to_dots(lit, dark, start)
    assert np.abs(got - true).max() < 0.15
    assert np.abs(start - true).max() > 2.0  # the test moved them


def _scene_points():
    # an arrow's a, b, c, d on a table plane z = -0.8 of a Kinect-like frame (whose origin
    # is above the table, as the estimator's choice of PnP pose assumes)
    a_b_c_d = [[0.0, 0.0, 0.0], [0.0, 0.14, 0.0], [-0.035, 0.06, 0.0], [0.035, 0.06, 0.0]]
    return np.array(a_b_c_d) + [0.0, 0.0, Z_TABLE]


def _project(T_w_c, X):
    Xc = (inv_T(T_w_c) @ np.column_stack([X, np.ones(len(X))]).T).T[:, :3]
    return (K @ (Xc / Xc[:, 2:3]).T).T[:, :2]


def test_pose_estimator_with_exact_points_gives_the_pose_and_smooths_noise():
    X = _scene_points()
    T_w_a = make_T(cv2.Rodrigues(np.array([0.1, -0.2, 0.3]))[0], [0.3, -0.2, 0.5])  # arm base
    rng = np.random.default_rng(3)
    est, raw_err, fused_err = PoseEstimator(X, K, np.zeros(5)), [], []
    for k in range(40):
        eye = np.array([0.05 * np.sin(k / 7), 0.07, Z_TABLE + 0.45 - 0.005 * k])
        T_w_c = look_at(eye, [0.0, 0.07, Z_TABLE], up=(0, 1, 0))
        T_a_c = inv_T(T_w_a) @ T_w_c
        px = _project(T_w_c, X) + rng.normal(0, 0.5, (4, 2))
        got = est.update(px, T_a_c)
        if k >= 10:
            fused_err.append(np.linalg.norm(got[:3, 3] - T_w_c[:3, 3]))
            raw_err.append(np.linalg.norm(est.last_pnp[:3, 3] - T_w_c[:3, 3]))
    assert np.mean(fused_err) < 0.5 * np.mean(raw_err)
    exact = PoseEstimator(X, K, np.zeros(5))
    T_w_c = look_at([0.02, 0.05, Z_TABLE + 0.3], [0.0, 0.07, Z_TABLE], up=(0, 1, 0))
    got = exact.update(_project(T_w_c, X), inv_T(T_w_a) @ T_w_c)
    assert np.allclose(got, T_w_c, atol=1e-6)


def test_start_poses_back_off_and_perturb_reproducibly():
    T_goal = look_at([0.1, 0.0, 0.3], [0.1, 0.1, 0.0], up=(0, 1, 0))
    T0 = approach_start(T_goal, 0)
    d = inv_T(T_goal) @ T0
    assert np.allclose(d[:3, 3], [0, 0, -DEFAULT.start.backoff_m]) and np.allclose(
        d[:3, :3], np.eye(3)
    )
    T3 = approach_start(T_goal, 3)
    assert np.allclose(T3, approach_start(T_goal, 3))
    off = inv_T(T0) @ T3
    assert np.abs(off[:3, 3]).max() <= DEFAULT.start.shift_m + 1e-12
    assert 0 < rotation_angle_deg(off[:3, :3]) <= DEFAULT.start.roll_deg + 10.0
    assert not np.allclose(T3, approach_start(T_goal, 4))


@pytest.fixture(scope="module")
def hand_eye(calibration):
    from camproj.app.setup import hand_eye_cached

    return hand_eye_cached(load_scene(default_scene_path()), calibration[0])


def test_features_lost_stops_the_arm_with_a_named_failure(calibration, hand_eye):
    """The projector goes dark mid-servo: KLT loses the dots, the run ends with
    "features lost" and the arm is held still."""
    from camproj.feedback.bitmap import design_limits
    from camproj.perception.live import detect_live
    from camproj.sim.rig import SimRig

    cal = calibration[0]
    with SimRig(load_scene(default_scene_path())) as rig:
        frame, det = detect_live(rig, cal)
        obj = next(o for o in det.objects if o.number == 4)

        def dark_after_5(run):
            if len(run.steps) == 5:
                rig.projector.show = lambda bitmap: None  # nothing lights any more
                rig.projector.blank()

        motion = ArmMotion(rig, hand_eye)
        limits = design_limits(cal, frame.depth_m)
        run = servo_to_goal(rig, cal, hand_eye, obj, motion, limits=limits, on_step=dark_after_5)
        assert run.failure is not None and run.failure.startswith("features lost"), run.failure
        rig.wait(0.25)
        assert np.abs(rig.arm.joint_velocities()).max() < 0.02
