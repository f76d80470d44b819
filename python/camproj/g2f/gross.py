"""Gross motion setpoint and its proportional approach (seed 003 §III-A.2, Eqs. 1, 4-5).

Frames: R_c2w of the seed is ``R_w_c`` here (docs/frames.md: T_a_b is the pose of b in a),
R_ee2w is ``R_w_ee``, and Eq. 1 is R_w_c = R_w_ee R_ee_c.
"""

from __future__ import annotations

import numpy as np


def setpoint(
    poi_px: np.ndarray,
    z_L_m: float,
    n_c: np.ndarray,
    K: np.ndarray,
    R_w_c: np.ndarray,
    p_w_ee_m: np.ndarray,
    R_w_ee: np.ndarray,
    d_ee_c_m: np.ndarray,
    standoff_m: float,
) -> dict:
    """The gross setpoint (seed 003 Eqs. 4-5).

    Eq. 5: p^t_w = R_c2w (e^t_c z^L_c - n*_c d^o_c) for a normal n*_c into the surface;
    with n*_c out of it (toward the camera, as here) p^t_w = R_c2w (e^t_c z^L_c + n*_c
    d^o_c), with e^t_c the selected pixel's offset from the image centre in homogeneous
    coordinates. For p^t_w to be a displacement in metres, e^t_c must be normalised
    (K^{-1} applied): e = [(u_s - c_x)/f_x, (v_s - c_y)/f_y, 1], so e z^L is the
    selected point in the camera frame, and p^t_w the displacement from the camera to the
    point standing ``standoff_m`` off the surface along the normal
    (n*_c pointing out of the surface, toward the camera). Eq. 4: p*_w = p^t_w + p^ee_w +
    R_ee2w d^c_ee, the camera's world position p^ee_w + R_ee2w d^c_ee plus that
    displacement: the world position the camera is to reach. Yaw and pitch of the normal:
    theta_y = atan2(n_y, n_x), theta_p = atan2(n_z, sqrt(n_x^2 + n_y^2)) with n = n*_w.

    Parameters
    ----------
    poi_px : (2,) selected pixel; z_L_m : its depth in the left camera, metres.
    n_c : (3,) unit surface normal in the camera frame, toward the camera.
    K : left intrinsics. R_w_c : camera orientation (Eq. 1).
    p_w_ee_m, R_w_ee : end-effector pose; d_ee_c_m : camera origin in the ee frame, metres.
    standoff_m : d^o_c.

    Returns
    -------
    dict: p_w_m (camera target position), yaw_rad, pitch_rad, n_w, R_w_c (the target
    camera orientation: optical axis along -n_w, roll kept closest to the current one,
    the roll being free: "normal is invariant to roll").
    """
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    e = np.array([(poi_px[0] - cx) / fx, (poi_px[1] - cy) / fy, 1.0])
    n_c = np.asarray(n_c, float) / np.linalg.norm(n_c)
    # the seed's "- n d" holds for a normal into the surface; n_c here points out of it,
    # toward the camera (as the voting's prototypes do), so the standoff is "+ n d"
    p_t = R_w_c @ (e * z_L_m + n_c * standoff_m)
    p_cam = np.asarray(p_w_ee_m, float) + np.asarray(R_w_ee, float) @ np.asarray(d_ee_c_m, float)
    n_w = R_w_c @ n_c
    yaw = float(np.arctan2(n_w[1], n_w[0]))
    pitch = float(np.arctan2(n_w[2], np.hypot(n_w[0], n_w[1])))
    return {
        "p_w_m": p_t + p_cam,
        "yaw_rad": yaw,
        "pitch_rad": pitch,
        "n_w": n_w,
        "R_w_c": look_along(-n_w, R_w_c[:, 0]),
    }


def look_along(z_w: np.ndarray, x_hint_w: np.ndarray) -> np.ndarray:
    """Camera orientation with optical axis z_w and x axis closest to x_hint_w."""
    z = np.asarray(z_w, float) / np.linalg.norm(z_w)
    x = np.asarray(x_hint_w, float) - z * float(np.dot(x_hint_w, z))
    if np.linalg.norm(x) < 1e-9:
        x = np.cross([0.0, 0.0, 1.0], z) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        x = x - z * float(np.dot(x, z))
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def rotation_log(R: np.ndarray) -> np.ndarray:
    """theta u of a rotation matrix (rad)."""
    c = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    th = float(np.arccos(c))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-9:
        return 0.5 * w
    if np.pi - th < 1e-6:
        Mv = (R + np.eye(3)) / 2
        u = Mv[:, int(np.argmax(np.diag(Mv)))]
        return th * u / np.linalg.norm(u)
    return th * w / (2 * np.sin(th))


def rotation_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of theta u (Rodrigues)."""
    th = float(np.linalg.norm(w))
    if th < 1e-12:
        return np.eye(3)
    k = np.asarray(w, float) / th
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * Kx @ Kx


def approach_twist(
    p_w_m: np.ndarray,
    R_w_c: np.ndarray,
    target_p_w_m: np.ndarray,
    target_R_w_c: np.ndarray,
    k_v: float = 1.0,
    k_w: float = 1.0,
    v_max_mps: float = 0.15,
    w_max_radps: float = 0.6,
) -> np.ndarray:
    """The proportional approach to the gross setpoint (seed 003 §III-A.2, "translational/
    rotational velocity commands are generated based on a proportional controller"): the
    camera twist [v_w (m/s), w_w (rad/s)] in F_w, v = k_v (p* - p), w = k_w theta u(R* R^T),
    each saturated at its maximum norm."""
    v = k_v * (np.asarray(target_p_w_m, float) - np.asarray(p_w_m, float))
    w = k_w * rotation_log(np.asarray(target_R_w_c) @ np.asarray(R_w_c).T)
    nv, nw = np.linalg.norm(v), np.linalg.norm(w)
    if nv > v_max_mps:
        v *= v_max_mps / nv
    if nw > w_max_radps:
        w *= w_max_radps / nw
    return np.concatenate([v, w])
