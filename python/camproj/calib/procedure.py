"""The calibration procedure (seed Sec. 3.1, 3.2), from the rig's images and depth only.

:func:`calibrate` runs three steps with the rig's devices and a person holding a
printed checkerboard (a :class:`BoardPresenter`; on the simulated rig
:class:`camproj.sim.targets.SimBoardPresenter`), and returns a whole
:class:`~camproj.calib.calibration.Calibration` or raises
:class:`~camproj.calib.calibration.CalibrationError`:

1. **Kinect RGB intrinsics** (seed Sec. 3.1, the Matlab toolbox's method in OpenCV):
   the board at ``views`` varied poses, projector blanked; its corners
   (:func:`find_chessboard`: ``findChessboardCornersSB``, or ``findChessboardCorners``
   with ``cornerSubPix``), ``calibrateCamera`` (k1, k2; k3 and tangential distortion
   fixed); then, since the camera is an RGB-D one, :func:`refine_with_depth` adds the
   corners' measured depth to the reprojection error, which pins the focal length and
   the principal point several times better (``depth_refinement=False``: skip it).
2. **Table plane and projector** (seed Sec. 3.1 with Falcao et al.'s projector as an
   inverse camera, and Sec. 3.2): checkerboard bitmaps (:mod:`camproj.calib.patterns`)
   are projected on the empty table and on the board's plain back held at a few tilted
   poses. Each projected board is found in the ratio image ``(pattern - black) /
   (white - black)`` (which removes the room light and the surfaces' colours), its
   corners are undistorted with step 1's intrinsics and lifted with the depth (Eq. 1,
   ``M = [x z, y z, z]``; ``z`` from a robust local fit of ``1/z``, linear in the
   pixel on a plane, to the valid depth around the sub-pixel corner). The table's
   corners give ``π`` as the null space of ``P = [M_1 ... M_n]^T`` (SVD), and each
   projected board's corners are then moved onto their own plane along their pixel
   rays (the seed's "the same points serve both steps"). The 3D-2D pairs (Kinect-frame
   point, projector pixel that drew it), not coplanar thanks to the board's back,
   give the projector's intrinsics and pose: a normalised DLT, refined by
   ``calibrateCamera`` with ``CALIB_USE_INTRINSIC_GUESS`` (no distortion).
3. The calibration's table frame from ``π`` and the Kinect's optical axis.

Failures raise :class:`CalibrationError` with a ``reason``; nothing half-done escapes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

from camproj.calib import patterns
from camproj.calib.calibration import Calibration, CalibrationError
from camproj.rig.interfaces import Intrinsics, Projector, RGBDCamera, RGBDFrame

# scene checks on 8-bit grey levels
DARK_MEAN = 12.0  # mean grey of the camera image below which the scene is too dark
LIT_DIFF = 20.0  # white - black difference that counts as "lit by the projector"
LIT_MIN_FRACTION = 0.01  # less of the image lit than this: the projector is blocked
# depth read around a corner: window half size (px) and the share of readings needed
DEPTH_HALF_PX = 6
DEPTH_MIN_VALID = 0.4
OFF_PLANE_M = 0.008  # a projected corner this far off its board's plane is not on it
# the projected checkerboards on the table: (inner corners, square px, centre px); their
# inner-corner counts sum to an odd number so the board's two ends differ in colour
TABLE_PATTERNS = (
    ((9, 6), 64, None),
    ((8, 5), 40, (300.0, 200.0)),
    ((8, 5), 40, (980.0, 200.0)),
    ((8, 5), 40, (300.0, 610.0)),
    ((8, 5), 40, (980.0, 610.0)),
)
BACK_PATTERN = ((8, 5), 40)  # projected on the board's back (about 18 cm wide there)
BACK_CENTRES = ((460.0, 300.0), (820.0, 300.0), (820.0, 500.0), (460.0, 500.0))


@dataclass(frozen=True)
class BoardModel:
    """The printed board as calibration knows it: inner corners (columns, rows) and the
    square size in metres, like a real printed board's label."""

    inner_corners: tuple[int, int] = (8, 6)
    square_m: float = 0.03

    def object_points(self) -> np.ndarray:
        """Inner corners (N, 3) float32 in the board's plane (z = 0), row by row."""
        cols, rows = self.inner_corners
        gx, gy = np.meshgrid(np.arange(cols), np.arange(rows))
        pts = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(cols * rows)])
        return (pts * self.square_m).astype(np.float32)


class CalibratableRig(Protocol):
    """What calibration uses of a rig: its RGB-D camera and its projector."""

    kinect: RGBDCamera
    projector: Projector


@runtime_checkable
class BoardPresenter(Protocol):
    """The person who holds the printed checkerboard while the system calibrates."""

    model: BoardModel

    def show_front(self, index: int, count: int) -> None:
        """Hold the printed side toward the Kinect: the ``index``-th of ``count`` varied
        poses (any index: a pose that failed may be asked for again with a new one)."""
        ...

    def show_back(self, index: int, count: int, box_px: tuple[float, ...]) -> None:
        """Hold the plain back side toward the rig where the projector draws the pixel
        box ``(u0, v0, u1, v1)``, tilted, the ``index``-th of ``count`` poses."""
        ...

    def take_away(self) -> None:
        """Take the board out of every view (the table is left empty)."""
        ...


def calibrate(
    rig: CalibratableRig,
    *,
    views: int = 12,
    seed: int = 0,
    back_views: int = 4,
    presenter: BoardPresenter | None = None,
    depth_refinement: bool = True,
) -> Calibration:
    """Calibrate the Kinect, the table plane and the projector of ``rig``.

    ``rig`` has ``kinect`` (an RGB-D camera) and ``projector``; the table must be empty.
    ``views``: board poses for the Kinect's intrinsics; ``back_views``: poses of the
    board's back under the projected pattern (0 leaves the projector's points coplanar,
    which a DLT cannot solve: at least 2 are needed). ``presenter``: who holds the
    board; on a simulated rig (``rig.world``) a
    :class:`~camproj.sim.targets.SimBoardPresenter` seeded with ``seed`` is made and
    removed afterwards. ``depth_refinement``: refine the Kinect's intrinsics with the
    board corners' depth (:func:`refine_with_depth`; off: OpenCV's image-only result).
    Raises :class:`CalibrationError`; never returns a half result.
    """
    if views < 3:
        raise ValueError("calibrate: need at least 3 views for the Kinect's intrinsics")
    if back_views < 2:
        raise ValueError("calibrate: need at least 2 board-back views for the projector")
    own = presenter is None
    if own:
        if not hasattr(rig, "world"):
            raise ValueError("calibrate: a rig other than SimRig needs a presenter")
        from camproj.sim.targets import SimBoardPresenter

        presenter = SimBoardPresenter(rig, seed=seed)
    try:
        proc = _Procedure(rig, presenter, views, back_views, seed)
        proc.depth_refinement = depth_refinement
        return proc.run()
    finally:
        rig.projector.blank()
        presenter.take_away()
        if own:
            presenter.close()


# --------------------------------------------------------------------------------------
class _Procedure:
    def __init__(
        self,
        rig: CalibratableRig,
        presenter: BoardPresenter,
        views: int,
        back_views: int,
        seed: int,
    ) -> None:
        self.kinect = rig.kinect
        self.projector = rig.projector
        self.presenter = presenter
        self.views = views
        self.back_views = back_views
        self.seed = seed
        self.pintr: Intrinsics = self.projector.intrinsics
        self.K: np.ndarray | None = None
        self.dist: np.ndarray | None = None
        self.kinect_info: dict = {}
        self.depth_refinement = True

    def capture(self, bitmap: np.ndarray | None = None) -> RGBDFrame:
        if bitmap is None:
            self.projector.blank()
        else:
            self.projector.show(bitmap)
        return self.kinect.capture()

    # -- the whole procedure -----------------------------------------------------------
    def run(self) -> Calibration:
        self.presenter.take_away()
        black = self.capture()
        white = self.capture(patterns.white(self.pintr))
        self.check_scene(black.rgb, white.rgb)
        kinect, dist, rms_k, n_views = self.kinect_intrinsics()
        self.K, self.dist = kinect.K, dist

        # the projected boards on the empty table
        self.presenter.take_away()
        black = self.capture()
        white = self.capture(patterns.white(self.pintr))
        table_uv, table_q, frames = [], [], [black, white]
        for size, square, centre in TABLE_PATTERNS:
            bitmap, q = patterns.checkerboard(self.pintr, size, square, centre)
            uv, shown = self.find_projected(bitmap, size, black, white, "on the table")
            table_uv.append(uv)
            table_q.append(q)
            frames.append(shown)
        # the scene stood still: every frame's depth is another reading of it
        depth = mean_depth([f.depth_m for f in frames])
        uv_t, q_t = np.vstack(table_uv), np.vstack(table_q)
        M_t = self.lift(uv_t, self.corner_depths(depth, uv_t, "on the table"))
        plane = plane_from_points(M_t)
        res = M_t @ plane[:3] + plane[3]
        if np.any(np.abs(res) > OFF_PLANE_M):
            raise CalibrationError(
                "board off the table",
                f"{int(np.sum(np.abs(res) > OFF_PLANE_M))} projected corners lie more than "
                f"{OFF_PLANE_M * 1000:.0f} mm off the table's plane (is the table empty?)",
            )
        X_t = self.on_plane(uv_t, plane)

        # the projected board on the board's plain back, held at tilted poses
        size, square = BACK_PATTERN
        X_b, q_b = [], []
        for i in range(self.back_views):
            centre = BACK_CENTRES[i % len(BACK_CENTRES)]
            bitmap, q = patterns.checkerboard(self.pintr, size, square, centre)
            box = _pattern_box(size, square, centre)
            self.presenter.show_back(i, self.back_views, box)
            black_b = self.capture()
            white_b = self.capture(patterns.white(self.pintr))
            uv, shown = self.find_projected(bitmap, size, black_b, white_b, "on the board's back")
            depth = mean_depth([black_b.depth_m, white_b.depth_m, shown.depth_m])
            M = self.lift(uv, self.corner_depths(depth, uv, "on the board's back"))
            pl = plane_from_points(M)
            if np.any(np.abs(M @ pl[:3] + pl[3]) > OFF_PLANE_M):
                raise CalibrationError(
                    "board not found",
                    f"board-back view {i}: the projected corners do not lie on one plane",
                )
            X_b.append(self.on_plane(uv, pl))
            q_b.append(q)
        self.presenter.take_away()
        self.projector.blank()

        X = np.vstack([X_t] + X_b)
        q = np.vstack([q_t] + q_b)
        proj, T_p_w, rms_p = solve_projector(X, q, self.pintr)
        return Calibration(
            kinect=kinect,
            kinect_dist=dist,
            projector=proj,
            projector_dist=np.zeros(5),
            T_p_w=T_p_w,
            plane_w=plane,
            T_w_table=table_frame(plane),
            rms_kinect_px=rms_k,
            rms_projector_px=rms_p,
            info={
                "method": "seed Sec. 3.1/3.2: OpenCV board calibration (refined with the "
                "corners' depth); projected checkerboards lifted with depth (Eq. 1); "
                "plane = null space of P; projector = DLT + calibrateCamera on the "
                "3D-2D pairs",
                "seed": self.seed,
                "kinect_views": n_views,
                "kinect": self.kinect_info,
                "board_back_views": self.back_views,
                "table_points": int(len(X_t)),
                "board_back_points": int(sum(len(x) for x in X_b)),
                "table_plane_rms_mm": float(np.sqrt(np.mean(res**2)) * 1000.0),
            },
        )

    # -- checks ------------------------------------------------------------------------
    def check_scene(self, black_rgb: np.ndarray, white_rgb: np.ndarray) -> None:
        g0 = _gray(black_rgb)
        if g0.mean() < DARK_MEAN:
            raise CalibrationError(
                "scene too dark",
                f"mean camera grey level {g0.mean():.1f} is below {DARK_MEAN:.0f} of 255",
            )
        lit = (_gray(white_rgb) - g0) > LIT_DIFF
        if lit.mean() < LIT_MIN_FRACTION:
            raise CalibrationError(
                "projector blocked",
                f"a white projection changes only {100 * lit.mean():.2f} % of the camera "
                "image (something in front of the lens, or the projector off?)",
            )

    def diagnose(self, black: RGBDFrame, white: RGBDFrame, shown: RGBDFrame, where: str) -> None:
        """Raise the reason a projected checkerboard was not found."""
        self.check_scene(black.rgb, white.rgb)
        g0 = _gray(black.rgb)
        lit = (_gray(shown.rgb) - g0) > LIT_DIFF
        if lit.sum() < 200:
            raise CalibrationError(
                "projector blocked", f"the projected checkerboard {where} is not seen"
            )
        depth = shown.depth_m
        holes = float(np.mean(depth[lit] <= 0))
        if holes > 0.1:
            raise CalibrationError(
                "board off the table",
                f"{100 * holes:.0f} % of the projected checkerboard {where} has no depth "
                "reading (it falls off the table)",
            )
        if self.K is not None:
            v, u = np.nonzero(lit)
            pick = np.random.default_rng(0).permutation(len(u))[:3000]
            uv = np.column_stack([u[pick], v[pick]]).astype(np.float64)
            M = self.lift(uv, depth[v[pick], u[pick]].astype(np.float64))
            M = M[M[:, 2] > 0]
            if len(M) > 50:
                pl = plane_from_points(M, robust=True)
                off = np.abs(M @ pl[:3] + pl[3]) > 3 * OFF_PLANE_M
                if off.mean() > 0.1:
                    raise CalibrationError(
                        "board off the table",
                        f"the projected checkerboard {where} does not fall on one surface "
                        f"({100 * off.mean():.0f} % off its main plane)",
                    )
        raise CalibrationError("board not found", f"no projected checkerboard found {where}")

    # -- step 1: the Kinect's intrinsics -----------------------------------------------
    def kinect_intrinsics(self) -> tuple[Intrinsics, np.ndarray, float, int]:
        model = self.presenter.model
        size = tuple(model.inner_corners)
        obj = model.object_points()
        obj_pts, img_pts, depths = [], [], []
        shape = None
        attempt, max_attempts = 0, 2 * self.views + 4
        while len(img_pts) < self.views and attempt < max_attempts:
            self.presenter.show_front(attempt, self.views)
            attempt += 1
            frame = self.capture()
            gray = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY)
            shape = gray.shape
            corners = find_chessboard(gray, size)
            if corners is not None:
                obj_pts.append(obj)
                img_pts.append(corners.astype(np.float32).reshape(-1, 1, 2))
                depths.append(np.array([depth_at(frame.depth_m, u, v) for u, v in corners]))
        self.presenter.take_away()
        if len(img_pts) < max(3, self.views // 2):
            raise CalibrationError(
                "board not found",
                f"the printed checkerboard was found in {len(img_pts)} of {attempt} views",
            )
        H, W = shape
        flags = cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-10)
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
            obj_pts, img_pts, (W, H), None, None, flags=flags, criteria=crit
        )
        dist = np.asarray(dist, dtype=float).reshape(-1)[:5]
        self.kinect_info = {
            "opencv": {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "rms_px": rms}
        }
        valid = float(np.mean(np.concatenate([np.isfinite(z) for z in depths])))
        if self.depth_refinement and valid >= 0.5:
            K2, dist2, rms2, depth_rms = refine_with_depth(
                obj, [p.reshape(-1, 2) for p in img_pts], depths, K, dist, rvecs, tvecs
            )
            # a sanity bound: the depth may move the focal length by a few pixels, not %
            accept = abs(K2[0, 0] / K[0, 0] - 1) < 0.03 and abs(K2[1, 1] / K[1, 1] - 1) < 0.03
            if accept:
                K, dist, rms = K2, dist2, rms2
                self.kinect_info["corner_depth_rms_mm"] = depth_rms * 1000.0
            self.kinect_info["depth_refined"] = bool(accept)
        else:
            self.kinect_info["depth_refined"] = False
        intr = Intrinsics(W, H, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
        return intr, dist, float(rms), len(img_pts)

    # -- step 2: projected boards ------------------------------------------------------
    def find_projected(
        self,
        bitmap: np.ndarray,
        size: tuple[int, int],
        black: RGBDFrame,
        white: RGBDFrame,
        where: str,
    ) -> tuple[np.ndarray, RGBDFrame]:
        """Kinect pixels (N, 2) of the bitmap's inner corners, in the bitmap's order, and
        the frame that showed it."""
        shown = self.capture(bitmap)
        ratio = ratio_image(shown.rgb, black.rgb, white.rgb)
        corners = find_chessboard(ratio, size)
        if corners is None:
            self.diagnose(black, white, shown, where)
        corners = orient_corners(corners, ratio, size)
        if corners is None:
            raise CalibrationError(
                "board not found", f"the projected checkerboard {where} has no clear ends"
            )
        return corners, shown

    def corner_depths(self, depth: np.ndarray, uv: np.ndarray, where: str) -> np.ndarray:
        z = np.array([depth_at(depth, u, v) for u, v in uv])
        bad = ~np.isfinite(z)
        if bad.any():
            raise CalibrationError(
                "board off the table",
                f"{int(bad.sum())} of {len(z)} projected corners {where} have no valid depth",
            )
        return z

    def lift(self, uv: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Seed Eq. 1: ``M = [x z, y z, z]`` with ``(x, y)`` the undistorted pixel."""
        xy = self.rays(uv)[:, :2]
        z = np.asarray(z, dtype=float)
        return np.column_stack([xy[:, 0] * z, xy[:, 1] * z, z])

    def rays(self, uv: np.ndarray) -> np.ndarray:
        pts = np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        xy = cv2.undistortPoints(pts, self.K, self.dist).reshape(-1, 2)
        return np.column_stack([xy, np.ones(len(xy))])

    def on_plane(self, uv: np.ndarray, plane: np.ndarray) -> np.ndarray:
        """Where the pixels' rays meet ``plane``."""
        r = self.rays(uv)
        return r * (-plane[3] / (r @ plane[:3]))[:, None]


# --------------------------------------------------------------------------------------
# image and geometry helpers (public for tests and tools)


def _gray(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32)


def _pattern_box(
    size: tuple[int, int], square_px: int, centre: tuple[float, float]
) -> tuple[float, float, float, float]:
    cols, rows = size
    hw, hh = (cols + 3) * square_px / 2, (rows + 3) * square_px / 2
    return (centre[0] - hw, centre[1] - hh, centre[0] + hw, centre[1] + hh)


def ratio_image(shown: np.ndarray, black: np.ndarray, white: np.ndarray) -> np.ndarray:
    """``(shown - black) / (white - black)`` as uint8, 0 where white adds no light."""
    g, g0, g1 = _gray(shown), _gray(black), _gray(white)
    den = g1 - g0
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(den > LIT_DIFF, (g - g0) / den, 0.0)
    return np.clip(r * 255.0, 0, 255).astype(np.uint8)


def find_chessboard(gray: np.ndarray, size: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel inner corners (N, 2) of a ``size`` (cols, rows) checkerboard, or None.

    OpenCV's sector-based detector (``findChessboardCornersSB`` with
    ``CALIB_CB_ACCURACY``) first: on the renderer's hard-edged (aliased) squares its
    corners are off by 0.14 px RMS, against 0.28-0.39 px for ``findChessboardCorners``
    with ``cornerSubPix``, which is the fallback when it finds nothing.
    """
    gray = np.ascontiguousarray(gray)
    ok, corners = cv2.findChessboardCornersSB(
        gray, tuple(size), flags=cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if ok:
        return corners.reshape(-1, 2).astype(np.float64)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, tuple(size), flags=flags)
    if not found:
        return None
    c = corners.reshape(-1, 2)
    cols, rows = size
    grid = c.reshape(rows, cols, 2)
    spacing = min(
        np.linalg.norm(np.diff(grid, axis=1), axis=2).min(),
        np.linalg.norm(np.diff(grid, axis=0), axis=2).min(),
    )
    win = int(np.clip(np.floor(spacing * 0.45), 2, 10))
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-5)
    refined = cv2.cornerSubPix(gray, corners.astype(np.float32), (win, win), (-1, -1), crit)
    return refined.reshape(-1, 2).astype(np.float64)


def orient_corners(
    corners: np.ndarray, image: np.ndarray, size: tuple[int, int]
) -> np.ndarray | None:
    """Put detected corners in the bitmap's order (:func:`patterns.checkerboard`).

    OpenCV may start from either end of the board. In the bitmap the square between the
    first four corners (row-major) is black and, with an odd ``cols + rows``, the one
    between the last four is white: sample both in ``image`` (bright = white) and
    reverse the order if needed. None when the two do not differ clearly.
    """
    cols, rows = size
    g = corners.reshape(rows, cols, 2)

    def cell(r: int, c: int) -> float:
        # mean over the middle of the square spanned by corners (r, c) .. (r + 1, c + 1)
        quad = np.array([g[r, c], g[r, c + 1], g[r + 1, c + 1], g[r + 1, c]])
        centre = quad.mean(axis=0)
        pts = centre + 0.25 * (quad - centre)
        h, w = image.shape[:2]
        vals = [
            image[int(round(y)), int(round(x))]
            for x, y in np.vstack([centre[None], pts])
            if 0 <= round(x) < w and 0 <= round(y) < h
        ]
        return float(np.mean(vals)) if vals else float("nan")

    first = cell(0, 0)
    last = cell(rows - 2, cols - 2)
    if not (np.isfinite(first) and np.isfinite(last)) or abs(first - last) < 60:
        return None
    return corners if first < last else corners[::-1].copy()


def mean_depth(depths: list[np.ndarray]) -> np.ndarray:
    """Per-pixel mean of the valid readings of several depth frames of a still scene;
    0 where fewer than half of them have a reading."""
    stack = np.stack([np.asarray(d, dtype=np.float64) for d in depths])
    valid = stack > 0
    n = valid.sum(axis=0)
    total = np.where(valid, stack, 0.0).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(n * 2 >= len(depths), total / n, 0.0)
    return out.astype(np.float32)


def depth_at(depth: np.ndarray, u: float, v: float, half: int = DEPTH_HALF_PX) -> float:
    """Robust depth (m) at the sub-pixel ``(u, v)``: ``1/z``, linear in the pixel on a
    plane, is fitted to the valid readings of a ``(2 half + 1)^2`` window with outliers
    (holes' rims, another surface) rejected; NaN when too few readings are valid."""
    H, W = depth.shape
    iu, iv = int(round(u)), int(round(v))
    u0, u1 = max(iu - half, 0), min(iu + half + 1, W)
    v0, v1 = max(iv - half, 0), min(iv + half + 1, H)
    patch = np.asarray(depth[v0:v1, u0:u1], dtype=np.float64)
    vv, uu = np.mgrid[v0:v1, u0:u1]
    ok = patch > 0
    n_full = (2 * half + 1) ** 2
    if ok.sum() < DEPTH_MIN_VALID * n_full:
        return float("nan")
    z = patch[ok]
    A = np.column_stack([np.ones(z.size), uu[ok] - u, vv[ok] - v])
    keep = np.abs(z - np.median(z)) < 0.03 * np.median(z)
    coef = None
    for _ in range(4):
        if keep.sum() < 0.3 * n_full:
            return float("nan")
        coef, *_ = np.linalg.lstsq(A[keep], 1.0 / z[keep], rcond=None)
        res = z - 1.0 / (A @ coef)
        sigma = max(1.4826 * np.median(np.abs(res[keep])), 0.0015)
        new_keep = np.abs(res) < 3.0 * sigma
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    return float(1.0 / coef[0])


def plane_from_points(M: np.ndarray, robust: bool = False) -> np.ndarray:
    """The plane ``π`` through Kinect-frame points ``M`` (N, 3) (seed Sec. 3.2).

    ``π`` is the null space of ``P = [M_1 ... M_n]^T`` (homogeneous rows ``[X, Y, Z,
    1]``), the right singular vector of its smallest singular value; ``P``'s columns are
    first centred and scaled (which changes ``π`` only by the inverse transform, and makes
    the SVD's least squares the points' orthogonal distances). Returned as ``[n, d]``
    with ``|n| = 1`` and ``d > 0`` (``n`` points toward the camera at the origin).
    ``robust``: refit twice without points beyond 3 sigma.
    """
    M = np.asarray(M, dtype=float)
    keep = np.ones(len(M), dtype=bool)
    for _ in range(3 if robust else 1):
        c = M[keep].mean(axis=0)
        s = 1.0 / max(np.sqrt(np.mean(np.sum((M[keep] - c) ** 2, axis=1))), 1e-12)
        T = np.eye(4)
        T[:3, :3] *= s
        T[:3, 3] = -s * c  # conditioned homogeneous points: T @ [M, 1]
        P = np.column_stack([M[keep], np.ones(keep.sum())]) @ T.T
        _, _, Vt = np.linalg.svd(P)
        pi = T.T @ Vt[-1]  # plane of the original points
        pi = pi / np.linalg.norm(pi[:3])
        if pi[3] < 0:
            pi = -pi
        if robust:
            r = np.abs(M @ pi[:3] + pi[3])
            sigma = 1.4826 * np.median(r[keep]) + 1e-6
            keep = r < 3 * sigma
    return pi


def table_frame(plane: np.ndarray) -> np.ndarray:
    """The calibration's table frame ``T_w_table``: origin where the Kinect's optical
    axis meets ``π``, z the plane's up normal, x the Kinect's x projected onto ``π``,
    y = z × x (away from the camera)."""
    n, d = np.asarray(plane[:3], dtype=float), float(plane[3])
    if abs(n[2]) < 1e-6:
        raise CalibrationError("board off the table", "the Kinect's axis never meets the table")
    origin = np.array([0.0, 0.0, -d / n[2]])
    x = np.array([1.0, 0.0, 0.0]) - n[0] * n
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, n])
    T[:3, 3] = origin
    return T


SIGMA_CORNER_PX = 0.15  # corner noise of find_chessboard on the Kinect's images
SIGMA_CORNER_Z_M = 0.0008  # noise of depth_at on the board at 0.5-1 m


def refine_with_depth(
    obj: np.ndarray,
    img: list[np.ndarray],
    depths: list[np.ndarray],
    K: np.ndarray,
    dist: np.ndarray,
    rvecs: list[np.ndarray],
    tvecs: list[np.ndarray],
    iterations: int = 30,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Refine ``calibrateCamera``'s result with the registered depth of the corners.

    An RGB-D camera also measures how far each corner is: ``z`` of the board's corner
    in the camera frame, ``(R X + t)_z``, must match the robust depth read at its
    pixel (:func:`depth_at`). Jointly with the reprojection error this pins the focal
    length (the board's metric size at a measured distance) and the principal point
    (the board's tilt) several times better than the images alone (as in joint
    depth-and-colour calibration, Herrera et al., PAMI 2012). Levenberg-Marquardt over
    ``fx, fy, cx, cy, k1, k2`` and every view's pose, residuals weighted by
    :data:`SIGMA_CORNER_PX` and :data:`SIGMA_CORNER_Z_M`, Huber-robust; corners
    without depth count by their pixels only. Returns ``(K, dist, rms_px, rms_z_m)``.
    """
    obj = np.asarray(obj, dtype=np.float64)
    n = len(img)
    p = np.concatenate(
        [[K[0, 0], K[1, 1], K[0, 2], K[1, 2], dist[0], dist[1]]]
        + [np.concatenate([np.ravel(r), np.ravel(t)]) for r, t in zip(rvecs, tvecs)]
    )

    def view(p: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Residuals of view i and their Jacobian blocks (intrinsics, pose)."""
        Kc = np.array([[p[0], 0, p[2]], [0, p[1], p[3]], [0, 0, 1.0]])
        dc = np.array([p[4], p[5], 0.0, 0.0, 0.0])
        r, t = p[6 + 6 * i : 9 + 6 * i], p[9 + 6 * i : 12 + 6 * i]
        uv, J = cv2.projectPoints(obj, r, t, Kc, dc)
        R, dR = cv2.Rodrigues(r)  # dR: 3 x 9, d(R row-major) / d r
        z = obj @ R[2] + t[2]
        zm = depths[i]
        has = np.isfinite(zm)
        e_uv = (uv.reshape(-1, 2) - img[i]).ravel() / SIGMA_CORNER_PX
        e_z = np.where(has, z - np.where(has, zm, 0.0), 0.0) / SIGMA_CORNER_Z_M
        # pixel Jacobian columns: rvec(3) tvec(3) fx fy cx cy k1 k2 ...
        J_int_uv = np.column_stack([J[:, 6:10], J[:, 10:12]]) / SIGMA_CORNER_PX
        J_pose_uv = J[:, 0:6] / SIGMA_CORNER_PX
        J_pose_z = np.zeros((len(obj), 6))
        J_pose_z[:, 0:3] = obj @ dR[:, 6:9].T
        J_pose_z[:, 5] = 1.0
        J_pose_z *= has[:, None] / SIGMA_CORNER_Z_M
        e = np.concatenate([e_uv, e_z])
        J_int = np.vstack([J_int_uv, np.zeros((len(obj), 6))])
        return e, J_int, np.vstack([J_pose_uv, J_pose_z])

    def evaluate(p: np.ndarray) -> tuple[list, float]:
        parts = [view(p, i) for i in range(n)]
        e = np.concatenate([x[0] for x in parts])
        return parts, float(np.sum(_huber_rho(e)))

    parts, cost = evaluate(p)
    lam = 1e-3
    for _ in range(iterations):
        m = 6 + 6 * n
        A = np.zeros((m, m))
        b = np.zeros(m)
        for i, (e, Ji, Jp) in enumerate(parts):
            w = _huber_weight(e)
            J = np.zeros((len(e), m))
            J[:, :6] = Ji
            J[:, 6 + 6 * i : 12 + 6 * i] = Jp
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
    dist_out = np.array([p[4], p[5], 0.0, 0.0, 0.0])
    e_uv = np.concatenate([x[0][: 2 * len(obj)] for x in parts]) * SIGMA_CORNER_PX
    e_z = np.concatenate([x[0][2 * len(obj) :] for x in parts]) * SIGMA_CORNER_Z_M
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
