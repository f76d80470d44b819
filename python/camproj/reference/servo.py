"""Numpy twins of the control laws of ``camproj._core`` (cpp/include/camproj/servo.hpp).

Seed §2.3 and §4: the grasping stage servos the wrist camera with SIPVS (Simultaneous
Image and Position Visual Servoing, the seed's ref. 26); IBVS and PBVS through ViSP's
``vpServo`` are the baselines. One call per control step; every law returns the camera
twist ``(v, ω)`` in the current camera frame (OpenCV axes), m/s and rad/s. The design is
in docs/sipvs.md.

* :func:`sipvs_step` twins ``_core.sipvs_step`` (same steps, same order).
* :func:`ibvs_step` twins ``_core.IbvsVisp.step``: ViSP's ``vpServo`` with
  ``EYEINHAND_CAMERA``, ``CURRENT``, ``PSEUDO_INVERSE``: ``v = -λ L⁺ (s - s*)`` with
  ``L⁺`` the SVD pseudo-inverse dropping singular values below ``1e-6 σ_max``
  (``vpMatrix::pseudoInverse``'s default threshold).
* :func:`pbvs_step` twins ``_core.PbvsVisp.step``: ``vpFeatureTranslation(cdMc)`` and
  ``vpFeatureThetaU(cdRc)`` against ``s* = 0``.

Also here, for the closed-loop tests: SO(3)/SE(3) helpers, a 4-point scene and
:func:`simulate`, which integrates the camera with the twist (exact SE(3) exponential over
each step).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

PINV_RCOND = 1e-6  # vpMatrix::pseudoInverse's relative singular-value threshold


@dataclass
class SipvsGains:
    """Gains of :func:`sipvs_step` (the fields and defaults of ``_core.SipvsGains``)."""

    gain: float = 0.5
    alpha_image: float = 1.0
    alpha_pose: float = 1.0
    depth_gain: float = 0.3
    depth_reg: float = 1e-4
    z_min: float = 0.05
    z_max: float = 5.0


# -- argument checks -------------------------------------------------------------------


def _arr(a: object, name: str, shape: tuple) -> np.ndarray:
    if not isinstance(a, np.ndarray):
        raise TypeError(f"{name}: expected a numpy.ndarray of float64, got {type(a).__name__}")
    if a.dtype != np.float64:
        raise TypeError(f"{name}: expected dtype float64, got {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: non-finite value")
    return a


def _gain(gain: float) -> float:
    g = float(gain)
    if not (np.isfinite(g) and g > 0):
        raise ValueError("gain: must be finite and > 0")
    return g


def check_gains(g: SipvsGains) -> None:
    vals = [g.gain, g.alpha_image, g.alpha_pose, g.depth_gain, g.depth_reg, g.z_min, g.z_max]
    if not all(np.isfinite(float(v)) for v in vals):
        raise ValueError("gains: non-finite value")
    _gain(g.gain)
    if g.alpha_image < 0 or g.alpha_pose < 0 or (g.alpha_image == 0 and g.alpha_pose == 0):
        raise ValueError("gains: alpha_image, alpha_pose must be >= 0, not both 0")
    if not 0 <= g.depth_gain < 2:
        raise ValueError("gains: depth_gain must be in [0, 2)")
    if g.depth_reg <= 0:
        raise ValueError("gains: depth_reg must be > 0")
    if not 0 < g.z_min < g.z_max:
        raise ValueError("gains: need 0 < z_min < z_max")


# -- SO(3) / SE(3) ---------------------------------------------------------------------


def skew(u: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def rodrigues(tu: np.ndarray) -> np.ndarray:
    """R = exp([θu]x) (I below 1e-12 rad)."""
    theta = float(np.linalg.norm(tu))
    R = np.eye(3)
    if theta > 1e-12:
        W = skew(tu / theta)
        R = R + np.sin(theta) * W + (1.0 - np.cos(theta)) * (W @ W)
    return R


def log_so3(R: np.ndarray) -> np.ndarray:
    """θu of R, θ in [0, π)."""
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < 1e-9:
        return 0.5 * w
    return theta / (2.0 * np.sin(theta)) * w


def se3_exp(twist: np.ndarray) -> np.ndarray:
    """The 4x4 displacement of a constant body twist (v, ω) applied for unit time."""
    v, w = twist[:3], twist[3:]
    theta = float(np.linalg.norm(w))
    W = skew(w)
    if theta < 1e-12:
        V = np.eye(3) + 0.5 * W
    else:
        V = (
            np.eye(3)
            + (1 - np.cos(theta)) / theta**2 * W
            + (theta - np.sin(theta)) / theta**3 * (W @ W)
        )
    T = np.eye(4)
    T[:3, :3] = rodrigues(w)
    T[:3, 3] = V @ v
    return T


def pose_error(T_cstar_c: np.ndarray) -> np.ndarray:
    """p = (c*t_c, θu of c*R_c) of the pose of the current camera in the goal camera."""
    return np.concatenate([T_cstar_c[:3, 3], log_so3(T_cstar_c[:3, :3])])


# -- interaction matrices --------------------------------------------------------------


def point_interaction(x: float, y: float, Z: float) -> np.ndarray:
    """The 2x6 interaction matrix of a normalised image point (Chaumette–Hutchinson Eq. 11)."""
    r = 1.0 / Z
    return np.array(
        [
            [-r, 0.0, x * r, x * y, -(1.0 + x * x), y],
            [0.0, -r, y * r, 1.0 + y * y, -x * y, -x],
        ]
    )


def _sinc(x: float) -> float:
    return 1.0 if abs(x) < 1e-8 else np.sin(x) / x


def pose_interaction(p: np.ndarray) -> np.ndarray:
    """[[c*R_c, 0], [0, L_θu]] (vpFeatureTranslation cdMc, vpFeatureThetaU cdRc)."""
    tu = p[3:]
    theta = float(np.linalg.norm(tu))
    u = tu / theta if theta > 1e-6 else np.zeros(3)
    U = skew(u)
    s2 = _sinc(0.5 * theta)
    Lw = np.eye(3) + 0.5 * theta * U + (1.0 - _sinc(theta) / (s2 * s2)) * (U @ U)
    L = np.zeros((6, 6))
    L[:3, :3] = rodrigues(tu)
    L[3:, 3:] = Lw
    return L


def image_interaction(points: np.ndarray, depths: np.ndarray) -> np.ndarray:
    return np.vstack([point_interaction(x, y, z) for (x, y), z in zip(points, depths)])


# -- the laws --------------------------------------------------------------------------


def sipvs_step(
    points: np.ndarray,
    goal_points: np.ndarray,
    pose_error: np.ndarray,
    depths: np.ndarray,
    v_prev: np.ndarray,
    points_velocity: np.ndarray,
    gains: SipvsGains | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One SIPVS step: returns (twist (6,), depths (4,) updated). See docs/sipvs.md."""
    g = SipvsGains() if gains is None else gains
    check_gains(g)
    s = _arr(points, "points", (4, 2))
    sd = _arr(goal_points, "goal_points", (4, 2))
    p = _arr(pose_error, "pose_error", (6,))
    z = _arr(depths, "depths", (4,))
    vp = _arr(v_prev, "v_prev", (6,))
    ds = _arr(points_velocity, "points_velocity", (4, 2))
    if np.any(z <= 0):
        raise ValueError("depths: must be > 0")

    # a) normalised-gradient adaptation of ρ = 1/Z from the image-motion prediction error
    lo, hi = 1.0 / g.z_max, 1.0 / g.z_min
    vt, w = vp[:3], vp[3:]
    new_z = np.empty(4)
    for i, (x, y) in enumerate(s):
        a = np.array([-vt[0] + x * vt[2], -vt[1] + y * vt[2]])
        b = point_interaction(x, y, 1.0)[:, 3:] @ w
        rho = np.clip(1.0 / z[i], lo, hi)
        eps = ds[i] - rho * a - b
        rho = rho + g.depth_gain * (a @ eps) / (g.depth_reg + a @ a)
        new_z[i] = 1.0 / np.clip(rho, lo, hi)

    # b) the stacked, weighted law v = -λ L̂⁺ e
    L = np.vstack([g.alpha_image * image_interaction(s, new_z), g.alpha_pose * pose_interaction(p)])
    e = np.concatenate([g.alpha_image * (s - sd).ravel(), g.alpha_pose * p])
    twist = -g.gain * (np.linalg.pinv(L, rcond=PINV_RCOND) @ e)
    return twist, new_z


def ibvs_step(
    points: np.ndarray, goal_points: np.ndarray, depths: np.ndarray, gain: float
) -> np.ndarray:
    """vpServo IBVS on 4 vpFeaturePoint, CURRENT interaction with the given depths."""
    lam = _gain(gain)
    s = _arr(points, "points", (4, 2))
    sd = _arr(goal_points, "goal_points", (4, 2))
    z = _arr(depths, "depths", (4,))
    if np.any(z <= 0):
        raise ValueError("depths: must be > 0")
    L = image_interaction(s, z)
    return -lam * (np.linalg.pinv(L, rcond=PINV_RCOND) @ (s - sd).ravel())


def pbvs_step(pose_error: np.ndarray, gain: float) -> np.ndarray:
    """vpServo PBVS on (c*t_c, θu) against s* = 0."""
    lam = _gain(gain)
    p = _arr(pose_error, "pose_error", (6,))
    return -lam * (np.linalg.pinv(pose_interaction(p), rcond=PINV_RCOND) @ p)


# -- closed-loop kinematics ------------------------------------------------------------

FX = FY = 600.0  # the simulated 640x480 camera
CX, CY = 320.0, 240.0
WIDTH, HEIGHT = 640, 480


def goal_scene() -> tuple[np.ndarray, np.ndarray]:
    """(T_w_cstar, X_w (4, 3)): 4 coplanar points (a 12x10 cm rectangle on the table
    plane z = 0 of w, seen by the goal camera 0.42 m from its centre, tilted 20° about x)."""
    X_w = np.array([[-0.06, -0.05, 0.0], [0.06, -0.05, 0.0], [0.07, 0.06, 0.0], [-0.05, 0.05, 0.0]])
    # camera looking down -z of w (optical axis = -z_w), tilted
    R_down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    R = R_down @ rodrigues(np.array([np.deg2rad(20.0), 0, 0]))
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = -R[:, 2] * 0.42  # the pattern centre on the optical axis, 0.42 m away
    return T, X_w


def observe(T_w_c: np.ndarray, X_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(points (4, 2) normalised, depths (4,)) of X_w seen from camera pose T_w_c."""
    Xc = (X_w - T_w_c[:3, 3]) @ T_w_c[:3, :3]
    return np.ascontiguousarray(Xc[:, :2] / Xc[:, 2:3]), Xc[:, 2].copy()


def to_pixels(points: np.ndarray) -> np.ndarray:
    return np.column_stack([FX * points[:, 0] + CX, FY * points[:, 1] + CY])


def in_fov(points: np.ndarray, depths: np.ndarray) -> bool:
    uv = to_pixels(points)
    return bool(
        np.all(depths > 0)
        and np.all((uv[:, 0] >= 0) & (uv[:, 0] <= WIDTH - 1))
        and np.all((uv[:, 1] >= 0) & (uv[:, 1] <= HEIGHT - 1))
    )


def random_start(
    rng: np.random.Generator,
    T_w_cstar: np.ndarray,
    X_w: np.ndarray,
    max_t: float = 0.15,
    max_deg: float = 30.0,
) -> np.ndarray:
    """A start pose T_w_c = T_w_cstar @ T_cstar_c within ±max_t per axis / max_deg, with
    all points in the field of view."""
    while True:
        t = rng.uniform(-max_t, max_t, 3)
        axis = rng.normal(size=3)
        tu = axis / np.linalg.norm(axis) * np.deg2rad(rng.uniform(5.0, max_deg))
        D = np.eye(4)
        D[:3, :3] = rodrigues(tu)
        D[:3, 3] = t
        T = T_w_cstar @ D
        pts, z = observe(T, X_w)
        if in_fov(pts, z) and np.all(z > 0.2):
            return T


@dataclass
class Trace:
    image_err_px: np.ndarray  # (steps,) max over points of |s - s*| in pixels
    t_err_m: np.ndarray  # (steps,) |c*t_c|
    r_err_deg: np.ndarray  # (steps,) θ
    in_fov: np.ndarray  # (steps,) bool
    depths: np.ndarray  # (steps, 4) estimates (SIPVS) or the depths used
    true_depths: np.ndarray  # (steps, 4)


def simulate(
    law: Callable,
    T_w_c0: np.ndarray,
    T_w_cstar: np.ndarray,
    X_w: np.ndarray,
    steps: int = 400,
    dt: float = 0.05,
    noise_px: float = 0.0,
    noise_pose: tuple = (0.0, 0.0),
    rng: np.random.Generator | None = None,
) -> Trace:
    """Close the loop: at each step observe (noisy) points and pose error, call
    ``law(points, goal_points, pose_error, true_depths, v_prev, points_velocity)`` which
    returns the twist, and integrate the camera with it over ``dt``. ``points_velocity`` is
    the finite difference of the measured points. noise_pose = (σ_t in m, σ_θ in rad)."""
    rng = rng or np.random.default_rng(0)
    goal, _ = observe(T_w_cstar, X_w)
    T = T_w_c0.copy()
    v_prev = np.zeros(6)
    prev_pts = None
    rec = {k: [] for k in ("img", "t", "r", "fov", "z", "zt")}
    for _ in range(steps):
        pts_true, z_true = observe(T, X_w)
        pts = pts_true + rng.normal(0.0, noise_px / FX, pts_true.shape) if noise_px else pts_true
        p = pose_error(np.linalg.inv(T_w_cstar) @ T)
        rec["img"].append(np.max(np.linalg.norm(pts_true - goal, axis=1)) * FX)
        rec["t"].append(np.linalg.norm(p[:3]))
        rec["r"].append(np.rad2deg(np.linalg.norm(p[3:])))
        rec["fov"].append(in_fov(pts_true, z_true))
        if noise_pose[0] or noise_pose[1]:
            p = p + np.concatenate(
                [rng.normal(0, noise_pose[0], 3), rng.normal(0, noise_pose[1], 3)]
            )
        ds = np.zeros((4, 2)) if prev_pts is None else (pts - prev_pts) / dt
        twist, z_used = law(np.ascontiguousarray(pts), goal, p, z_true, v_prev, ds)
        rec["z"].append(z_used)
        rec["zt"].append(z_true)
        T = T @ se3_exp(twist * dt)
        v_prev, prev_pts = twist, pts
    return Trace(
        np.array(rec["img"]),
        np.array(rec["t"]),
        np.array(rec["r"]),
        np.array(rec["fov"]),
        np.array(rec["z"]),
        np.array(rec["zt"]),
    )
