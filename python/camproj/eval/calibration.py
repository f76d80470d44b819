"""How far a calibration is from the simulator's truth (an evaluator: it reads truth).

Perception never imports this module. The true table plane in the Kinect frame comes
from ``truth.T_table_w()`` (the table top is z = 0 of the table frame), the true
projector pose from ``T_p_w = inv(T_table_p) @ T_table_w``, and the true
intrinsics from the simulator.
"""

from __future__ import annotations

import numpy as np

from camproj.calib.calibration import Calibration
from camproj.frames import inv_T, rotation_angle_deg
from camproj.rig.truth import Truth
from camproj.servo.handeye import HandEye

# the goals of the calibration (seed Sec. 3.1, 3.2 on the simulated rig)
GOALS = {
    "normal_deg": 0.5,
    "plane_offset_mm": 3.0,
    "projector_position_mm": 10.0,
    "projector_rotation_deg": 1.0,
    # issue 13: the estimated lens distortion within half a pixel of the true one over
    # the whole image, corners included (:func:`distortion_max_error_px`)
    "kinect_distortion_max_error_px": 0.5,
}


def true_T_p_w(truth: Truth) -> np.ndarray:
    """The simulator's ``T_p_w`` (Kinect-frame points into the projector frame)."""
    return inv_T(truth.T_table_p()) @ truth.T_table_w()


def calibration_errors(cal: Calibration, truth: Truth) -> dict:
    """Errors of ``cal`` against ``truth`` (:class:`camproj.rig.truth.Truth`).

    Keys: ``normal_deg`` (angle between the estimated and true table normals),
    ``plane_offset_mm`` (the estimated plane's height at the true table-frame origin,
    signed), ``table_origin_mm`` (distance from the calibration's table origin to where
    the Kinect's optical axis truly meets the table), ``projector_position_mm`` and
    ``projector_rotation_deg`` (the projector's pose in the Kinect frame against the
    truth), ``kinect_fx_px`` ... ``kinect_cy_px`` and ``projector_fx_px`` ...
    ``projector_cy_px`` (estimate minus truth), ``kinect_distortion_max_error_px``
    (:func:`distortion_max_error_px`), ``rms_kinect_px``, ``rms_projector_px``,
    and ``within_goals`` (all of :data:`GOALS` met, in absolute value).
    """
    T_w_table = inv_T(truth.T_table_w())
    n_true = T_w_table[:3, 2]
    origin_true = T_w_table[:3, 3]
    d_true = -float(n_true @ origin_true)
    n = cal.normal_w
    normal_deg = float(np.degrees(np.arccos(np.clip(n @ n_true, -1.0, 1.0))))
    offset_mm = float(cal.height_above_table(origin_true)) * 1000.0
    axis_hit = np.array([0.0, 0.0, -d_true / n_true[2]])
    table_origin_mm = float(np.linalg.norm(cal.T_w_table[:3, 3] - axis_hit)) * 1000.0

    T_w_p_true = inv_T(true_T_p_w(truth))
    T_w_p = cal.T_w_p
    position_mm = float(np.linalg.norm(T_w_p[:3, 3] - T_w_p_true[:3, 3])) * 1000.0
    rotation_deg = rotation_angle_deg(T_w_p[:3, :3].T @ T_w_p_true[:3, :3])

    k_true = truth.kinect_intrinsics()
    p_true = truth.projector_intrinsics()
    out = {
        "normal_deg": normal_deg,
        "plane_offset_mm": offset_mm,
        "table_origin_mm": table_origin_mm,
        "projector_position_mm": position_mm,
        "projector_rotation_deg": rotation_deg,
    }
    for name, est, true in (("kinect", cal.kinect, k_true), ("projector", cal.projector, p_true)):
        for k in ("fx", "fy", "cx", "cy"):
            out[f"{name}_{k}_px"] = float(getattr(est, k) - getattr(true, k))
    out["kinect_distortion_max_error_px"] = distortion_max_error_px(
        cal.kinect, cal.kinect_dist, k_true, truth.kinect_distortion()
    )
    out["rms_kinect_px"] = float(cal.rms_kinect_px)
    out["rms_projector_px"] = float(cal.rms_projector_px)
    out["within_goals"] = bool(all(abs(out[k]) <= v for k, v in GOALS.items()))
    return out


def distortion_max_error_px(
    K_est: object, dist_est: np.ndarray, K_true: object, dist_true: np.ndarray, step_px: int = 4
) -> float:
    """The largest difference (px) over the image between the estimated and the true
    lens distortion's displacement fields.

    Each field is, for every pixel ``u`` of the image (a grid every ``step_px`` pixels,
    borders included), the undistorted pixel minus ``u``
    (undistorted with the camera's own intrinsics, :func:`_undistort_px`),
    so the measure compares the distortions, not the pinhole parts; the maximum of the
    difference's length is returned.
    """
    w, h = K_true.width, K_true.height
    us = np.unique(np.r_[np.arange(0, w, step_px), w - 1])
    vs = np.unique(np.r_[np.arange(0, h, step_px), h - 1])
    uv = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 1, 2).astype(np.float64)
    uv = uv.reshape(-1, 2)
    fields = []
    for K, d in ((K_est, dist_est), (K_true, dist_true)):
        und = _undistort_px(uv, K.K, np.asarray(d, dtype=float).reshape(-1)[:5])
        fields.append(und - uv)
    return float(np.max(np.linalg.norm(fields[0] - fields[1], axis=1)))


def _undistort_px(uv: np.ndarray, K: np.ndarray, d: np.ndarray, iterations: int = 60) -> np.ndarray:
    """Pinhole pixels of distorted pixels ``uv`` (N, 2) (OpenCV's model; fixed-point
    iteration run to convergence, where ``cv2.undistortPoints`` stops after 5 steps)."""
    k1, k2, p1, p2, k3 = np.concatenate([d, np.zeros(5)])[:5]
    xd = (uv - K[:2, 2]) / np.diag(K)[:2]
    xy = xd.copy()
    for _ in range(iterations):
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        xy = np.column_stack([(xd[:, 0] - dx) / radial, (xd[:, 1] - dy) / radial])
    return xy * np.diag(K)[:2] + K[:2, 2]


def hand_eye_errors(he: HandEye, truth: Truth) -> dict:
    """Translation (mm) and rotation (deg) of the hand–eye estimate against the true
    wrist-camera mount."""
    dT = inv_T(truth.T_e_c()) @ he.T_e_c
    ang = rotation_angle_deg(dT[:3, :3])
    return {"translation_mm": float(1e3 * np.linalg.norm(dT[:3, 3])), "rotation_deg": float(ang),
            "rms_px": he.rms_px, "views": he.views}  # fmt: skip
