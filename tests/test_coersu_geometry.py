"""COERSU's coarse camera, Eq. 6, the two-height relative alignment (seed 002, Secs.
3.3-3.4, Fig. 8) and the principal-axis yaw (Sec. 3.6, Eq. 7): synthetic geometry."""

import cv2
import numpy as np
import pytest

from camproj import _core
from camproj.coersu import geometry as geo
from camproj.coersu import orientation as ori
from camproj.frames import look_at
from camproj.rig.protocols import Intrinsics

K = Intrinsics.from_hfov(640, 480, 62.0).K
T_TRUE = look_at(np.array([0.0, -0.55, 0.80]), np.array([0.0, -0.12, 0.0]))


def cameras(seed, err_m=0.03, err_deg=2.0):
    true = geo.CoarseCamera(K, T_TRUE)
    belief = geo.CoarseCamera(K, geo.rough_pose(T_TRUE, err_m, err_deg, seed))
    return true, belief


def test_rough_pose_has_the_stated_error():
    for seed in range(5):
        T = geo.rough_pose(T_TRUE, 0.03, 2.0, seed)
        assert np.linalg.norm(T[:3, 3] - T_TRUE[:3, 3]) == pytest.approx(0.03)
        c = (np.trace(T[:3, :3] @ T_TRUE[:3, :3].T) - 1) / 2
        assert np.degrees(np.arccos(np.clip(c, -1, 1))) == pytest.approx(2.0, abs=1e-9)
    assert np.array_equal(geo.rough_pose(T_TRUE, 0.03, 2, 1), geo.rough_pose(T_TRUE, 0.03, 2, 1))


def test_homography_inverts_the_projection():
    _, belief = cameras(0)
    rng = np.random.default_rng(0)
    for h in (0.0, 0.03, 0.25):
        P = np.column_stack([rng.uniform(-0.3, 0.3, 20), rng.uniform(-0.3, 0.2, 20)])
        P = np.column_stack([P, np.full(20, h)])
        np.testing.assert_allclose(belief.map_pixels(belief.project(P), h), P, atol=1e-9)


def test_distance_eq6():
    assert geo.distance_eq6([0, 0, 0], [3, 4, 12]) == pytest.approx(13.0)


def _servo(true, belief, target_px, h, start_xy, tol_px=0.02):
    """Servo the tool point on the plane z = h until its true image is on target_px."""
    xy = np.array(start_xy, float)
    for _ in range(50):
        tool_px = true.project([[xy[0], xy[1], h]])[0]
        if np.linalg.norm(tool_px - target_px) < tol_px:
            return np.array([xy[0], xy[1], h])
        xy = xy + geo.relative_step(belief, tool_px, target_px, h)
    raise AssertionError("the relative servo did not converge")


@pytest.mark.parametrize("seed", range(6))
def test_two_height_alignment_recovers_the_target(seed):
    true, belief = cameras(seed)
    rng = np.random.default_rng(seed)
    h_T = 0.02  # the object's centroid height (table z = 0)
    M = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.25, 0.2), h_T])
    target_px = true.project([M])[0]
    coarse = belief.map_pixels([target_px], h_T)[0]
    assert np.linalg.norm(coarse[:2] - M[:2]) > 0.01  # the coarse model is centimetres off
    h1, h2 = 0.25, 0.12
    P1 = _servo(true, belief, target_px, h1, coarse[:2])
    P2 = _servo(true, belief, target_px, h2, P1[:2])
    # P1 and P2 are not above the target: the ray leans by the view angle alpha
    assert np.linalg.norm(P2[:2] - M[:2]) > 0.02
    out = geo.two_height_target(P1, P2, h_T)
    assert np.linalg.norm(out["target"] - M) < 1e-3  # millimetres
    assert np.linalg.norm(out["d"]) == pytest.approx(out["d_norm_m"], rel=1e-9)
    # alpha: the angle of the true camera ray through M from the vertical
    ray = M - T_TRUE[:3, 3]
    alpha = np.degrees(np.arctan2(np.linalg.norm(ray[:2]), -ray[2]))
    assert out["alpha_deg"] == pytest.approx(alpha, abs=0.1)


def _stopped_servo(true, belief, target_px, h, start_xy, tol_px):
    """The servo as the pick runs it: stop once the image error is below ``tol_px``;
    (stopped tool point, its image)."""
    xy = np.array(start_xy, float)
    for _ in range(50):
        tool_px = true.project([[xy[0], xy[1], h]])[0]
        if np.linalg.norm(tool_px - target_px) < tol_px:
            return np.array([xy[0], xy[1], h]), tool_px
        # a real arm does not land exactly where it is sent: 0.7 of each step
        xy = xy + 0.7 * geo.relative_step(belief, tool_px, target_px, h)
    raise AssertionError("the relative servo did not converge")


@pytest.mark.parametrize("seed", range(4))
def test_the_step_left_at_the_stop_removes_the_stopping_rules_residual(seed):
    true, belief = cameras(seed)
    rng = np.random.default_rng(100 + seed)
    h_T = 0.02
    M = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.25, 0.2), h_T])
    target_px = true.project([M])[0]
    coarse = belief.map_pixels([target_px], h_T)[0]
    h1, h2 = 0.18, 0.08  # the pick's heights: the line's point at h_T extrapolates P2
    S1, px1 = _stopped_servo(true, belief, target_px, h1, coarse[:2], 1.5)
    S2, px2 = _stopped_servo(true, belief, target_px, h2, S1[:2], 1.5)
    A1 = geo.aligned_point(belief, S1, px1, target_px)
    A2 = geo.aligned_point(belief, S2, px2, target_px)
    assert A1[2] == h1 and A2[2] == h2
    stopped = np.linalg.norm(geo.two_height_target(S1, S2, h_T)["target"][:2] - M[:2])
    aligned = np.linalg.norm(geo.two_height_target(A1, A2, h_T)["target"][:2] - M[:2])
    # the aligned points are on the true ray through M (to the coarse model's first order)
    for A in (A1, A2):
        assert np.linalg.norm(true.project([A])[0] - target_px) < 0.25
    # measured: stopped 3.3-5.1 mm off, aligned 0.1-0.3 mm (seeds 0-3)
    assert aligned < 0.5e-3 and stopped > 2e-3


def test_two_height_needs_two_heights():
    with pytest.raises(ValueError, match="heights"):
        geo.two_height_target([0, 0, 0.2], [0.01, 0, 0.2], 0.0)


def _ellipse_labels(cam, centre, yaw_deg, a=0.08, b=0.015, h=0.01):
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    pts = np.column_stack(
        [centre[0] + a * np.cos(t) * c - b * np.sin(t) * s,
         centre[1] + a * np.cos(t) * s + b * np.sin(t) * c, np.full(t.size, h)]
    )  # fmt: skip
    px = cam.project(pts)
    labels = np.zeros((480, 640), np.int32)
    cv2.fillPoly(labels, [np.round(px * 16).astype(np.int32)], 1, shift=4)
    return labels


@pytest.mark.parametrize("yaw", [-75.0, -30.0, 0.0, 20.0, 60.0, 89.0])
def test_table_yaw_of_an_elongated_object(yaw):
    true, belief = cameras(3)
    labels = _ellipse_labels(true, (0.1, 0.05), yaw)
    m = _core.coersu_region_moments(labels, 1, np.zeros((480, 640, 3), np.uint8))[0]
    c, theta = ori.principal_axis(m)
    got = ori.table_yaw_deg(true, c, theta, 0.01)
    assert abs(ori.fold_axis_deg(got - yaw)) < 0.5
    # through the believed pose (3 cm, 2 deg off) the yaw stays within 2 degrees
    assert abs(ori.fold_axis_deg(ori.table_yaw_deg(belief, c, theta, 0.01) - yaw)) < 2.0
    assert abs(ori.fold_axis_deg(ori.finger_yaw_deg(got) - got)) == pytest.approx(90.0)


def test_fold_axis():
    assert ori.fold_axis_deg(90.0) == 90.0
    assert ori.fold_axis_deg(-90.0) == 90.0
    assert ori.fold_axis_deg(135.0) == -45.0
    assert ori.fold_axis_deg(-180.0) == 0.0


def test_touch_verification():
    from camproj.coersu.verify import touched_target

    assert touched_target(0.030, 0.0)  # an egg's top: grasp
    assert not touched_target(0.001, 0.0)  # the table: missed, servo again
    assert not touched_target(0.7519, 0.75, threshold_m=0.005)
    with pytest.raises(ValueError, match="touch_z_m"):
        touched_target(float("nan"), 0.0)


def _arc_labels(cam, xy, yaw_deg, h=0.017, R=0.12, length=0.19, width=0.034):
    """A banana-like band on the plane z = h: an arc of radius R, ``length`` along its chord
    direction (the object's x axis, turned by ``yaw_deg``), ``width`` across, at ``xy``."""
    a = np.linspace(-length / (2 * R), length / (2 * R), 60)
    centre = np.stack([R * np.sin(a), R * (1 - np.cos(a))], axis=1)
    normal = np.stack([-np.sin(a), np.cos(a)], axis=1)
    ring = np.vstack([centre + 0.5 * width * normal, (centre - 0.5 * width * normal)[::-1]])
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    ring = ring @ np.array([[c, s], [-s, c]]) + np.asarray(xy)
    px = cam.project(np.c_[ring, np.full(len(ring), h)])
    labels = np.zeros((480, 640), np.int32)
    cv2.fillPoly(labels, [np.round(px * 16).astype(np.int32)], 1, shift=4)
    return labels


def test_centre_line_yaw_of_a_curved_object():
    """A curved band on the table seen by the oblique camera: the image axis of Eq. 7
    mapped onto the table is turned by the perspective (the bow is part of the second
    moments); the centre line mapped onto the table is not. A straight band: the same
    yaw both ways."""
    true, _ = cameras(3)
    img_err, cl_err = [], []
    for xy in ((0.0, -0.1), (-0.25, 0.1), (0.3, -0.2)):
        for yaw in (-60.0, -25.0, 30.0, 70.0, 150.0):
            labels = _arc_labels(true, xy, yaw)
            m = _core.coersu_region_moments(labels, 1, np.zeros((480, 640, 3), np.uint8))[0]
            c, theta = ori.principal_axis(m)
            line = ori.centre_line(labels == 1)
            img_err.append(abs(ori.fold_axis_deg(ori.table_yaw_deg(true, c, theta, 0.017) - yaw)))
            got = ori.table_yaw_deg(true, c, theta, 0.017, centre_line_px=line)
            cl_err.append(abs(ori.fold_axis_deg(got - yaw)))
    assert max(img_err) > 1.0  # the perspective's turn of the image moments
    assert max(cl_err) < 1.0 and np.mean(cl_err) < 0.5 * np.mean(img_err)
    straight = _ellipse_labels(true, (0.1, 0.02), 35.0)
    m = _core.coersu_region_moments(straight, 1, np.zeros((480, 640, 3), np.uint8))[0]
    c, theta = ori.principal_axis(m)
    line = ori.centre_line(straight == 1)
    assert line[:, 2].sum() == (straight == 1).sum()  # every pixel in one cross-section
    a = ori.table_yaw_deg(true, c, theta, 0.01)
    assert ori.table_yaw_deg(true, c, theta, 0.01, centre_line_px=line) == pytest.approx(a, abs=0.1)
    assert ori.centre_line(np.zeros((4, 4), bool)).shape == (0, 3)
