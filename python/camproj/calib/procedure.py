"""The calibration procedure (seed Sec. 3.1, 3.2), from the rig's images and depth only.

:func:`calibrate` runs three steps with the rig's devices and a person holding a
printed ChArUco board (a :class:`~camproj.rig.board.BoardPresenter`), and returns a whole
:class:`~camproj.calib.calibration.Calibration` or raises
:class:`~camproj.calib.calibration.CalibrationError`:

1. **Kinect RGB intrinsics** (seed Sec. 3.1, the Matlab toolbox's method in OpenCV):
   the board at ``views`` varied poses, projector blanked, seen whole or in part, then
   up to :data:`COVER_VIEWS` planned views aimed at the cells of a
   :data:`COVER_GRID` over the image where no corner was detected (the image's corners
   first: the fitted distortion is extrapolated there, issue 13); the corners its
   markers name (one of a corner's two is enough)
   (:func:`find_charuco`: ``cv2.aruco.CharucoDetector``, each corner refined as a
   saddle point), ``calibrateCamera`` (radial k1, k2, or the full Brown–Conrady k1,
   k2, p1, p2, k3 where it fits clearly better); then, since the camera is an RGB-D
   one, :func:`refine_with_depth` adds the corners' measured depth to the reprojection
   error, which pins the focal length and the principal point several times better
   (``depth_refinement=False``: skip it).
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

from typing import Protocol

import cv2
import numpy as np

from camproj.calib import patterns
from camproj.calib.calibration import Calibration, CalibrationError
from camproj.calib.corners import (
    LIT_DIFF,
    depth_at,
    find_charuco,
    find_chessboard,
    grey,
    mean_depth,
    orient_corners,
    ratio_image,
)
from camproj.calib.plane import plane_from_points, table_frame
from camproj.calib.solve import refine_with_depth, solve_projector
from camproj.rig.board import BoardPresenter
from camproj.rig.protocols import Intrinsics, Projector, RGBDCamera, RGBDFrame

# scene checks on 8-bit grey levels
DARK_MEAN = 12.0  # mean grey of the camera image below which the scene is too dark
LIT_MIN_FRACTION = 0.01  # less of the image lit than this: the projector is blocked
PROJECTED_FRAMES = 3  # frames of a projected checkerboard averaged at most to find it
OFF_PLANE_M = 0.008  # a projected corner this far off its board's plane is not on it
# the board views' coverage of the Kinect's image (issue 13): cells of this grid
# (columns, rows) that no detected corner fell in get a planned view each, at most
# COVER_VIEWS, farthest from the image's centre first (docs/rig.md, "Corners kept by
# one marker")
COVER_GRID = (16, 12)
COVER_VIEWS = 6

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


class CalibratableRig(Protocol):
    """What calibration uses of a rig: its RGB-D camera and its projector."""

    kinect: RGBDCamera
    projector: Projector


def calibrate(
    rig: CalibratableRig,
    presenter: BoardPresenter,
    *,
    views: int = 12,
    seed: int = 0,
    back_views: int = 4,
    depth_refinement: bool = True,
) -> Calibration:
    """Calibrate the Kinect, the table plane and the projector of ``rig``.

    ``rig`` has ``kinect`` (an RGB-D camera) and ``projector``; the table must be empty.
    ``presenter``: who holds the board (:class:`~camproj.rig.board.BoardPresenter`).
    ``views``: board poses for the Kinect's intrinsics; ``back_views``: poses of the
    board's back under the projected pattern (0 leaves the projector's points coplanar,
    which a DLT cannot solve: at least 2 are needed). ``seed`` is recorded in the
    result's ``info``. ``depth_refinement``: refine the Kinect's intrinsics with the
    board corners' depth (:func:`refine_with_depth`; off: OpenCV's image-only result).
    Raises :class:`CalibrationError`; never returns a half result.
    """
    if views < 3:
        raise ValueError("calibrate: need at least 3 views for the Kinect's intrinsics")
    if back_views < 2:
        raise ValueError("calibrate: need at least 2 board-back views for the projector")
    try:
        proc = _Procedure(rig, presenter, views, back_views, seed)
        proc.depth_refinement = depth_refinement
        return proc.run()
    finally:
        rig.projector.blank()
        presenter.take_away()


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
        self.projected_frames: list[int] = []  # frames each projected board needed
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
                "projected_frames": self.projected_frames,
                "table_points": int(len(X_t)),
                "board_back_points": int(sum(len(x) for x in X_b)),
                "table_plane_rms_mm": float(np.sqrt(np.mean(res**2)) * 1000.0),
            },
        )

    # -- checks ------------------------------------------------------------------------
    def check_scene(self, black_rgb: np.ndarray, white_rgb: np.ndarray) -> None:
        g0 = grey(black_rgb)
        if g0.mean() < DARK_MEAN:
            raise CalibrationError(
                "scene too dark",
                f"mean camera grey level {g0.mean():.1f} is below {DARK_MEAN:.0f} of 255",
            )
        lit = (grey(white_rgb) - g0) > LIT_DIFF
        if lit.mean() < LIT_MIN_FRACTION:
            raise CalibrationError(
                "projector blocked",
                f"a white projection changes only {100 * lit.mean():.2f} % of the camera "
                "image (something in front of the lens, or the projector off?)",
            )

    def diagnose(self, black: RGBDFrame, white: RGBDFrame, shown: RGBDFrame, where: str) -> None:
        """Raise the reason a projected checkerboard was not found."""
        self.check_scene(black.rgb, white.rgb)
        g0 = grey(black.rgb)
        lit = (grey(shown.rgb) - g0) > LIT_DIFF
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
        obj_pts, img_pts, depths = [], [], []
        attempt, max_attempts = 0, 2 * self.views + 4
        shape = None
        while len(img_pts) < self.views and attempt < max_attempts:
            self.presenter.show_front(attempt, self.views)
            attempt += 1
            shape = self.board_view(obj_pts, img_pts, depths)
        if len(img_pts) < max(3, self.views // 2):
            self.presenter.take_away()
            raise CalibrationError(
                "board not found",
                f"the printed board was found in {len(img_pts)} of {attempt} views",
            )
        self.kinect_info = {"coverage": self.cover(obj_pts, img_pts, depths, shape)}
        self.presenter.take_away()
        return self.fit_kinect(obj_pts, img_pts, depths, shape)

    def board_view(self, obj_pts: list, img_pts: list, depths: list) -> tuple[int, int]:
        """Capture the board as it is held now; append its corners (board points, pixels
        (N, 1, 2) float32, depths) where it is found. Returns the image's shape."""
        frame = self.capture()
        gray = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2GRAY)
        # the board may be seen in part: its markers name the corners that are seen
        found = find_charuco(gray, self.presenter.model)
        if found is not None:
            obj, corners = found
            obj_pts.append(obj)
            img_pts.append(corners.astype(np.float32).reshape(-1, 1, 2))
            depths.append(np.array([depth_at(frame.depth_m, u, v) for u, v in corners]))
        return gray.shape

    def cover(self, obj_pts: list, img_pts: list, depths: list, shape: tuple[int, int]) -> dict:
        """Planned views into the image cells no detected corner fell in (a
        :data:`COVER_GRID` of cells, farthest from the image's centre first), at most
        :data:`COVER_VIEWS`; each cell is asked for once. Only the detected corners
        decide (no truth): a user on hardware sees the same coverage map."""
        H, W = shape
        before = uncovered_cells(img_pts, W, H, COVER_GRID)
        asked: list[tuple[int, int]] = []
        for k in range(COVER_VIEWS):
            todo = [c for c in uncovered_cells(img_pts, W, H, COVER_GRID) if c not in asked]
            if not todo:
                break
            asked.append(todo[0])
            self.presenter.show_toward(k, cell_centre_px(todo[0], W, H, COVER_GRID))
            self.board_view(obj_pts, img_pts, depths)
        return {
            "grid": list(COVER_GRID),
            "uncovered_before": [list(c) for c in before],
            "asked": [list(c) for c in asked],
            "uncovered_after": [list(c) for c in uncovered_cells(img_pts, W, H, COVER_GRID)],
        }

    def fit_kinect(
        self, obj_pts: list, img_pts: list, depths: list, shape: tuple[int, int]
    ) -> tuple[Intrinsics, np.ndarray, float, int]:
        """The Kinect's intrinsics and distortion from the board views' corners."""
        H, W = shape
        # which distortion model: radial k1, k2, or the full Brown–Conrady (k1, k2, p1, p2,
        # k3) that a Kinect v1's colour lens needs (docs/rig.md), by the Bayesian
        # information criterion (Schwarz, Ann. Stat. 1978) on the corners' residuals:
        # n ln(RSS_2 / RSS_5) > 3 ln n. Where the full model does not earn its three extra
        # terms they only fit noise and extrapolate to pixels of false distortion in the
        # image corners that no board view reached
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-10)
        fits = {}
        for n_dist, flags in ((2, cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST), (5, 0)):
            fits[n_dist] = cv2.calibrateCamera(
                obj_pts, img_pts, (W, H), None, None, flags=flags, criteria=crit
            )
        n_res = 2 * sum(len(p) for p in img_pts)
        gain = n_res * 2.0 * np.log(fits[2][0] / max(fits[5][0], 1e-12))
        n_dist = 5 if gain > 3.0 * np.log(n_res) else 2
        rms, K, dist, rvecs, tvecs = fits[n_dist]
        dist = np.asarray(dist, dtype=float).reshape(-1)[:5]
        self.kinect_info |= {
            "opencv": {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "rms_px": rms},
            "distortion_terms": n_dist,
            "rms_radial_px": fits[2][0],
            "rms_full_px": fits[5][0],
        }
        valid = float(np.mean(np.concatenate([np.isfinite(z) for z in depths])))
        if self.depth_refinement and valid >= 0.5:
            K2, dist2, rms2, depth_rms = refine_with_depth(
                obj_pts, [p.reshape(-1, 2) for p in img_pts], depths, K, dist, rvecs, tvecs,
                n_dist=n_dist,
            )  # fmt: skip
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
        the frame that showed it.

        Where the board is not found in one frame, the scene standing still, another
        black, white and pattern frame are taken and the ratio image made from the
        means of each so far (its noise falls as 1/sqrt(n)), up to
        :data:`PROJECTED_FRAMES` of each: on the board's back, lit at a slant, white
        minus black is only about 20-40 DN and one frame's noise can break the detector
        (the tests' 8-view calibration on board seed 0 failed so; with the pattern's
        frames alone averaged, the black and white frames' noise in the ratio's
        denominator still broke it on board seeds 5 and 7 with issue 13's planned
        views, docs/rig.md)."""
        frames: list[RGBDFrame] = []
        blacks, whites = [black], [white]
        corners = None
        while corners is None and len(frames) < PROJECTED_FRAMES:
            if frames:
                blacks.append(self.capture())
                whites.append(self.capture(patterns.white(self.pintr)))
            frames.append(self.capture(bitmap))
            mean_rgb = np.mean([f.rgb.astype(np.float32) for f in frames], axis=0)
            ratio = ratio_image(mean_rgb, _mean_rgb(blacks), _mean_rgb(whites))
            corners = find_chessboard(ratio, size)
        self.projected_frames.append(len(frames))
        shown = frames[-1]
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


def _pattern_box(
    size: tuple[int, int], square_px: int, centre: tuple[float, float]
) -> tuple[float, float, float, float]:
    cols, rows = size
    hw, hh = (cols + 3) * square_px / 2, (rows + 3) * square_px / 2
    return (centre[0] - hw, centre[1] - hh, centre[0] + hw, centre[1] + hh)


def uncovered_cells(
    img_pts: list[np.ndarray], width: int, height: int, grid: tuple[int, int] = COVER_GRID
) -> list[tuple[int, int]]:
    """The ``(column, row)`` cells of a ``grid`` over a ``width`` x ``height`` image in
    which none of the views' pixels ``img_pts`` (each (N, 1, 2) or (N, 2)) falls, the
    farthest from the image's centre (cell centre, in pixels) first, ties by row, then
    column. The distortion's fit is extrapolated into such cells (docs/rig.md)."""
    gc, gr = grid
    hit = np.zeros((gr, gc), dtype=bool)
    for p in img_pts:
        uv = np.asarray(p, dtype=np.float64).reshape(-1, 2)
        c = np.clip((uv[:, 0] * gc / width).astype(int), 0, gc - 1)
        r = np.clip((uv[:, 1] * gr / height).astype(int), 0, gr - 1)
        hit[r, c] = True
    cells = [(c, r) for r in range(gr) for c in range(gc) if not hit[r, c]]

    def far(cell: tuple[int, int]) -> float:
        u, v = cell_centre_px(cell, width, height, grid)
        return -float(np.hypot(u - width / 2, v - height / 2))

    return sorted(cells, key=lambda cell: (round(far(cell), 6), cell[1], cell[0]))


def cell_centre_px(
    cell: tuple[int, int], width: int, height: int, grid: tuple[int, int] = COVER_GRID
) -> tuple[float, float]:
    """The pixel at the centre of ``cell`` = ``(column, row)`` of ``grid``."""
    return ((cell[0] + 0.5) * width / grid[0], (cell[1] + 0.5) * height / grid[1])


def _mean_rgb(frames: list[RGBDFrame]) -> np.ndarray:
    """The mean colour image of ``frames`` (float32; a single frame's image as it is)."""
    if len(frames) == 1:
        return frames[0].rgb
    return np.mean([f.rgb.astype(np.float32) for f in frames], axis=0)
