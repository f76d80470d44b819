"""Seed 003 on the simulated rig: the rig's stereo head, the joint-velocity mapping, the
CLI's bad input, and one end-to-end pick on the shipped default scene."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from camproj.g2f.pick import PickParams, camera_to_joint_velocities, path_clear


def test_camera_twist_to_joints_reproduces_the_twist():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(6, 7))
    T_w_e = np.eye(4)
    T_w_e[:3, 3] = [0.3, 0.1, 0.9]
    T_e_l = np.eye(4)
    T_e_l[:3, 3] = [0.06, -0.03, 0.03]
    tw = np.array([0.05, -0.02, 0.01, 0.1, -0.2, 0.05])
    qdot = camera_to_joint_velocities(tw, T_w_e, T_e_l, J, damping=1e-6)
    x = J @ qdot  # hand origin twist
    # the camera's velocity from the hand's: v_c = v_e + w x (p_c - p_e)
    v_c = x[:3] + np.cross(x[3:], T_e_l[:3, 3])
    assert np.allclose(x[3:], tw[3:], atol=1e-9) and np.allclose(v_c, tw[:3], atol=1e-9)


class _PlanarArm:
    """A stand-in for the arm's model: one link point at azimuth q[0], radius q[1], height
    q[2] (q[1] and q[2] in metres)."""

    def link_points(self, q):
        return np.array([[0.0, 0.0, 0.5], [q[1] * np.cos(q[0]), q[1] * np.sin(q[0]), q[2]]])


def test_the_gross_path_check_keeps_the_arm_off_the_floor_and_in_the_sector():
    arm, p, az = _PlanarArm(), PickParams(), -np.pi / 2  # the target on -y
    q = lambda a_deg, r, z: np.array([np.radians(a_deg), r, z])  # noqa: E731
    assert path_clear(arm, q(-90, 0.4, 0.4), q(-60, 0.5, 0.2), az, p)
    assert not path_clear(arm, q(-90, 0.4, 0.4), q(-90, 0.5, 0.01), az, p)  # into the floor
    assert not path_clear(arm, q(-90, 0.4, 0.4), q(0, 0.5, 0.4), az, p)  # swings to +x
    assert path_clear(arm, q(-90, 0.4, 0.4), q(0, 0.5, 0.4), az, p, sector=False)
    assert path_clear(arm, q(-90, 0.1, 0.4), q(0, 0.1, 0.4), az, p)  # near the base axis
    # a start outside the sector may come back toward the target, not go farther out
    assert path_clear(arm, q(20, 0.4, 0.4), q(-80, 0.4, 0.4), az, p)
    assert not path_clear(arm, q(-10, 0.4, 0.4), q(40, 0.4, 0.4), az, p)


def test_the_rig_reports_nominal_calibration_and_draws_seeded_errors():
    from camproj.sim.g2f_rig import Errors, nominal_T_l_r, stereo_mount

    a, b = Errors().draw(5), Errors().draw(5)
    assert np.array_equal(a["joint_offsets_rad"], b["joint_offsets_rad"])
    assert not np.allclose(a["dT_handeye"], np.eye(4))
    assert np.allclose(nominal_T_l_r()[:3, 3], [0.06, 0, 0])
    assert np.allclose(np.linalg.det(stereo_mount()[:3, :3]), 1.0)


@pytest.mark.parametrize(
    "args, field",
    [
        (["--poi", "400,10"], "--poi"),
        (["--poi", "a,b"], "--poi"),
        (["--poi", "10,10", "--scene", "/nonexistent.json"], "--scene"),
    ],
)
def test_pick_bad_input_exits_2_with_one_line(tmp_path, args, field):
    out = tmp_path / "never"
    proc = subprocess.run(
        [sys.executable, "-m", "camproj.cli", "g2f", "pick", "--out", str(out), *args],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0]
    assert not out.exists()


def test_end_to_end_pick_on_the_default_scene(tmp_path):
    from camproj.app.g2f import build_db, pick

    db = tmp_path / "db"
    info = build_db(db, n_objects=4, n_distractors=20, levels=3)
    assert info["n_templates"] == 4 * 4 + 20
    rec = pick(None, tmp_path / "pick", select=0, db_dir=db)
    saved = json.loads((tmp_path / "pick" / "g2f.json").read_text())
    assert saved["success"] == rec["success"]
    for key in ("recognised", "true_label", "gross", "recognition", "features_stayed_in_view"):
        assert key in saved
    assert rec["gross"]["inliers"] >= 5
    assert rec["recognised"] == rec["true_label"], rec.get("failure")
    assert rec["final_translation_error_m"] < 0.02
    assert rec["success"], rec.get("failure")
    assert (tmp_path / "pick" / "servo.csv").is_file()


def test_joint_velocities_keep_off_the_limits_and_still_follow_the_twist():
    """With the joints and their limits, a joint at its limit moving outward is locked
    and the other six still give the twist (7-dof redundancy); without the limits the
    damped least squares drives it through."""
    rng = np.random.default_rng(1)
    J = rng.normal(size=(6, 7))
    lo, hi = -np.ones(7), np.ones(7)
    tw = np.array([0.05, -0.02, 0.01, 0.1, -0.2, 0.05])
    free = camera_to_joint_velocities(tw, np.eye(4), np.eye(4), J, damping=1e-6)
    j = int(np.argmax(np.abs(free)))
    q = np.zeros(7)
    q[j] = np.sign(free[j]) * (1.0 - 0.01)  # at its limit, the free solution moves it out
    qdot = camera_to_joint_velocities(
        tw, np.eye(4), np.eye(4), J, 1e-6, q_rad=q, limits_rad=(lo, hi), k_centre=0.0
    )
    assert qdot[j] == 0.0
    assert np.allclose(J @ qdot, tw, atol=1e-6)  # T_e_l = I: the camera twist is the hand's
    # the null-space pull toward mid-range leaves the twist unchanged
    q2 = rng.uniform(-0.5, 0.5, 7)
    a = camera_to_joint_velocities(tw, np.eye(4), np.eye(4), J, 1e-6, q2, (lo, hi), k_centre=0.5)
    assert np.allclose(J @ a, tw, atol=1e-6)
    b = camera_to_joint_velocities(tw, np.eye(4), np.eye(4), J, 1e-6, q2, (lo, hi), k_centre=0.0)
    assert not np.allclose(a, b)


def test_goal_rotation_filter_averages_the_noise_and_gates_the_flip():
    """Noisy R_c_* estimates (3° per axis) of a fixed goal seen from a moving camera: the
    filtered estimate is closer to the truth than the raw ones; a flipped estimate (the
    other decomposition, 40° off) is left out."""
    from camproj.g2f.fine import GoalRotationFilter
    from camproj.g2f.gross import rotation_exp, rotation_log

    rng = np.random.default_rng(2)
    R_w_star = rotation_exp(np.array([0.1, -0.2, 0.3]))
    f = GoalRotationFilter(window=15)
    raw, filt = [], []
    for k in range(30):
        R_w_c = rotation_exp(np.array([0.02 * k, 0.01, -0.01 * k]))
        R_true = R_w_c.T @ R_w_star
        R_meas = R_true @ rotation_exp(np.radians(rng.normal(0, 3.0, 3)))
        if k == 20:
            R_meas = R_true @ rotation_exp(np.radians([40.0, 0, 0]))
        R_f = f.update(R_w_c, R_meas)
        if k >= 15:
            raw.append(np.degrees(np.linalg.norm(rotation_log(R_true.T @ R_meas))))
            filt.append(np.degrees(np.linalg.norm(rotation_log(R_true.T @ R_f))))
    assert max(filt) < 3.0 and np.median(filt) < 0.5 * np.median(raw)
    assert filt[20 - 15] < 2.0  # the flipped frame's filtered estimate ignores it
    assert len(f.R_w_star) == 15  # the window


def test_template_roll_from_the_recognition_homography():
    from camproj.g2f.pick import template_roll_deg

    for a in (-170.0, -30.0, 0.0, 95.0):
        c, s = np.cos(np.radians(a)), np.sin(np.radians(a))
        G = np.array([[0.9 * c, -0.9 * s, 30.0], [0.9 * s, 0.9 * c, -5.0], [1e-5, 0, 1.0]])
        assert abs(template_roll_deg(G) - a) < 0.5
