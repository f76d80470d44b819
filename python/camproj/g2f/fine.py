"""Fine motion of seed 003 §III-B.1: ferns matching against the template, the homography,
its Euclidean decomposition disambiguated by the stereo third view, Phase I (Eq. 7) and
Phase II (Eqs. 6, 8-12) with the field-of-view switching, mapped to a Panda twist.

Conventions. Template (desired) camera frame F_*, current left camera F_c, right camera
F_R. Pixel homography G: u_c ~ G u_*; Euclidean H = K^{-1} G K_* = R + (t / d*) n*^T with
X_c = R X_* + t (R = R_c_*, the desired frame's orientation seen from the current one),
n* the template plane's unit normal in F_* (n*^T X_* = d* > 0 for the plane's points).
The stereo extrinsics X_R = R_s X_c + T_s (seed Eq. 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from camproj.g2f.gross import rotation_log

# ---- ferns matching ------------------------------------------------------------------


def ferns_draws(
    n_ferns: int = 30,
    depth: int = 10,
    patch_radius: int = 15,
    n_warps: int = 300,
    center_px: tuple[float, float] = (160.0, 120.0),
    seed: int = 0,
    max_rotation_deg: float = 30.0,
    scale_range: tuple[float, float] = (0.75, 1.35),
    max_tilt: float = 0.35,
) -> tuple[np.ndarray, np.ndarray]:
    """The random draws of ferns training (Özuysal et al. 2010, Sec. 3): comparison pairs
    (n_ferns, depth, 4) int32 uniform in [-patch_radius, patch_radius], and n_warps affine
    maps (n_warps, 2, 3) about ``center_px``, A = R(theta) R(-phi) diag(l1, l2) R(phi)
    (their random affine deformation), theta within +-max_rotation_deg (gross motion has
    roughly aligned the view), l1, l2 log-uniform in scale_range, phi uniform, plus a
    small translation. The first warp is the identity."""
    rng = np.random.default_rng(seed)
    pairs = rng.integers(-patch_radius, patch_radius + 1, (n_ferns, depth, 4)).astype(np.int32)
    warps = np.zeros((n_warps, 2, 3))
    c = np.asarray(center_px, float)

    def rot(a: float) -> np.ndarray:
        return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])

    for i in range(n_warps):
        if i == 0:
            L = np.eye(2)
        else:
            th = np.radians(rng.uniform(-max_rotation_deg, max_rotation_deg))
            ph = rng.uniform(0, np.pi)
            s = np.exp(rng.uniform(*np.log(scale_range)))
            tilt = np.exp(rng.uniform(-max_tilt, max_tilt))
            L = rot(th) @ rot(-ph) @ np.diag([s * tilt, s / tilt]) @ rot(ph)
        t = c - L @ c + (rng.uniform(-2, 2, 2) if i else 0.0)
        warps[i, :, :2], warps[i, :, 2] = L, t
    return pairs, warps


def fast_keypoints(image: np.ndarray, n: int, margin_px: int, threshold: int = 20) -> np.ndarray:
    """The n strongest FAST corners (Rosten and Drummond, ECCV 2006; non-max suppressed)
    at least margin_px from the border: (m, 2) int32 (x, y)."""
    import cv2

    det = cv2.FastFeatureDetector_create(threshold=threshold, nonmaxSuppression=True)
    kps = det.detect(image, None)
    H, W = image.shape
    pts = [
        (k.response, int(round(k.pt[0])), int(round(k.pt[1])))
        for k in kps
        if margin_px <= k.pt[0] < W - margin_px and margin_px <= k.pt[1] < H - margin_px
    ]
    pts.sort(key=lambda p: -p[0])
    out = np.array([(x, y) for _, x, y in pts[:n]], np.int32).reshape(-1, 2)
    return out


@dataclass
class FernsMatcher:
    """A template's ferns (trained in the C++ core) and the matching of a live image.

    Attributes: model (camproj._core.FernsModel), template_kp (C, 2) px.
    """

    model: object
    template_kp: np.ndarray
    margin_px: int

    @staticmethod
    def train(
        template: np.ndarray,
        n_keypoints: int = 120,
        n_ferns: int = 30,
        depth: int = 10,
        patch_radius: int = 15,
        box_radius: int = 2,
        n_warps: int = 300,
        seed: int = 0,
    ) -> FernsMatcher:
        """Template keypoints (FAST), random draws (:func:`ferns_draws`), then the C++
        training (camproj._core.ferns_train)."""
        from camproj import _core

        margin = patch_radius + box_radius + 1
        kp = fast_keypoints(template, n_keypoints, margin)
        if len(kp) == 0:
            raise ValueError("template: no FAST keypoint; is it textured?")
        H, W = template.shape
        pairs, warps = ferns_draws(
            n_ferns, depth, patch_radius, n_warps, ((W - 1) / 2, (H - 1) / 2), seed
        )
        model = _core.ferns_train(
            np.ascontiguousarray(template),
            kp,
            pairs,
            warps,
            patch_radius=patch_radius,
            box_radius=box_radius,
            background=int(np.median(template)),
        )
        return FernsMatcher(model, kp, margin)

    def match(self, image: np.ndarray, n_query: int = 400, min_margin: float = 2.0) -> dict:
        """Ferns matches of a live image: FAST keypoints classified, those with a margin
        of at least ``min_margin`` (log-probability) kept, one query per template
        keypoint (the best score). Returns uv (m, 2) live px, uv_template (m, 2), cls."""
        from camproj import _core

        q = fast_keypoints(image, n_query, self.margin_px, threshold=15)
        if len(q) == 0:
            return {
                "uv": np.zeros((0, 2)),
                "uv_template": np.zeros((0, 2)),
                "cls": np.zeros(0, int),
            }
        r = _core.ferns_classify(self.model, np.ascontiguousarray(image), q)
        ok = (r["cls"] >= 0) & (r["margin"] >= min_margin)
        idx = np.nonzero(ok)[0]
        best: dict[int, int] = {}
        for i in idx:
            c = int(r["cls"][i])
            if c not in best or r["score"][i] > r["score"][best[c]]:
                best[c] = i
        sel = np.array(sorted(best.values()), int)
        cls = r["cls"][sel].astype(int)
        return {
            "uv": q[sel].astype(np.float64),
            "uv_template": self.template_kp[cls].astype(np.float64),
            "cls": cls,
        }


# ---- homography and its decomposition --------------------------------------------------

#: The stereo third view's score and loss (docs/parameters.md: chosen on g2f-stereo --seed 0).
STEREO_SCORE = "inverse_depth"
STEREO_LOSS = "huber"
#: Huber's threshold on disparity residuals, px (~2 x the 0.5 px disparity error).
HUBER_PX = 1.0
#: Left-right ferns pairs farther than this from their epipolar line are left out, px.
EPIPOLAR_PX = 1.0


def find_homography(uv_template: np.ndarray, uv: np.ndarray, ransac_px: float = 3.0) -> dict:
    """G with u ~ G u_template by cv2.findHomography RANSAC; dict of G (None when it
    fails) and the inlier mask."""
    import cv2

    if len(uv) < 4:
        return {"G": None, "inliers": np.zeros(len(uv), bool)}
    G, mask = cv2.findHomography(
        uv_template.astype(np.float64), uv.astype(np.float64), cv2.RANSAC, ransac_px
    )
    if G is None:
        return {"G": None, "inliers": np.zeros(len(uv), bool)}
    return {"G": G, "inliers": mask.ravel() > 0}


def decompose(G: np.ndarray, K: np.ndarray, uv_template: np.ndarray) -> list[dict]:
    """The Euclidean decompositions (R, t/d*, n*) of G (cv2.decomposeHomographyMat, Malis
    and Vargas, INRIA RR-6303, 2007), each with the sign of (t, n) that puts the template
    points on the plane's visible side (n*^T m* > 0: the reference-point visibility test,
    by majority), duplicates dropped: two solutions remain in general. OpenCV's
    pure-rotation answer (t = n = 0) becomes R projected on SO(3), t = 0, n* = [0, 0, 1].
    Returns a list of dicts R, t_d (t / d*), n (n*)."""
    import cv2

    _, Rs, ts, ns = cv2.decomposeHomographyMat(G, K)
    m = np.column_stack([uv_template, np.ones(len(uv_template))]) @ np.linalg.inv(K).T
    out = []
    for R, t, n in zip(Rs, ts, ns):
        n, t = n.ravel(), t.ravel()
        if np.linalg.norm(n) < 1e-9:
            # OpenCV's pure-rotation case (H's singular values nearly equal, e.g. at the end
            # of Phase II): R = H unnormalised, t = n = 0. R is projected onto SO(3); with
            # t = 0 the normal does not enter H, and n* = optical axis is used by Eq. 6.
            U, _, Vt = np.linalg.svd(R)
            R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
            n, t = np.array([0.0, 0.0, 1.0]), np.zeros(3)
        if np.mean(m @ n > 0) < 0.5:
            # (t, n) and (-t, -n) give the same H: the sign that puts the plane in front
            # of the majority of the template points (all of them for a well-conditioned H;
            # near H = I, t -> 0, the normal is ill-conditioned and a strict test can reject
            # all four). OpenCV returns both signs; the duplicates are dropped below.
            n, t = -n, -t
        if not any(np.allclose(R, o["R"]) and np.allclose(n, o["n"]) for o in out):
            out.append({"R": R, "t_d": t, "n": n})
    return out


def _in_front(sol: dict, m_t: np.ndarray) -> bool:
    """Cheirality in the current view: every template point, on the plane n*^T X = 1 (unit
    d*), has positive depth in the current camera."""
    X = m_t / (m_t @ sol["n"])[:, None]
    Xc = X @ sol["R"].T + sol["t_d"]
    return bool(np.all(Xc[:, 2] > 0))


def choose_by_cheirality(sols: list[dict], uv_template: np.ndarray, K: np.ndarray) -> int:
    """Cheirality alone: the first solution whose template points lie in front of both the
    template and the current camera (what a monocular system can do), -1 if none."""
    m_t = np.column_stack([uv_template, np.ones(len(uv_template))]) @ np.linalg.inv(K).T
    for i, s in enumerate(sols):
        if _in_front(s, m_t):
            return i
    return -1


def right_transfer_error_px(
    sol: dict,
    uv_template: np.ndarray,
    uv_right: np.ndarray,
    K: np.ndarray,
    K_R: np.ndarray,
    R_s: np.ndarray,
    T_s: np.ndarray,
) -> tuple[float, float]:
    """How well a candidate explains the right camera's view (the seed's "third view").

    A template point m*_i on the candidate plane is X*_i = d* m*_i / (n*^T m*_i); in the
    right camera X_R,i = d* a_i + T_s with a_i = R_s (R m*_i / (n*^T m*_i) + t/d*). The only
    unknown is the scale d*: the least-squares solution of the collinearity
    (d* a_i + T_s) x m_R,i = 0 is d* = -sum (a_i x m_R,i).(T_s x m_R,i) / sum |a_i x m_R,i|^2.
    Returns (median reprojection error px in the right image, d* metres).
    """
    Ki = np.linalg.inv(K)
    m_t = np.column_stack([uv_template, np.ones(len(uv_template))]) @ Ki.T
    m_r = np.column_stack([uv_right, np.ones(len(uv_right))]) @ np.linalg.inv(K_R).T
    a = (m_t / (m_t @ sol["n"])[:, None]) @ sol["R"].T + sol["t_d"]
    a = a @ np.asarray(R_s).T
    T = np.asarray(T_s, float).reshape(3)
    axm = np.cross(a, m_r)
    txm = np.cross(np.broadcast_to(T, m_r.shape), m_r)
    den = float((axm * axm).sum())
    if den <= 0:
        return np.inf, np.nan
    d = -float((axm * txm).sum()) / den
    if not d > 0:
        return np.inf, d
    X = d * a + T
    if np.any(X[:, 2] <= 0):
        return np.inf, d
    uv = X @ np.asarray(K_R).T
    uv = uv[:, :2] / uv[:, 2:]
    return float(np.median(np.linalg.norm(uv - uv_right, axis=1))), d


def _robust_cost(r_px: np.ndarray, loss: str, delta_px: float | None = None) -> float:
    """The aggregate of per-point residuals (pixels): ``median`` (round 3), ``huber`` (sum
    of Huber's loss, quadratic within ``delta_px``, linear beyond) or ``sq`` (sum of
    squares)."""
    r = np.abs(np.asarray(r_px, float))
    delta_px = HUBER_PX if delta_px is None else delta_px
    if loss == "median":
        return float(np.median(r))
    if loss == "sq":
        return float((r * r).sum())
    if loss == "huber":
        q = np.minimum(r, delta_px)
        return float((0.5 * q * q + delta_px * (r - q)).sum())
    raise ValueError(f"loss: expected median, huber or sq, got {loss!r}")


def inverse_depth_residuals_px(
    sol: dict,
    uv_left: np.ndarray,
    uv_right: np.ndarray,
    K: np.ndarray,
    K_R: np.ndarray,
    R_s: np.ndarray,
    T_s: np.ndarray,
) -> np.ndarray:
    """How well a candidate's plane explains the stereo depths of the face's matched points
    (seed 003 §III-B.1's "third view", with Eq. 3's depths).

    The candidate's plane in the current left frame has the normal n = R n* and a distance d: a
    point seen at m (normalised) on it has the inverse depth 1/Z = (n^T m) / d, linear in m. Each
    left-right ferns pair gives 1/z_L by Eq. 3 (:func:`camproj.g2f.stereo.stereo_depth`), measured
    in disparity, so its noise is nearly the same for every point (~0.5 px times 1/(f b)); a pair
    farther than ``EPIPOLAR_PX`` from its epipolar line (the nominal extrinsics) is another point
    matched on the right (ferns' right-image matches never pass the homography's RANSAC) and is left
    out. The one unknown 1/d is fitted by iteratively reweighted least squares (Huber,
    ``HUBER_PX``); the residuals are returned in disparity pixels (f b |1/z_L - (n^T m)/d|). The two
    candidates explain the left image equally (the same H) and differ only in the depth field they
    predict: this compares them where the stereo pair measures it, and weighs every point by the
    disparity noise it carries rather than by its share of a median. Inf residuals when the plane
    puts the points behind the camera."""
    return _plane_residuals_px(sol, *_stereo_inverse_depths(uv_left, uv_right, K, K_R, R_s, T_s))


def _stereo_inverse_depths(
    uv_left: np.ndarray, uv_right: np.ndarray, K: np.ndarray, K_R: np.ndarray,
    R_s: np.ndarray, T_s: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """What :func:`inverse_depth_residuals_px` measures once for every candidate: the
    left points' normalised coordinates m_L and their Eq. 3 inverse depths scaled to
    disparity pixels, f b / z_L (NaN for a pair off its epipolar line)."""
    from camproj.g2f import stereo

    uv_left, uv_right = np.asarray(uv_left, float), np.asarray(uv_right, float)
    F = stereo.fundamental(K, K_R, R_s, T_s)
    epi = stereo.epipolar_distance_px(F, uv_left, uv_right) <= EPIPOLAR_PX
    m_L = stereo.normalised(K, uv_left)
    m_R = stereo.normalised(K_R, uv_right)
    z, _, _, _ = stereo.stereo_depth(m_L, m_R, R_s, T_s)
    z = np.where(epi, z, np.nan)  # a right match off the epipolar line is another point
    fb = float(K[0, 0]) * float(np.linalg.norm(T_s))
    return m_L, fb / np.where(np.abs(z) > 1e-9, z, np.nan)


def plane_distance_m(sol: dict, d_star_m: float) -> float:
    """The current distance of a candidate's plane, given the template's own plane distance
    d* (the template viewpoint's standoff, a fact of the database: seed 003 §III-B builds
    the templates at a known viewpoint, and the gross motion's setpoint, Eq. 5, puts the
    camera that far from the surface). With X_c = R X_* + t and n*^T X_* = d*, the plane in
    the current frame is (R n*)^T X_c = d* + (R n*)^T t = d* (1 + (R n*)^T t/d*): each
    candidate (R, t/d*, n*) predicts its own d. Metres (<= 0: the plane behind the camera).
    """
    n_c = np.asarray(sol["R"]) @ np.asarray(sol["n"])
    return float(d_star_m * (1.0 + n_c @ np.asarray(sol["t_d"])))


def _plane_residuals_px(sol: dict, m_L: np.ndarray, w: np.ndarray,
                        fb_over_d: float | None = None) -> np.ndarray:  # fmt: skip
    """One candidate's residuals of :func:`inverse_depth_residuals_px`, from the pairs'
    :func:`_stereo_inverse_depths`: its plane's 1/d fitted by Huber IRLS, or, when
    ``fb_over_d`` (f b / d, the plane distance known through :func:`plane_distance_m`)
    is given, the plane taken whole with nothing fitted."""
    ok = np.isfinite(w)
    g = m_L @ (np.asarray(sol["R"]) @ np.asarray(sol["n"]))
    if ok.sum() < 3 or np.median(g[ok]) <= 0:
        return np.full(len(w), np.inf)
    wt = np.ones(ok.sum())
    gg, ww = g[ok], w[ok]
    if fb_over_d is not None:
        k = float(fb_over_d)
    else:
        for _ in range(5):
            k = float((wt * gg * ww).sum() / max((wt * gg * gg).sum(), 1e-18))
            r = np.abs(ww - k * gg)
            wt = np.where(r <= HUBER_PX, 1.0, HUBER_PX / np.maximum(r, 1e-12))
    if not k > 0:
        return np.full(len(w), np.inf)
    out = np.full(len(w), np.inf)
    out[ok] = np.abs(w[ok] - k * g[ok])
    return out


def choose_by_stereo(
    sols: list[dict],
    uv_template: np.ndarray,
    uv_right: np.ndarray,
    K: np.ndarray,
    K_R: np.ndarray,
    R_s: np.ndarray,
    T_s: np.ndarray,
    uv_left: np.ndarray | None = None,
    score: str = STEREO_SCORE,
    loss: str = STEREO_LOSS,
    d_star_m: float | None = None,
) -> tuple[int, np.ndarray]:
    """The stereo third view (seed 003 §III-B.1: "one of the solutions is chosen by using the
    third view from ... an auxiliary stereo frame and the extrinsic calibration"): the
    candidate of least cost. ``score="inverse_depth"`` (the default, round 4): the Huber
    cost of :func:`inverse_depth_residuals_px` on the left-right pairs ``uv_left`` /
    ``uv_right``; ``score="transfer"`` (round 3): the median right-image transfer error of
    the template points ``uv_template`` (:func:`right_transfer_error_px`).

    ``d_star_m`` (fifth round): the template's plane distance d*, known to the system (the
    database's viewpoint standoff, the gross motion's d^o of Eq. 5; not simulator truth).
    Each candidate then predicts its plane's current distance (:func:`plane_distance_m`)
    and so the whole inverse-depth field, level and slope: the stereo depths test it with
    nothing fitted, where the free 1/d of round 4 tests only the slope (the normal). None
    keeps round 4's free fit. Returns (index or -1, the costs)."""
    if score == "transfer":
        if loss != "median":
            raise ValueError("loss: the transfer score is the median (round 3)")
        err = np.array(
            [right_transfer_error_px(s, uv_template, uv_right, K, K_R, R_s, T_s)[0] for s in sols]
        )
    elif score == "inverse_depth":
        if uv_left is None:
            raise ValueError("uv_left: the inverse-depth score needs the left pairs")
        pairs = _stereo_inverse_depths(uv_left, uv_right, K, K_R, R_s, T_s)  # once for all
        fb = float(K[0, 0]) * float(np.linalg.norm(T_s))
        err = []
        for s in sols:
            k = None
            if d_star_m is not None:
                d = plane_distance_m(s, d_star_m)
                if not d > 0:
                    err.append(np.inf)
                    continue
                k = fb / d
            r = _plane_residuals_px(s, *pairs, fb_over_d=k)
            err.append(np.inf if np.isinf(r).all() else _robust_cost(r[np.isfinite(r)], loss))
        err = np.array(err)
    else:
        raise ValueError(f"score: expected inverse_depth or transfer, got {score!r}")
    if len(err) == 0 or not np.isfinite(err).any():
        return -1, err
    return int(np.argmin(err)), err


class GoalRotationFilter:
    """The template's orientation, averaged over frames, for Phase II's rotation.

    Each frame's decomposition gives R = R_c_* (seed 003 §III-B.1: "the best rotational
    transform matrix R"); on a 6 x 15 cm face at 0.22 m it moves 2-9° from frame to frame,
    and the seed's rotation law and its end test inherit that noise. The desired camera
    orientation is fixed in the world while the object does not move, so each frame's
    estimate is carried to the arm's frame through the encoders, R_w_* = R_w_c R_c_*
    (Eq. 1's chain), and the last ``window`` of them are averaged: the chordal mean
    (the sum of the matrices projected on SO(3) by SVD; Hartley et al., "Rotation
    averaging", IJCV 2013, Sec. 5.3). An estimate more than ``gate_deg`` from the
    running mean (the other decomposition chosen, a bad homography) is left out once
    ``min_count`` are in. Returns the filtered R_c_* = R_w_c^T mean(R_w_*).

    Parameters
    ----------
    window : int
        Frames averaged.
    gate_deg : float
        Outlier gate around the running mean, degrees.
    """

    def __init__(self, window: int = 15, gate_deg: float = 6.0, min_count: int = 5) -> None:
        self.window, self.gate_deg, self.min_count = window, gate_deg, min_count
        self.R_w_star: list[np.ndarray] = []
        self.mean: np.ndarray | None = None

    def update(self, R_w_c: np.ndarray, R_c_star: np.ndarray) -> np.ndarray:
        R_new = np.asarray(R_w_c) @ np.asarray(R_c_star)
        if self.mean is not None and len(self.R_w_star) >= self.min_count:
            off = np.degrees(np.linalg.norm(rotation_log(self.mean.T @ R_new)))
            if off > self.gate_deg:
                return np.asarray(R_w_c).T @ self.mean
        self.R_w_star = (self.R_w_star + [R_new])[-self.window :]
        U, _, Vt = np.linalg.svd(np.sum(self.R_w_star, axis=0))
        self.mean = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
        return np.asarray(R_w_c).T @ self.mean


# ---- control ----------------------------------------------------------------------------


def log_depth_ratio(sol: dict, m: np.ndarray, m_star: np.ndarray) -> float:
    """Seed 003 Eq. 6 (Malis, Chaumette and Boudet 1999): log(Z/Z*) of a point seen at m
    (current) and m* (template), normalised homogeneous, from the decomposition: with the
    current normal n = R n* and x_h = t/d*, Z/Z* = (1 + n^T x_h) n*^T m* / (n^T m)."""
    n_c = sol["R"] @ sol["n"]
    return float(np.log((1.0 + n_c @ sol["t_d"]) * (sol["n"] @ m_star) / (n_c @ m)))


def phase1_twist(uv: np.ndarray, K: np.ndarray, R_w_c: np.ndarray, k_v: float = 0.5) -> np.ndarray:
    """Phase I, centring (seed 003 Eq. 7): v_w = K_v R_c2w (p^e_c - p^o_c), p^e the centroid of
    the matched features, p^o the image centre, both normalised (K^{-1}) with the third
    component zeroed: x-y translation only. Returns the twist [v_w (m/s), 0, 0, 0]."""
    Ki = np.linalg.inv(K)
    pe = Ki @ np.array([*np.mean(uv, axis=0), 1.0])
    e = np.array([pe[0], pe[1], 0.0])  # p^o = K^{-1} [c_x, c_y, 1] = [0, 0, 1]
    return np.concatenate([k_v * (R_w_c @ e), np.zeros(3)])


def euler_ypr(R: np.ndarray) -> np.ndarray:
    """Seed 003 Eq. 10: [atan2(R21, R11), atan2(R31, sqrt(R32^2 + R33^2)),
    -atan2(R32, R33)] (1-based indices as in the seed), rad. Logged, not used by the Panda
    law (see :func:`phase2_twist`)."""
    return np.array(
        [
            np.arctan2(R[1, 0], R[0, 0]),
            np.arctan2(R[2, 0], np.hypot(R[2, 1], R[2, 2])),
            -np.arctan2(R[2, 1], R[2, 2]),
        ]
    )


def phase2_twist(
    sol: dict,
    uv: np.ndarray,
    uv_template: np.ndarray,
    K: np.ndarray,
    R_w_c: np.ndarray,
    k_v: float = 0.5,
    k_w: float = 0.5,
    switch_px: float = 20.0,
) -> dict:
    """Phase II, alignment with the template (seed 003 Eqs. 8-12) as a Panda twist.

    Translation (Eqs. 8-9): the matched feature closest to the image centre, p^f (current)
    and p* (its template point), normalised; e_v = [p^f_x - p*_x, p^f_y - p*_y, log(Z/Z*)]
    (Eq. 6), v_w = K_v R_c2w e_v (a positive log ratio: too far, move along +z_c).
    Rotation (Eqs. 10-12): the seed turns the chosen R into yaw-pitch-roll setpoints (Eq. 10)
    and maps the angle error to the Manus's yaw-pitch-roll rates through R_c2ypr (Eqs.
    11-12), a Manus-specific Jacobian of its Euler angles. A Panda under a Cartesian twist
    controller takes the angular velocity itself, so the same error is the axis-angle
    theta u of R = R_c_* (the desired camera orientation seen from the current one, the
    seed's "axis of rotation u and rotation angle theta"): w_c = K_w theta u, w_w = R_c2w
    w_c, which has the same fixed point R = I and no Euler singularity.
    Field-of-view switching: while |p^f - p*| > switch_px (pixels), w = 0.

    Returns dict: twist (6,) [v_w m/s, w_w rad/s], error_px, rotating (bool), ypr (Eq. 10).
    """
    Ki = np.linalg.inv(K)
    h = np.column_stack([uv, np.ones(len(uv))])
    c = np.array([K[0, 2], K[1, 2]])
    i = int(np.argmin(np.linalg.norm(uv - c, axis=1)))
    m = Ki @ h[i]
    m_star = Ki @ np.array([*uv_template[i], 1.0])
    e = np.array([m[0] - m_star[0], m[1] - m_star[1], log_depth_ratio(sol, m, m_star)])
    err_px = float(np.linalg.norm(uv[i] - uv_template[i]))
    rotating = err_px <= switch_px
    w_c = k_w * rotation_log(sol["R"]) if rotating else np.zeros(3)
    twist = np.concatenate([k_v * (R_w_c @ e), R_w_c @ w_c])
    return {"twist": twist, "error_px": err_px, "rotating": rotating, "ypr": euler_ypr(sol["R"])}
