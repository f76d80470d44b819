"""Grading of the g2f-stereo and g2f-recognition studies (seed 003, issue #16) against
simulator truth: the only place of those studies that reads it (the depth maps, the
settled box poses and the true camera poses of :mod:`camproj.sim.g2f_views`)."""

from __future__ import annotations

import numpy as np

from camproj.frames import rotation_angle_deg


def depth_relative_errors(
    uv_px: np.ndarray, z_est_m: np.ndarray, depth_true_m: np.ndarray, edge_m: float = 0.01
) -> np.ndarray:
    """|z_est - z_true| / z_true for each stereo point, z_true the true left view's depth
    at the point's nearest pixel. Points where the true depth is missing or varies by more
    than ``edge_m`` over the 3 x 3 pixels around (a silhouette edge: a keypoint on a box's
    outline can take the background's depth one pixel away) are left out (NaN)."""
    H, W = depth_true_m.shape
    out = np.full(len(uv_px), np.nan)
    for i, (u, v) in enumerate(np.round(np.asarray(uv_px, float)).astype(int)):
        if not (1 <= u < W - 1 and 1 <= v < H - 1):
            continue
        win = depth_true_m[v - 1 : v + 2, u - 1 : u + 2]
        if win.min() <= 0 or win.max() - win.min() > edge_m:
            continue
        z = float(depth_true_m[v, u])
        out[i] = abs(float(z_est_m[i]) - z) / z
    return out


def true_prototype(prototypes_w: np.ndarray, normal_w: np.ndarray) -> tuple[int, float]:
    """The prototype nearest the true face normal, and their angle (degrees)."""
    c = np.clip(np.asarray(prototypes_w, float) @ np.asarray(normal_w, float), -1.0, 1.0)
    i = int(np.argmax(c))
    return i, float(np.degrees(np.arccos(c[i])))


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def true_decomposition(
    sols: list[dict], T_w_c: np.ndarray, T_w_cstar: np.ndarray, face_normal_w: np.ndarray
) -> dict:
    """Which decomposition (R, t/d*, n*) is the true one. Truth: R = R_c_* (the template
    camera's orientation seen from the true current left camera), n* = the face normal
    seen from the template camera, pointing away from it (n*^T X* = d* > 0). The true
    solution is the one of least |R - R_true| + |n - n_true| (as
    :func:`camproj.g2f.synthetic.decomposition_trial`). Returns index, R_true's angle
    (degrees) and each candidate's rotation error (degrees)."""
    R_true = T_w_c[:3, :3].T @ T_w_cstar[:3, :3]
    n_true = -(T_w_cstar[:3, :3].T @ np.asarray(face_normal_w, float))
    err = [np.linalg.norm(s["R"] - R_true) + np.linalg.norm(s["n"] - n_true) for s in sols]
    return {
        "index": int(np.argmin(err)) if sols else -1,
        "relative_rotation_deg": float(rotation_angle_deg(R_true)),
        "rotation_errors_deg": [float(rotation_angle_deg(s["R"].T @ R_true)) for s in sols],
    }


def recognition_outcome(label: int, true_label: int) -> str:
    """right (the true label), wrong (another object's), missed (not recognised: right
    for an object not in the database, ``true_label`` -1) or false_positive (a label for
    an object not in the database)."""
    if true_label < 0:
        return "right" if label < 0 else "false_positive"
    if label == true_label:
        return "right"
    return "missed" if label < 0 else "wrong"
