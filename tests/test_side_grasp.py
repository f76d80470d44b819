"""The side grasp's motion (seed Fig. 18): its waypoints from the servo's end."""

import numpy as np

from camproj.frames import inv_T, make_T
from camproj.servo.approach import SIDE_BACKOFF_M, SIDE_RISE_M, side_grasp_height_m
from camproj.servo.deliver import side_waypoints


def _rot(axis, deg):
    import cv2

    return cv2.Rodrigues(np.radians(deg) * np.asarray(axis, dtype=float))[0]


def test_side_waypoints_turn_above_the_top_then_go_down_and_in_relative_to_the_servo():
    """Kinect frame tilted as a camera looks at a table; a 14 cm box at p; the servo's
    top-down goal 10 cm above its grasp; the side grasp as high as the top grasp, approach
    along the table. With the arm's frame known (T_a_w) the waypoints are the side poses
    mapped into it; with the servo off by a few mm, they move with the servo's end (only
    the difference is commanded)."""
    R_w_table = _rot([1, 0, 0], 150.0)
    n = R_w_table[:, 2]  # the table's normal, up
    p = np.array([0.1, -0.05, 0.9])  # footprint centre, Kinect frame
    h = 0.14
    x_down, d = -n, R_w_table[:, 0]  # approach along the table's x
    side = make_T(np.column_stack([x_down, np.cross(d, x_down), d]), p + side_grasp_height_m(h) * n)
    top = make_T(R_w_table @ np.diag([1.0, -1.0, -1.0]), p + (h - 0.035 + 0.10) * n)
    T_a_w = make_T(_rot([0, 0, 1], 30.0) @ R_w_table.T, [0.5, 0.2, 0.1])
    high, pre, grasp = side_waypoints(T_a_w @ top, top, side, n, h)
    np.testing.assert_allclose(grasp, T_a_w @ side, atol=1e-12)
    # pre: behind the grasp along the approach, same height; high: over the top by rise
    T_w = [inv_T(T_a_w) @ T for T in (high, pre, grasp)]
    np.testing.assert_allclose(T_w[1][:3, 3], side[:3, 3] - SIDE_BACKOFF_M * d, atol=1e-12)
    assert abs((T_w[0][:3, 3] - p) @ n - (h + SIDE_RISE_M)) < 1e-12  # over the top
    np.testing.assert_allclose(T_w[0][:3, :3], side[:3, :3], atol=1e-12)  # turned already
    assert abs(T_w[0][:3, 2] @ n) < 1e-12  # the approach horizontal
    # the servo ended 3 mm and 0.2 deg off its goal: the waypoints follow the tool
    off = make_T(_rot([0, 1, 0], 0.2), [0.003, 0.0, 0.0])
    moved = side_waypoints(T_a_w @ top @ off, top, side, n, h)
    for a, b in zip(moved, (high, pre, grasp)):
        np.testing.assert_allclose(a, T_a_w @ top @ off @ inv_T(top) @ inv_T(T_a_w) @ b,
                                   atol=1e-12)  # fmt: skip
        assert np.linalg.norm(a[:3, 3] - b[:3, 3]) > 0.001
