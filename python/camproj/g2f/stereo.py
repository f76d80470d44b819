"""Sparse stereo of the gross motion (seed 003 §III-A.1, Eqs. 2-3).

Conventions: the stereo extrinsics (R_s, T_s) of the seed map a point of the left camera
frame to the right one, X_R = R_s X_L + T_s (Eq. 2), i.e. ``T_R_L``'s rotation and
translation; normalised homogeneous image points m = K^{-1} [u v 1]^T; depths z in metres
along each camera's optical axis, so X_L = z_L m_L and X_R = z_R m_R.
"""

from __future__ import annotations

import numpy as np

INCH_M = 0.0254
# The disparity error (px) behind the depth-scaled thresholds (:func:`depth_error_m`): the
# normal vote's plane threshold and the POI window's depth extent. Chosen on the g2f-stereo
# tuning seed (``--seed 0``) among 0-3 px (docs/parameters.md).
DISPARITY_ERR_PX = 0.5
# Dense block matching for the vote beyond 0.6 m (:func:`dense_cloud`, issue #16's fifth
# round): block side, SGBM's smoothness penalties (none: winner-take-all block matching
# with the sub-pixel fit), and the disparity error behind the vote's plane threshold for
# its points. Chosen on the g2f-stereo tuning seed 0 (docs/parameters.md).
DENSE_BLOCK_PX = 5
DENSE_SMOOTH = (0.0, 0.0)
DENSE_DISPARITY_ERR_PX = 0.15


def depth_error_m(z_m: np.ndarray | float, f_px: float, baseline_m: float,
                  disparity_px: float = DISPARITY_ERR_PX) -> np.ndarray | float:  # fmt: skip
    """The depth error of Eq. 3 for a disparity error of ``disparity_px``.

    For the nearly parallel pair of seed 003 (R_s ~ I, T_s ~ (-b, 0, 0)) the first row of
    Eq. 3, J z = R_s m_L, reads (z_R/z_L) x_R + b / z_L = x_L; with z_R ~ z_L it gives
    1 / z_L = (x_L - x_R) / b = d / (f b), d the disparity in pixels, so z = f b / d and
    |dz/dd| = z^2 / (f b): the error grows with the square of the depth. Returns
    ``disparity_px * z^2 / (f b)`` (metres)."""
    z = np.asarray(z_m, float)
    return disparity_px * z * z / (f_px * baseline_m)


def sift_features(image: np.ndarray, n_features: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """SIFT keypoints (n, 2) float64 px and descriptors (n, 128) float32 of a grey image
    (Lowe, IJCV 2004; seed 003 §III-A.1 picks SIFT for its invariance)."""
    import cv2

    sift = cv2.SIFT_create(nfeatures=n_features)
    kps, des = sift.detectAndCompute(image, None)
    if des is None:
        return np.zeros((0, 2)), np.zeros((0, 128), np.float32)
    return np.array([k.pt for k in kps], np.float64), des.astype(np.float32)


def normalised(K: np.ndarray, uv_px: np.ndarray) -> np.ndarray:
    """Homogeneous normalised coordinates m = K^{-1} [u v 1]^T of pixels (n, 2) -> (n, 3)."""
    uv1 = np.column_stack([uv_px, np.ones(len(uv_px))])
    return uv1 @ np.linalg.inv(K).T


def fundamental(K_L: np.ndarray, K_R: np.ndarray, R_s: np.ndarray, T_s: np.ndarray) -> np.ndarray:
    """F with [u_R 1] F [u_L 1]^T = 0 from the extrinsics: F = K_R^{-T} [T_s]x R_s K_L^{-1}."""
    t = np.asarray(T_s, float)
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    return np.linalg.inv(K_R).T @ tx @ R_s @ np.linalg.inv(K_L)


def epipolar_distance_px(F: np.ndarray, uv_L: np.ndarray, uv_R: np.ndarray) -> np.ndarray:
    """Distance (px) of each right point to the epipolar line F [u_L 1]^T of its left point."""
    line = np.column_stack([uv_L, np.ones(len(uv_L))]) @ F.T
    x = np.column_stack([uv_R, np.ones(len(uv_R))])
    return np.abs((line * x).sum(axis=1)) / np.maximum(np.hypot(line[:, 0], line[:, 1]), 1e-12)


def match_stereo(
    des_L: np.ndarray,
    des_R: np.ndarray,
    uv_L: np.ndarray,
    uv_R: np.ndarray,
    F: np.ndarray | None = None,
    *,
    ratio: float = 0.8,
    epipolar_px: float = 2.0,
    ransac_px: float = 1.5,
) -> np.ndarray:
    """Left-right SIFT matches under the epipolar constraint (seed 003 §III-A.1: "SIFT
    descriptors from left and right cameras (matched through epipolar constraints)", and
    "geometry RANSAC is used to get rid of many outliers").

    Parameters
    ----------
    des_L, des_R : (n, 128) float32 descriptors; uv_L, uv_R : (n, 2) their pixels.
    F : fundamental matrix from the calibration (:func:`fundamental`); None estimates it
        by ``cv2.findFundamentalMat`` RANSAC on the ratio-test matches.
    ratio : Lowe's ratio test on the two nearest right descriptors.
    epipolar_px : largest distance to the epipolar line (known F).
    ransac_px : RANSAC threshold when F is estimated.

    Returns
    -------
    (m, 2) int array of (left index, right index).
    """
    import cv2

    if len(des_L) < 2 or len(des_R) < 2:
        return np.zeros((0, 2), int)
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(des_L, des_R, k=2)
    pairs = [
        (m[0].queryIdx, m[0].trainIdx)
        for m in knn
        if len(m) == 2 and m[0].distance < ratio * m[1].distance
    ]
    if not pairs:
        return np.zeros((0, 2), int)
    P = np.array(pairs, int)
    if F is not None:
        keep = epipolar_distance_px(F, uv_L[P[:, 0]], uv_R[P[:, 1]]) < epipolar_px
        return P[keep]
    if len(P) < 8:
        return P[:0]
    _, mask = cv2.findFundamentalMat(
        uv_L[P[:, 0]].astype(np.float32),
        uv_R[P[:, 1]].astype(np.float32),
        cv2.FM_RANSAC,
        ransac_px,
        0.999,
    )
    return P[:0] if mask is None else P[mask.ravel() > 0]


def stereo_depth(
    m_L: np.ndarray, m_R: np.ndarray, R_s: np.ndarray, T_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares depths of matched points (seed 003 Eq. 3).

    From Eq. 2 with X_L = z_L m_L, X_R = z_R m_R: z_R m_R = z_L R_s m_L + T_s; dividing by
    z_L gives J z = R_s m_L with J = [m_R, -T_s] (3 x 2) and z = [z_R / z_L, 1 / z_L], three
    equations in two unknowns, solved per point as z = (J^T J)^{-1} J^T R_s m_L.

    Parameters
    ----------
    m_L, m_R : (n, 3) normalised homogeneous coordinates (:func:`normalised`).
    R_s, T_s : the stereo extrinsics, left -> right (T_s in metres).

    Returns
    -------
    z_L_m, z_R_m : (n,) depths in the left and right frames, metres;
    ratio : (n,) z_R / z_L (the first unknown), the quantity of the depth-ratio filter;
    residual : (n,) |J z - R_s m_L|, the least-squares residual of Eq. 3 (normalised image
        units: times the focal length it is roughly the epipolar error in pixels).
    """
    m_L = np.asarray(m_L, float)
    m_R = np.asarray(m_R, float)
    T = np.asarray(T_s, float).reshape(3)
    b = m_L @ np.asarray(R_s, float).T  # R_s m_L, (n, 3)
    # J^T J = [[m_R.m_R, -m_R.T], [-m_R.T, T.T]], J^T b = [m_R.b, -T.b]
    a11 = (m_R * m_R).sum(axis=1)
    a12 = -(m_R @ T)
    a22 = float(T @ T)
    r1 = (m_R * b).sum(axis=1)
    r2 = -(b @ T)
    det = a11 * a22 - a12 * a12
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (a22 * r1 - a12 * r2) / det
        inv_zL = (a11 * r2 - a12 * r1) / det
        z_L = 1.0 / inv_zL
    res = m_R * ratio[:, None] - T[None, :] * inv_zL[:, None] - b
    return z_L, ratio * z_L, ratio, np.linalg.norm(res, axis=1)


def depth_ratio_inliers(
    ratio: np.ndarray,
    k_sigma: float = 3.0,
    floor: float = 2e-3,
    iterations: int = 5,
    residual: np.ndarray | None = None,
    residual_max: float = 1.5,
) -> np.ndarray:
    """The depth-ratio filter of seed 003 §III-A.1: matches whose z_R / z_L deviates from
    the mean ratio by more than a threshold are removed as mismatches.

    The seed thresholds on the deviation from the mean over all points; a mean over points
    that include the mismatches is pulled by them, so the mean and the standard deviation
    are re-estimated ``iterations`` times over the current inliers (sigma clipping), the
    threshold being max(k_sigma * std, floor).

    Measured (tests/test_g2f.py, 6 cm baseline, 2 deg vergence, 0.3 px noise): the ratio
    alone rejects about a third of random left-right re-pairings, because for a pair
    whose rows differ by dy the least-squares ratio moves by about y dy / (1 + y^2) (y the
    normalised row): nothing near the image's middle row. So the Eq. 3 residual
    |J z - R_s m_L| is thresholded too when ``residual`` (in pixels: the residual times
    the focal length) is given: the ratio z_R / z_L that the solved depth implies through
    Eq. 2 must agree with the solved ratio, which is the same consistency the seed's test
    aims at, measured on all three rows instead of its spread alone.

    Returns a boolean mask (n,). Non-finite ratios are outliers.
    """
    r = np.asarray(ratio, float)
    base = np.isfinite(r)
    if residual is not None:
        base &= np.asarray(residual, float) <= residual_max
    keep = base.copy()
    for _ in range(iterations):
        if keep.sum() < 2:
            break
        mu, sd = r[keep].mean(), r[keep].std()
        new = base & (np.abs(r - mu) <= max(k_sigma * sd, floor))
        if np.array_equal(new, keep):
            break
        keep = new
    return keep


def poi_window(X_L_m: np.ndarray, poi_L_m: np.ndarray, side_m: float = 6 * INCH_M,
               depth_half_m: float | None = None) -> np.ndarray:  # fmt: skip
    """Points inside the window around the point of interest (seed 003 §III-A.1: "a six
    cubic inch window", read as a box six inches, 0.1524 m, on a side, centred on the 3-D
    point of the user's selection, in the left camera frame). ``depth_half_m`` (when
    larger than side_m / 2) stretches it along the optical axis, where Eq. 3's error lies
    (:func:`depth_error_m`). Returns a mask (n,)."""
    d = np.abs(np.asarray(X_L_m, float) - np.asarray(poi_L_m, float).reshape(1, 3))
    hz = side_m / 2 if depth_half_m is None else max(side_m / 2, depth_half_m)
    return (d[:, 0] <= side_m / 2) & (d[:, 1] <= side_m / 2) & (d[:, 2] <= hz)


def background_filter(z_m: np.ndarray, k_sigma: float = 3.0, iterations: int = 5) -> np.ndarray:
    """The last filter of §III-A.1: "nearby objects in the background are removed by running
    statistics on the depths ... and removing those with high variance". Iterated around
    the median depth (sigma clipping, the threshold k_sigma std, at least 1 cm), so a
    background cluster behind the object, a minority of the window's points, is cut.
    Returns a mask (n,)."""
    z = np.asarray(z_m, float)
    keep = np.isfinite(z)
    for _ in range(iterations):
        if keep.sum() < 3:
            break
        mu, sd = np.median(z[keep]), z[keep].std()
        new = np.isfinite(z) & (np.abs(z - mu) <= max(k_sigma * sd, 0.01))
        if np.array_equal(new, keep):
            break
        keep = new
    return keep


def poi_point(
    uv_L: np.ndarray, X_L_m: np.ndarray, poi_px: np.ndarray, K_L: np.ndarray, k: int = 5
) -> np.ndarray:
    """The 3-D point of the user's selection: the ray through the selected pixel at the
    median depth of the k cloud points nearest to it in the image (metres, left frame)."""
    d = np.hypot(*(np.asarray(uv_L, float) - np.asarray(poi_px, float)).T)
    near = np.argsort(d)[:k]
    z = float(np.median(X_L_m[near, 2]))
    return normalised(K_L, np.asarray(poi_px, float).reshape(1, 2))[0] * z


def object_cloud(
    uv_L: np.ndarray,
    uv_R: np.ndarray,
    K_L: np.ndarray,
    K_R: np.ndarray,
    R_s: np.ndarray,
    T_s: np.ndarray,
    poi_px: np.ndarray,
    *,
    window_m: float = 6 * INCH_M,
    window_depth_k: float = 2.0,
) -> dict:
    """The §III-A.1 chain on matched pixels: Eq. 3 depths, the depth-ratio filter, the POI
    window (in metres; its depth extent at least ``window_depth_k`` times
    :func:`depth_error_m` at the selection's depth: at 1.2 m the 6 cm baseline's depth
    error is 4 cm per 0.5 px of disparity, against the 7.6 cm half-window), the
    background statistics. Returns a dict of X_L_m (kept points, left frame), keep (mask
    over the matches), poi_L_m and the per-stage masks."""
    m_L, m_R = normalised(K_L, uv_L), normalised(K_R, uv_R)
    z_L, _, ratio, res = stereo_depth(m_L, m_R, R_s, T_s)
    X = m_L * z_L[:, None]
    ok_ratio = depth_ratio_inliers(ratio, residual=res * K_L[0, 0]) & (z_L > 0)
    keep = ok_ratio.copy()
    poi = np.full(3, np.nan)
    if keep.sum() >= 1:
        poi = poi_point(uv_L[keep], X[keep], poi_px, K_L)
        b = float(np.linalg.norm(T_s))
        keep &= poi_window(X, poi, window_m, window_depth_k * depth_error_m(poi[2], K_L[0, 0], b))
    if keep.sum() >= 3:
        sub = background_filter(X[keep, 2])
        idx = np.nonzero(keep)[0]
        keep[idx[~sub]] = False
    return {"X_L_m": X[keep], "keep": keep, "ratio_ok": ok_ratio, "poi_L_m": poi, "z_L_m": z_L}


def dense_matches(
    left: np.ndarray,
    right: np.ndarray,
    K_L: np.ndarray,
    K_R: np.ndarray,
    R_s: np.ndarray,
    T_s: np.ndarray,
    *,
    block_px: int = DENSE_BLOCK_PX,
    max_disparity_px: int = 64,
    step_px: int = 1,
    smooth: tuple[float, float] = DENSE_SMOOTH,
) -> tuple[np.ndarray, np.ndarray]:
    """Dense left-right correspondences by semi-global block matching (Hirschmüller, PAMI
    2008; ``cv2.StereoSGBM``) on the pair rectified with the nominal calibration
    (``cv2.stereoRectify``), returned as pixel pairs of the original images, so that Eq. 3
    (:func:`stereo_depth`) and the §III-A.1 filters (:func:`object_cloud`) run on them as on
    the SIFT matches.

    Why (issue #16, fifth round): beyond 0.6 m a 6 x 15 cm face is 14-20 px wide and SIFT
    finds 0-4 matched keypoints on it, too few for the seed's vote (§III-A.1 needs a cloud);
    block matching gives a correspondence at every textured pixel of the face, with the
    disparity refined to 1/16 px (SGBM's parabolic sub-pixel fit), and a left-right check
    (``disp12MaxDiff`` 1 px) and uniqueness ratio (10 %) that drop ambiguous pixels. The
    seed matches SIFT only; this is ours.

    A rectified left pixel (u, v) with disparity d pairs with (u - d, v) in the rectified
    right image; each is carried back to its original camera by the rectification's
    rotations (R1, R2) and the original intrinsics. ``step_px`` subsamples the pixels;
    ``smooth`` are SGBM's penalties P1, P2 per pixel of the block (OpenCV suggests 8, 32;
    on the tuning views they pulled a face turned 30° toward the fronto-parallel prototype:
    0, 0, i.e. each pixel's own best block, won).
    Returns (uv_L, uv_R), each (n, 2) px."""
    import cv2

    H, W = left.shape
    R1, R2, P1, P2, _, _, _ = cv2.stereoRectify(
        np.asarray(K_L, float), None, np.asarray(K_R, float), None, (W, H),
        np.asarray(R_s, float), np.asarray(T_s, float).reshape(3, 1), alpha=0,
    )  # fmt: skip
    maps = [
        cv2.initUndistortRectifyMap(K, None, R, P, (W, H), cv2.CV_32FC1)
        for K, R, P in ((K_L, R1, P1), (K_R, R2, P2))
    ]
    rl, rr = (cv2.remap(im, *mp, cv2.INTER_LINEAR) for im, mp in zip((left, right), maps))
    b = int(block_px)
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=int(max_disparity_px), blockSize=b,
        P1=int(smooth[0] * b * b), P2=int(smooth[1] * b * b), disp12MaxDiff=1, uniquenessRatio=10,
        speckleWindowSize=50, speckleRange=2,
    )  # fmt: skip
    disp = sgbm.compute(rl, rr).astype(np.float64) / 16.0
    v, u = np.mgrid[0:H:step_px, 0:W:step_px]
    d = disp[v, u]
    ok = d > 0.5
    u, v, d = u[ok].astype(float), v[ok].astype(float), d[ok]

    def back(P: np.ndarray, R: np.ndarray, K: np.ndarray, uu: np.ndarray) -> np.ndarray:
        # rectified pixel -> ray in the rectified frame -> original camera -> original pixel
        ray = np.column_stack([uu, v, np.ones(len(v))]) @ np.linalg.inv(P[:3, :3]).T
        x = ray @ R  # R maps original to rectified: R^T ray, written row-wise
        x = x @ np.asarray(K, float).T
        return x[:, :2] / x[:, 2:]

    return back(P1, R1, K_L, u), back(P2, R2, K_R, u - d)


def dense_cloud(left: np.ndarray, right: np.ndarray, K_L: np.ndarray, K_R: np.ndarray,
                R_s: np.ndarray, T_s: np.ndarray, poi_px: np.ndarray) -> dict:  # fmt: skip
    """:func:`object_cloud` on :func:`dense_matches` instead of SIFT: the same Eq. 3 depths,
    depth-ratio and residual filter, POI window and background statistics, on a
    correspondence at every textured pixel. Returns object_cloud's dict plus ``uv_L``
    (all dense left pixels; ``keep`` indexes them) and ``n_dense``."""
    uv_L, uv_R = dense_matches(left, right, K_L, K_R, R_s, T_s)
    if len(uv_L) < 5:
        return {"X_L_m": np.zeros((0, 3)), "keep": np.zeros(len(uv_L), bool), "uv_L": uv_L,
                "n_dense": len(uv_L), "poi_L_m": np.full(3, np.nan)}  # fmt: skip
    cl = object_cloud(uv_L, uv_R, K_L, K_R, R_s, T_s, poi_px)
    return {**cl, "uv_L": uv_L, "n_dense": len(uv_L)}
