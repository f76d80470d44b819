"""Synthetic data for the g2f tests and measurements: textured templates (no simulator).

Each texture is a sum of random blurred blobs and strokes over low-frequency noise, so it
has SIFT and FAST keypoints like a printed ADL label; different seeds give unrelated
textures (the distractors of recognition).
"""

from __future__ import annotations

import numpy as np


def textured_template(seed: int, width: int = 320, height: int = 240) -> np.ndarray:
    """A (height, width) uint8 texture, reproducible from ``seed``."""
    import cv2

    rng = np.random.default_rng(seed)
    low = rng.random((height // 16 + 2, width // 16 + 2)).astype(np.float32)
    img = cv2.resize(low, (width, height), interpolation=cv2.INTER_CUBIC) * 120 + 60
    for _ in range(rng.integers(25, 45)):
        c = (int(rng.integers(0, width)), int(rng.integers(0, height)))
        col = float(rng.integers(0, 256))
        if rng.random() < 0.5:
            axes = (int(rng.integers(4, 30)), int(rng.integers(4, 30)))
            cv2.ellipse(img, c, axes, float(rng.uniform(0, 180)), 0, 360, col, -1)
        else:
            p2 = (int(rng.integers(0, width)), int(rng.integers(0, height)))
            cv2.line(img, c, p2, col, int(rng.integers(2, 7)))
    img = cv2.GaussianBlur(img, (0, 0), 1.2)
    img += rng.normal(0, 4, img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def warp_homography(image: np.ndarray, G: np.ndarray, background: int = 128) -> np.ndarray:
    """The image seen through the pixel homography G (source -> destination), same size."""
    import cv2

    h, w = image.shape
    return cv2.warpPerspective(image, G, (w, h), flags=cv2.INTER_LINEAR, borderValue=background)


def random_homography(
    rng: np.random.Generator,
    center_px: tuple[float, float],
    max_rotation_deg: float = 20.0,
    scale_range: tuple[float, float] = (0.8, 1.2),
    max_perspective: float = 4e-4,
    max_shift_px: float = 15.0,
) -> np.ndarray:
    """A moderate random pixel homography about ``center_px``."""
    th = np.radians(rng.uniform(-max_rotation_deg, max_rotation_deg))
    s = rng.uniform(*scale_range)
    c = np.asarray(center_px, float)
    A = np.eye(3)
    A[:2, :2] = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    A[:2, 2] = c - A[:2, :2] @ c + rng.uniform(-max_shift_px, max_shift_px, 2)
    P = np.eye(3)
    P[2, :2] = rng.uniform(-max_perspective, max_perspective, 2)
    T0 = np.array([[1, 0, -c[0]], [0, 1, -c[1]], [0, 0, 1.0]])
    return A @ np.linalg.inv(T0) @ P @ T0


def stereo_rig(
    baseline_m: float = 0.06, vergence_deg: float = 2.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A narrow-baseline wrist stereo pair: K (320 x 240, f = 400 px) for both cameras and
    the extrinsics (R_s, T_s), X_R = R_s X_L + T_s: the right camera ``baseline_m`` to the
    left camera's +x, turned toward it by ``vergence_deg`` about y."""
    K = np.array([[400.0, 0, 159.5], [0, 400.0, 119.5], [0, 0, 1]])
    a = np.radians(vergence_deg)
    R = np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])
    return K, R, -R @ np.array([baseline_m, 0.0, 0.0])


def project(K: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Pixels (n, 2) of camera-frame points (n, 3)."""
    p = X @ K.T
    return p[:, :2] / p[:, 2:]


def inject_mismatches(
    uv_R: np.ndarray, count: int, rng: np.random.Generator, min_shift_px: float = 3.0
) -> tuple[np.ndarray, np.ndarray]:
    """Stereo mismatches for testing the depth-ratio filter (seed 003 §III-A.1): ``count``
    of the right-image points permuted among themselves.

    Parameters
    ----------
    uv_R : (n, 2) right-image pixels of correct matches.
    count : how many matches to re-pair (at most n).
    rng : the draws (two permutations, in this order).
    min_shift_px : a re-paired point counts as injected only if it moved farther than this.

    Returns
    -------
    (uv_R2, injected): the right pixels with the re-pairings, and the (n,) boolean mask of
    the matches that are now wrong.
    """
    n = len(uv_R)
    bad = rng.permutation(n)[:count]
    uv_R2 = uv_R.copy()
    uv_R2[bad] = uv_R[rng.permutation(bad)]
    injected = np.zeros(n, bool)
    injected[bad] = np.linalg.norm(uv_R2[bad] - uv_R[bad], axis=1) > min_shift_px
    return uv_R2, injected


def rotation(rng: np.random.Generator, max_deg: float) -> np.ndarray:
    """A random rotation of angle uniform in [0, max_deg] about a random axis."""
    from camproj.g2f.gross import rotation_exp

    u = rng.normal(size=3)
    return rotation_exp(u / np.linalg.norm(u) * np.radians(rng.uniform(0, max_deg)))


def planar_view_pair(
    rng: np.random.Generator,
    n_points: int = 80,
    d_star_m: float = 0.3,
    max_tilt_deg: float = 30.0,
    max_rot_deg: float = 20.0,
    max_shift_m: float = 0.05,
    noise_px: float = 0.5,
) -> dict:
    """A template view and a current stereo view of a textured plane (the fine-motion
    geometry of seed 003 §III-B.1): the plane n*^T X = d* in the template frame, the current
    left camera X_c = R X_* + t, the right camera by :func:`stereo_rig`. Returns the pixels
    (template, left, right; points visible in all three, noise added to left and right)
    and the truth R, t, n, d."""
    K, R_s, T_s = stereo_rig()
    n = rotation(rng, max_tilt_deg) @ np.array([0.0, 0.0, 1.0])
    if n[2] < 0:
        n = -n
    R = rotation(rng, max_rot_deg)
    t = rng.uniform(-max_shift_m, max_shift_m, 3)
    uv_t = np.column_stack([rng.uniform(20, 300, 4 * n_points), rng.uniform(20, 220, 4 * n_points)])
    m = np.column_stack([uv_t, np.ones(len(uv_t))]) @ np.linalg.inv(K).T
    X = m * (d_star_m / (m @ n))[:, None]
    Xc = X @ R.T + t
    Xr = Xc @ R_s.T + T_s
    uv_c, uv_r = project(K, Xc), project(K, Xr)
    ok = (Xc[:, 2] > 0.05) & (Xr[:, 2] > 0.05)
    for uv in (uv_c, uv_r):
        ok &= (uv[:, 0] > 0) & (uv[:, 0] < 319) & (uv[:, 1] > 0) & (uv[:, 1] < 239)
    idx = np.nonzero(ok)[0][:n_points]
    return {
        "K": K,
        "R_s": R_s,
        "T_s": T_s,
        "uv_template": uv_t[idx],
        "uv": uv_c[idx] + rng.normal(0, noise_px, (len(idx), 2)),
        "uv_right": uv_r[idx] + rng.normal(0, noise_px, (len(idx), 2)),
        "R": R,
        "t": t,
        "n": n,
        "d_star_m": d_star_m,
    }


def decomposition_trial(rng: np.random.Generator, **kw: float) -> dict | None:
    """One random pose: the homography from the noisy matches, its decompositions, and
    whether (a) cheirality alone and (b) the stereo third view pick the true solution
    (the one whose R is nearest the truth). None when fewer than 8 points are visible."""
    from camproj.g2f import fine

    v = planar_view_pair(rng, **kw)
    if len(v["uv"]) < 8:
        return None
    h = fine.find_homography(v["uv_template"], v["uv"])
    if h["G"] is None:
        return None
    sols = fine.decompose(h["G"], v["K"], v["uv_template"])
    if not sols:
        return None
    err = [np.linalg.norm(s["R"] - v["R"]) + np.linalg.norm(s["n"] - v["n"]) for s in sols]
    truth = int(np.argmin(err))
    ch = fine.choose_by_cheirality(sols, v["uv_template"], v["K"])
    st, _ = fine.choose_by_stereo(
        sols, v["uv_template"], v["uv_right"], v["K"], v["K"], v["R_s"], v["T_s"], v["uv"]
    )
    return {"n_solutions": len(sols), "cheirality": ch == truth, "stereo": st == truth}
