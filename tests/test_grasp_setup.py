"""Grasp set-up: hand-eye calibration (Tsai) and the goal pose / goal image (Eqs. 3-5)."""

import numpy as np

from camproj.eval.calibration import hand_eye_errors
from camproj.frames import inv_T, make_T, rot_z, rotation_angle_deg, transform_points
from camproj.perception.detect import DetectedObject
from camproj.servo.goal import R_O_T, goal_image, grasp_goals
from camproj.servo.handeye import calibrate_hand_eye
from camproj.sim.rig import SimRig
from camproj.sim.scene import parse_scene
from camproj.sim.targets import hand_eye_candidate_poses
from camproj.sim.world import wrist_camera_mount


def test_hand_eye_calibration_recovers_the_wrist_camera_mount(calibration):
    with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
        q0 = rig.arm.joint_positions()
        he = calibrate_hand_eye(rig, calibration[0], hand_eye_candidate_poses(rig, 60), views=16)
        assert np.allclose(rig.arm.joint_positions(), q0, atol=1e-2)  # the arm went back
        err = hand_eye_errors(he, rig.truth)
    assert he.views == 16 and err["rms_px"] < 1.0
    # the mount through the realistic arm's kinematic error (joint zeros off by up to
    # ±0.3°, unknown to the calibration): 3.1 mm, 0.36° measured on the merged tree (the
    # ideal arm gives 0.6 mm, 0.02°: docs/grasping.md); the bounds are 4 mm, 0.5°
    assert err["translation_mm"] < 4.0 and err["rotation_deg"] < 0.5
    # the arm's frame in the Kinect frame from the same views (places the start poses);
    # on the realistic rig the arm's kinematic model is off (joint zeros within ±0.3°,
    # a few mm at the hand: docs/rig.md), and the frame recovered from its hand poses
    # with it: measured 3.9 mm and 0.21° (the ideal arm's bounds were 3 mm and 0.2°)
    dT = rig.truth.T_table_w() @ he.T_w_a
    assert np.linalg.norm(dT[:3, 3]) < 0.006 and rotation_angle_deg(dT[:3, :3]) < 0.3
    assert abs(he.wrist.fx - rig.wrist.intrinsics.fx) < 0.02 * rig.wrist.intrinsics.fx


def _object(yaw_deg=20.0, extent=(0.12, 0.05, 0.04)):
    # a box on a table whose plane is z = -0.9 in a camera-like frame (normal +z)
    R = rot_z(np.radians(yaw_deg))
    p = np.array([0.05, 0.1, -0.9])
    return DetectedObject(
        number=1, p_pi_w=p, w_w=R[:, 1], w_prime_w=-R[:, 0], axes_w=R, mean_w=p + [0, 0, 0.02],
        extent_m=np.array(extent), eigenvalues_m2=np.ones(3), pixels=1, bbox_px=(0, 0, 1, 1),
        label=1, footprint_w=np.zeros((0, 3)),
    )  # fmt: skip


def test_goal_pose_follows_eqs_3_to_5():
    plane = np.array([0.0, 0.0, 1.0, 0.9])
    T_e_t = make_T(np.eye(3), [0, 0, 0.1034])
    T_e_c = wrist_camera_mount()
    goals = grasp_goals(_object(), plane, T_e_t, T_e_c)
    assert len(goals) == 2
    for g in goals:
        # the gripper approaches straight down, fingers (tool y) across the narrow side x2
        assert np.allclose(g.T_w_t[:3, 2], [0, 0, -1], atol=1e-9)
        x2 = g.T_w_o[:3, 1]
        assert abs(abs(g.T_w_t[:3, 1] @ x2) - 1) < 1e-9
        assert np.allclose(g.T_w_t[:3, :3], g.T_w_o[:3, :3] @ R_O_T)  # Eq. (3)
        assert np.allclose(g.T_t_c, inv_T(T_e_t) @ T_e_c)  # Eq. (4)
        assert np.allclose(g.T_w_c, g.T_w_t @ g.T_t_c)  # Eq. (5)
        # the grasp point: the footprint centre lifted by half the height
        assert np.allclose(g.T_w_t[:3, 3], [0.05, 0.1, -0.9 + 0.02])
    # the two frames close across x2 with the camera on opposite sides
    offs = [g.T_w_c[:3, 3] - g.T_w_t[:3, 3] for g in goals]
    assert offs[0][:2] @ offs[1][:2] < 0


def test_goal_image_is_the_pinhole_projection_from_the_goal_pose():
    K = np.array([[450.0, 0, 320], [0, 450.0, 240], [0, 0, 1]])
    T_w_c = make_T(np.eye(3), [0.0, 0.0, -0.5])
    X = np.array([[0.0, 0.0, 0.0], [0.05, 0.02, 0.0]])
    uv = goal_image(X, T_w_c, K)
    Xc = transform_points(inv_T(T_w_c), X)
    assert np.allclose(uv[:, 0], 450 * Xc[:, 0] / Xc[:, 2] + 320)
    assert np.allclose(uv[0], [320, 240])
