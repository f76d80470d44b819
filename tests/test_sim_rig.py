"""The simulated rig: settled scenes, and the projector's light where geometry says."""

import numpy as np
import pytest

from camproj.frames import inv_T, transform_points
from camproj.sim.rig import SimRig
from camproj.sim.scene import parse_scene

BOX = {"shape": "box", "size": [0.05, 0.05, 0.15], "rgba": [0.2, 0.6, 0.3, 1], "xy": [0.0, 0.02]}


@pytest.fixture(scope="module")
def box_rig():
    # the Kinect moved to the side (a scene override), where it sees the box's shadow
    camera = {"position_table": [-0.45, -0.55, 0.55], "target_table": [0.0, 0.0, 0.0]}
    scene = {"name": "one-box", "seed": 1, "objects": [BOX], "camera": camera}
    # ideal sensors: these tests hold the renders, the light and the arm's kinematics to
    # exact geometry (the realistic models are tested in tests/test_sensors.py)
    rig = SimRig(parse_scene(scene), sensors="ideal")
    yield rig
    rig.close()


def _rays_hit_box(points, target, lo, hi):
    """Does the segment from each point to ``target`` pass through the box [lo, hi]?"""
    d = target[None, :] - points
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo[None, :] - points) / d
        t2 = (hi[None, :] - points) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=1)
    return (tmax >= np.maximum(tmin, 1e-6)) & (tmin <= 1.0)


def _erode(mask, r):
    out = mask.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out &= np.roll(np.roll(mask, dy, 0), dx, 1)
    return out


def test_objects_settle_where_the_scene_puts_them(box_rig):
    (obj,) = box_rig.truth.objects()
    assert np.allclose(obj["position_table"][:2], BOX["xy"], atol=0.005)
    assert abs(obj["position_table"][2] - BOX["size"][2] / 2) < 0.003
    assert abs(obj["yaw_deg"]) < 1.0


def test_white_square_lights_its_frustum_on_the_table_except_the_shadow(box_rig):
    rig = box_rig
    proj = rig.projector.intrinsics
    u0, u1, v0, v1 = 420, 860, 260, 620  # a white square of projector pixels
    square = np.zeros((proj.height, proj.width), np.uint8)
    square[v0:v1, u0:u1] = 255
    rig.projector.blank()
    dark = rig.kinect.capture().rgb.astype(int)
    rig.projector.show(square)
    lit_img = rig.kinect.capture().rgb.astype(int)
    rig.projector.blank()
    lit = (lit_img - dark).sum(axis=2) > 12

    # geometry from the simulator's truth, independent of the light kernel
    T_table_k = rig.truth.T_table_w()
    view = rig.world.renderer.render(T_table_k, rig.kinect.intrinsics)
    K = rig.kinect.intrinsics
    v, u = np.mgrid[0 : K.height, 0 : K.width]
    z = view.depth_m
    P_k = np.stack([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z], axis=-1).reshape(-1, 3)
    P = transform_points(T_table_k, P_k)
    T_p_table = inv_T(rig.truth.T_table_p())
    Pp = transform_points(T_p_table, P)
    up = proj.fx * Pp[:, 0] / Pp[:, 2] + proj.cx
    vp = proj.fy * Pp[:, 1] / Pp[:, 2] + proj.cy
    in_square = (up > u0 - 0.5) & (up < u1 - 0.5) & (vp > v0 - 0.5) & (vp < v1 - 0.5)
    (obj,) = rig.truth.objects()
    c = np.array(obj["position_table"])
    half = np.array(BOX["size"]) / 2
    shadow = _rays_hit_box(P, rig.truth.T_table_p()[:3, 3], c - half - 1e-4, c + half + 1e-4)
    on_table = (np.abs(P[:, 2]) < 0.002) & (z.reshape(-1) > 0)
    expected = (in_square & ~shadow & on_table).reshape(K.height, K.width)
    table = on_table.reshape(K.height, K.width)
    shadow_img = (shadow & in_square & on_table).reshape(K.height, K.width)

    core_lit = _erode(expected, 2)
    core_dark = _erode(table & ~expected, 2)
    assert core_lit.sum() > 10000 and shadow_img.sum() > 500
    assert lit[core_lit].mean() > 0.995
    assert lit[core_dark].mean() < 0.005
    # inside the box's shadow on the table nothing is lit
    assert lit[_erode(shadow_img, 2)].mean() < 0.005


def test_wrist_camera_sees_the_projection(box_rig):
    rig = box_rig
    rig.projector.blank()
    dark = rig.wrist.capture().astype(int)
    rig.projector.show(
        np.full((rig.projector.intrinsics.height, rig.projector.intrinsics.width), 255, np.uint8)
    )
    bright = rig.wrist.capture().astype(int)
    rig.projector.blank()
    assert ((bright - dark).sum(axis=2) > 30).mean() > 0.2


def test_projector_light_leaves_depth_alone(box_rig):
    rig = box_rig
    rig.projector.blank()
    a = rig.kinect.capture()
    rig.projector.show(
        np.full((rig.projector.intrinsics.height, rig.projector.intrinsics.width), 255, np.uint8)
    )
    b = rig.kinect.capture()
    rig.projector.blank()
    # depth differs only by its per-frame noise; the valid pixels and the mean agree
    both = (a.depth_m > 0) & (b.depth_m > 0)
    assert both.mean() > 0.9
    assert abs(float(np.median(a.depth_m[both] - b.depth_m[both]))) < 1e-3


def test_bitmap_must_fit_the_projector(box_rig):
    with pytest.raises(ValueError, match="projector bitmap"):
        box_rig.projector.show(np.zeros((10, 10), np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        box_rig.projector.show(np.zeros((800, 1280), np.float32))


def test_arm_moves_under_velocity_commands_and_stops(box_rig):
    arm = box_rig.arm
    q0 = arm.joint_positions()
    qdot = np.zeros(7)
    qdot[0] = 0.2
    arm.command_joint_velocities(qdot, 0.25)
    q1 = arm.joint_positions()
    assert abs((q1[0] - q0[0]) - 0.05) < 0.01
    assert np.all(np.abs(np.delete(q1 - q0, 0)) < 0.01)
    arm.stop()
    box_rig.world.step(60)
    assert np.all(np.abs(arm.joint_positions() - q1) < 0.01)
    arm.command_joint_velocities(-qdot, 0.25)


def test_replacing_the_scene_equals_building_it_anew():
    a = parse_scene({"name": "a", "seed": 2, "objects": [BOX]})
    sphere = {"shape": "sphere", "radius": 0.03, "rgba": [0.9, 0.2, 0.2, 1], "xy": [0.1, -0.05]}
    b = parse_scene({"name": "b", "seed": 3, "objects": [sphere], "lighting": {"room_gain": 0.8}})
    with SimRig(a) as reused, SimRig(b) as fresh:
        reused.replace_scene(b)
        assert [o["name"] for o in reused.truth.objects()] == [None]
        pa = np.array(reused.truth.objects()[0]["position_table"])
        pb_ = np.array(fresh.truth.objects()[0]["position_table"])
        assert np.allclose(pa, pb_, atol=1e-3)
        fa, fb = reused.kinect.capture(), fresh.kinect.capture()
        assert np.abs(fa.rgb.astype(int) - fb.rgb.astype(int)).mean() < 1.0
        assert np.array_equal(fa.depth_m > 0, fb.depth_m > 0) or (
            np.mean((fa.depth_m > 0) != (fb.depth_m > 0)) < 0.002
        )


@pytest.mark.parametrize("which", [0, 3])
def test_arm_jacobian_matches_finite_differences_of_the_forward_kinematics(box_rig, which):
    # the servo carries camera twists to joints through this Jacobian: a wrong reference
    # point turns every rotation into a translation error
    import cv2

    arm = box_rig.arm
    q0 = arm.start_pose_candidates()[which]
    arm.move_to(q0)
    q0 = arm.joint_positions()
    J = arm.jacobian()
    T0 = arm.hand_pose()
    h = 1e-4
    J_fd = np.zeros((6, 7))
    for i in range(7):
        q = q0.copy()
        q[i] += h
        arm._set_joints(q)
        T1 = arm.hand_pose()
        J_fd[:3, i] = (T1[:3, 3] - T0[:3, 3]) / h
        J_fd[3:, i] = cv2.Rodrigues(T1[:3, :3] @ T0[:3, :3].T)[0].ravel() / h
    arm.move_to(q0)
    np.testing.assert_allclose(J, J_fd, atol=2e-3)
