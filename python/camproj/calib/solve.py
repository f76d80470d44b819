"""The calibration's solvers (seed Sec. 3.1): the Kinect's intrinsics refined with the
corners' depth, and the projector as an inverse camera from 3D-2D pairs (DLT, then
OpenCV's ``calibrateCamera``)."""

from __future__ import annotations

import cv2
import numpy as np

from camproj.errors import CalibrationError
from camproj.rig.protocols import Intrinsics

SIGMA_CORNER_PX = 0.15  # corner noise of the board corners on the Kinect's images
SIGMA_CORNER_Z_M = 0.0008  # noise of depth_at on the board at 0.5-1 m


def refine_with_depth(
    obj: list[np.ndarray],
    img: list[np.ndarray],
    depths: list[np.ndarray],
    K: np.ndarray,
    dist: np.ndarray,
    rvecs: list[np.ndarray],
    tvecs: list[np.ndarray],
    iterations: int = 30,
    n_dist: int = 5,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Refine ``calibrateCamera``'s result with the registered depth of the corners.

    An RGB-D camera also measures how far each corner is: ``z`` of the board's corner
    in the camera frame, ``(R X + t)_z``, must match the robust depth read at its
    pixel (:func:`depth_at`). Jointly with the reprojection error this pins the focal
    length (the board's metric size at a measured distance) and the principal point
    (the board's tilt) several times better than the images alone (as in joint
    depth-and-colour calibration, Herrera et al., PAMI 2012). Levenberg-Marquardt over
    ``fx, fy, cx, cy``, the distortion's first ``n_dist`` coefficients of OpenCV's
    ``(k1, k2, p1, p2, k3)`` (5: the full Brown–Conrady model a Kinect v1's colour lens
    needs, docs/rig.md; 2: radial only) and every view's pose, residuals weighted by
    :data:`SIGMA_CORNER_PX` and :data:`SIGMA_CORNER_Z_M`, Huber-robust; corners
    without depth count by their pixels only. ``obj``: each view's board points (N_i,
    3) (a board seen in part shows a different set in each view). Returns ``(K, dist,
    rms_px, rms_z_m)``.
    """
    objs = [np.asarray(o, dtype=np.float64).reshape(-1, 3) for o in obj]
    n = len(img)
    if not 1 <= n_dist <= 5:
        raise ValueError(f"n_dist: expected 1 to 5 coefficients, got {n_dist}")
    dist = np.concatenate([np.ravel(dist), np.zeros(5)])[:5]
    ni = 4 + n_dist  # intrinsic parameters
    p = np.concatenate(
        [[K[0, 0], K[1, 1], K[0, 2], K[1, 2], *dist[:n_dist]]]
        + [np.concatenate([np.ravel(r), np.ravel(t)]) for r, t in zip(rvecs, tvecs)]
    )

    def view(p: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Residuals of view i and their Jacobian blocks (intrinsics, pose)."""
        Kc = np.array([[p[0], 0, p[2]], [0, p[1], p[3]], [0, 0, 1.0]])
        dc = np.zeros(5)
        dc[:n_dist] = p[4:ni]
        r, t = p[ni + 6 * i : ni + 3 + 6 * i], p[ni + 3 + 6 * i : ni + 6 + 6 * i]
        obj = objs[i]
        uv, J = cv2.projectPoints(obj, r, t, Kc, dc)
        R, dR = cv2.Rodrigues(r)  # dR: 3 x 9, d(R row-major) / d r
        z = obj @ R[2] + t[2]
        zm = depths[i]
        has = np.isfinite(zm)
        e_uv = (uv.reshape(-1, 2) - img[i]).ravel() / SIGMA_CORNER_PX
        e_z = np.where(has, z - np.where(has, zm, 0.0), 0.0) / SIGMA_CORNER_Z_M
        # pixel Jacobian columns: rvec(3) tvec(3) fx fy cx cy k1 k2 p1 p2 k3 ...
        J_int_uv = J[:, 6 : 10 + n_dist] / SIGMA_CORNER_PX
        J_pose_uv = J[:, 0:6] / SIGMA_CORNER_PX
        J_pose_z = np.zeros((len(obj), 6))
        J_pose_z[:, 0:3] = obj @ dR[:, 6:9].T
        J_pose_z[:, 5] = 1.0
        J_pose_z *= has[:, None] / SIGMA_CORNER_Z_M
        e = np.concatenate([e_uv, e_z])
        J_int = np.vstack([J_int_uv, np.zeros((len(obj), ni))])
        return e, J_int, np.vstack([J_pose_uv, J_pose_z])

    def evaluate(p: np.ndarray) -> tuple[list, float]:
        parts = [view(p, i) for i in range(n)]
        e = np.concatenate([x[0] for x in parts])
        return parts, float(np.sum(_huber_rho(e)))

    parts, cost = evaluate(p)
    lam = 1e-3
    for _ in range(iterations):
        m = ni + 6 * n
        A = np.zeros((m, m))
        b = np.zeros(m)
        for i, (e, Ji, Jp) in enumerate(parts):
            w = _huber_weight(e)
            J = np.zeros((len(e), m))
            J[:, :ni] = Ji
            J[:, ni + 6 * i : ni + 6 + 6 * i] = Jp
            A += J.T @ (J * w[:, None])
            b += J.T @ (w * e)
        step = -np.linalg.solve(A + lam * np.diag(np.diag(A)), b)
        new_parts, new_cost = evaluate(p + step)
        if new_cost < cost:
            p, parts = p + step, new_parts
            done = cost - new_cost < 1e-9 * cost
            cost = new_cost
            lam = max(lam / 10.0, 1e-9)
            if done:
                break
        else:
            lam *= 10.0
            if lam > 1e6:
                break
    K_out = np.array([[p[0], 0, p[2]], [0, p[1], p[3]], [0, 0, 1.0]])
    dist_out = np.zeros(5)
    dist_out[:n_dist] = p[4:ni]
    e_uv = np.concatenate([x[0][: 2 * len(o)] for x, o in zip(parts, objs)]) * SIGMA_CORNER_PX
    e_z = np.concatenate([x[0][2 * len(o) :] for x, o in zip(parts, objs)]) * SIGMA_CORNER_Z_M
    has = np.concatenate([np.isfinite(z) for z in depths])
    rms_px = float(np.sqrt(np.mean(e_uv.reshape(-1, 2) ** 2) * 2))
    rms_z = float(np.sqrt(np.mean(e_z[has] ** 2))) if has.any() else float("nan")
    return K_out, dist_out, rms_px, rms_z


def _huber_weight(e: np.ndarray, k: float = 3.0) -> np.ndarray:
    a = np.abs(e)
    return np.where(a <= k, 1.0, k / np.maximum(a, 1e-12))


def _huber_rho(e: np.ndarray, k: float = 3.0) -> np.ndarray:
    a = np.abs(e)
    return np.where(a <= k, 0.5 * a**2, k * a - 0.5 * k**2)


def dlt_camera(X: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalised DLT of a pinhole from 3D-2D pairs (non-coplanar ``X``): ``(K, R, t)``
    with ``q ~ K (R X + t)``."""
    X = np.asarray(X, dtype=float)
    q = np.asarray(q, dtype=float)
    cX, cq = X.mean(axis=0), q.mean(axis=0)
    sX = np.sqrt(3.0) / np.mean(np.linalg.norm(X - cX, axis=1))
    sq = np.sqrt(2.0) / np.mean(np.linalg.norm(q - cq, axis=1))
    TX = np.diag([sX, sX, sX, 1.0])
    TX[:3, 3] = -sX * cX
    Tq = np.diag([sq, sq, 1.0])
    Tq[:2, 2] = -sq * cq
    Xh = np.column_stack([(X - cX) * sX, np.ones(len(X))])
    qn = (q - cq) * sq
    zero = np.zeros_like(Xh)
    A = np.vstack(
        [
            np.hstack([Xh, zero, -qn[:, :1] * Xh]),
            np.hstack([zero, Xh, -qn[:, 1:2] * Xh]),
        ]
    )
    _, _, Vt = np.linalg.svd(A)
    P = np.linalg.inv(Tq) @ Vt[-1].reshape(3, 4) @ TX
    if np.linalg.det(P[:, :3]) < 0:
        P = -P
    # RQ decomposition of P[:, :3] = K R
    flip = np.flipud(np.eye(3))
    Qm, Um = np.linalg.qr((flip @ P[:, :3]).T)
    R = flip @ Qm.T
    K = flip @ Um.T @ flip
    D = np.diag(np.sign(np.diag(K)))
    K, R = K @ D, D @ R
    t = np.linalg.solve(K, P[:, 3])
    scale = K[2, 2]
    K, t = K / scale, t / scale * np.sign(scale)
    if np.linalg.det(R) < 0:  # cannot happen for det(P[:, :3]) > 0; keep R proper
        R, t = -R, -t
    return K, R, t


def solve_projector(
    X: np.ndarray, q: np.ndarray, intr: Intrinsics
) -> tuple[Intrinsics, np.ndarray, float]:
    """The projector's intrinsics and pose ``T_p_w`` from Kinect-frame points ``X`` and
    the projector pixels ``q`` that lit them; returns ``(intrinsics, T_p_w, rms_px)``."""
    K0, R0, t0 = dlt_camera(X, q)
    if not (K0[0, 0] > 0 and K0[1, 1] > 0 and np.all((X @ R0.T + t0)[:, 2] > 0)):
        raise CalibrationError("board not found", "the projector's DLT gave no valid camera")
    K0 = K0.copy()
    K0[0, 1] = 0.0
    flags = (
        cv2.CALIB_USE_INTRINSIC_GUESS
        | cv2.CALIB_FIX_K1
        | cv2.CALIB_FIX_K2
        | cv2.CALIB_FIX_K3
        | cv2.CALIB_ZERO_TANGENT_DIST
    )
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-12)
    rms, K, _, rvecs, tvecs = cv2.calibrateCamera(
        [X.astype(np.float32)],
        [q.astype(np.float32).reshape(-1, 1, 2)],
        (intr.width, intr.height),
        K0,
        np.zeros(5),
        flags=flags,
        criteria=crit,
    )
    R, _ = cv2.Rodrigues(rvecs[0])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(tvecs[0]).reshape(3)
    proj = Intrinsics(
        intr.width, intr.height, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
    )
    return proj, T, float(rms)
