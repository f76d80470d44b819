"""A physical calibration board for the simulated rig, and the person who holds it.

:class:`BoardTarget` is one PyBullet multibody: a white plate whose front carries a
printed ChArUco board (:class:`camproj.rig.board.BoardModel`: black squares and ArUco
markers, as true geometry, each colour on its own link so the projector's light finds
the right albedo; no textures). The back of the plate is plain white, for projecting
on. It has no collision shape and no mass: a board held by a person,
placed by :meth:`BoardTarget.set_pose` anywhere in the table frame and taken
away by :meth:`BoardTarget.park` (far out of every view).

The board frame: origin at the centre of the plate's front face, z out of the printed
face, x along the print's rows, y up its columns (seen from the front, the print's top
is at +y).

:class:`SimBoardPresenter` plays the person holding the board during calibration. It
may use table-frame poses (that is the person's job: looking at the camera's monitor
and at where the projector's pattern falls) but the calibration never reads them: it
only knows the board's model (:class:`camproj.calib.procedure.BoardModel`).

The target is part of the world only while calibrating: create it, use it, and
:meth:`BoardTarget.remove` it (the presenter does so on :meth:`close`).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb

from camproj.errors import CalibrationError
from camproj.frames import inv_T, make_T, quat_from_R, transform_points
from camproj.rig.board import CELLS_PER_SQUARE, BoardModel

WHITE_RGBA = (0.92, 0.92, 0.9, 1.0)
BLACK_RGBA = (0.04, 0.04, 0.04, 1.0)
PARK_POSITION = (40.0, 40.0, -40.0)  # far beyond every view's far plane (6 m)


class BoardTarget:
    """A printed ChArUco board on a white plate, as one PyBullet multibody.

    ``model``: the board's squares, square size and markers
    (:class:`~camproj.rig.board.BoardModel`); a white margin of ``margin_m`` (default
    half a square) runs around the squared area. ``rig``: a
    :class:`camproj.sim.rig.SimRig`.

    Geometry, not a texture: the printed pattern (:meth:`BoardModel.pattern`, exact on a
    grid of 8 cells a square) is cut into rectangles of one colour, the white ones (with
    the plate's back, edges and margin) the base link and the black ones a second link,
    all flush on the front face (z = 0), the back face at ``z = -thickness_m``. So the
    projector's light finds each colour's albedo by link, the edges are as sharp as the
    renderer draws them, and flat per-face normals avoid PyBullet's box primitives'
    diagonal shading; coplanar overlapping faces would z-fight.
    """

    def __init__(
        self,
        rig: object,
        model: BoardModel | None = None,
        margin_m: float | None = None,
        thickness_m: float = 0.006,
    ) -> None:
        self.rig = rig
        self.world = rig.world  # type: ignore[attr-defined]
        self.model = model if model is not None else BoardModel()
        self.margin_m = self.model.square_m / 2 if margin_m is None else float(margin_m)
        self.thickness_m = float(thickness_m)
        cw, ch = self.model.size_m  # the squared area
        m = self.margin_m
        self.size_m = (cw + 2 * m, ch + 2 * m)
        hx, hy, t = self.size_m[0] / 2, self.size_m[1] / 2, self.thickness_m
        white = _Mesh()
        black = _Mesh()
        pattern = self.model.pattern()
        cell = self.model.square_m / CELLS_PER_SQUARE
        for colour, mesh in ((0, black), (255, white)):
            # row i of the print runs at y = ch / 2 - i cell: seen from the front (z
            # toward the viewer, x to the right) the print is not mirrored
            for i0, i1, j0, j1 in _rectangles(pattern == colour):
                mesh.quad_z(
                    -cw / 2 + j0 * cell, ch / 2 - i1 * cell, -cw / 2 + j1 * cell,
                    ch / 2 - i0 * cell, 0.0,
                )  # fmt: skip
        if m > 0:  # the margin around the squares, in four strips
            white.quad_z(-hx, -hy, hx, -ch / 2, 0.0)
            white.quad_z(-hx, ch / 2, hx, hy, 0.0)
            white.quad_z(-hx, -ch / 2, -cw / 2, ch / 2, 0.0)
            white.quad_z(cw / 2, -ch / 2, hx, ch / 2, 0.0)
        white.quad_z(-hx, -hy, hx, hy, -t, back=True)
        white.edges(hx, hy, t)
        cols, rows = self.model.squares
        tag = (
            f"charuco-{cols}x{rows}-{self.model.square_m * 1e3:.2f}-{self.model.dictionary}"
            f"-{m * 1e3:.2f}-{t * 1e3:.2f}"
        )
        c = self.world.client
        vis_white = pb.createVisualShape(
            pb.GEOM_MESH, fileName=white.write(f"board-{tag}-white"), physicsClientId=c
        )
        vis_black = pb.createVisualShape(
            pb.GEOM_MESH, fileName=black.write(f"board-{tag}-black"), physicsClientId=c
        )
        self.uid = pb.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=vis_white,
            basePosition=list(PARK_POSITION),
            linkMasses=[0],
            linkCollisionShapeIndices=[-1],
            linkVisualShapeIndices=[vis_black],
            linkPositions=[[0, 0, 0]],
            linkOrientations=[[0, 0, 0, 1]],
            linkInertialFramePositions=[[0, 0, 0]],
            linkInertialFrameOrientations=[[0, 0, 0, 1]],
            linkParentIndices=[0],
            linkJointTypes=[pb.JOINT_FIXED],
            linkJointAxis=[[0, 0, 1]],
            physicsClientId=c,
        )
        for link, rgba in ((-1, WHITE_RGBA), (0, BLACK_RGBA)):
            pb.changeVisualShape(
                self.uid, link, rgbaColor=list(rgba), textureUniqueId=-1, physicsClientId=c
            )
        self.T_table_board = make_T(np.eye(3), PARK_POSITION)
        self._refresh_light()

    def _refresh_light(self) -> None:
        # the projector's light looks surface albedo up per body: a new body bumps
        # SimWorld.scene_version (a new albedo table), a moved one SimWorld.version (a
        # new shadow map)
        self.world.scene_version += 1
        self.world.version += 1

    def corners_board(self) -> np.ndarray:
        """The plate's four corners (4, 3) on its front face, board frame."""
        hx, hy = self.size_m[0] / 2, self.size_m[1] / 2
        return np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]], dtype=float)

    def corner_points_board(self) -> np.ndarray:
        """The board's inner corners (N, 3) in the target's frame, by OpenCV corner id
        (:meth:`BoardModel.object_points` carried from OpenCV's board frame: x the same,
        y and z reversed, origin moved to the plate's centre)."""
        X = self.model.object_points().astype(np.float64)
        cw, ch = self.model.size_m
        return np.column_stack([X[:, 0] - cw / 2, ch / 2 - X[:, 1], -X[:, 2]])

    def set_pose(self, T_table_board: np.ndarray) -> None:
        """Hold the board at ``T_table_board`` (its front-face frame in the table frame)."""
        T = np.asarray(T_table_board, dtype=float)
        pb.resetBasePositionAndOrientation(
            self.uid,
            T[:3, 3].tolist(),
            list(quat_from_R(T[:3, :3])),
            physicsClientId=self.world.client,
        )
        self.T_table_board = T.copy()
        self.world.version += 1

    def park(self) -> None:
        """Take the board far out of every view."""
        self.set_pose(make_T(np.eye(3), PARK_POSITION))

    def remove(self) -> None:
        """Take the board out of the world altogether."""
        if self.uid >= 0 and self.world.client >= 0:
            pb.removeBody(self.uid, physicsClientId=self.world.client)
            self.uid = -1
            self._refresh_light()


class _Mesh:
    """A triangle mesh of flat quads with one normal each, written as an OBJ file."""

    def __init__(self) -> None:
        self.v: list[tuple[float, float, float]] = []
        self.n: list[tuple[float, float, float]] = []
        self.f: list[tuple[int, int, int, int]] = []  # 1-based vertex indices, normal

    def quad(self, corners: list[tuple[float, float, float]], normal: tuple) -> None:
        """A quad from four corners counter-clockwise seen from its ``normal`` side."""
        base = len(self.v)
        self.v += corners
        self.n.append(normal)
        k = len(self.n)
        a, b, c, d = base + 1, base + 2, base + 3, base + 4
        self.f += [(a, b, c, k), (a, c, d, k)]

    def quad_z(
        self, x0: float, y0: float, x1: float, y1: float, z: float, back: bool = False
    ) -> None:
        if back:
            self.quad([(x0, y0, z), (x0, y1, z), (x1, y1, z), (x1, y0, z)], (0, 0, -1))
        else:
            self.quad([(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)], (0, 0, 1))

    def edges(self, hx: float, hy: float, t: float) -> None:
        z0, z1 = -t, 0.0
        self.quad([(-hx, -hy, z0), (hx, -hy, z0), (hx, -hy, z1), (-hx, -hy, z1)], (0, -1, 0))
        self.quad([(hx, hy, z0), (-hx, hy, z0), (-hx, hy, z1), (hx, hy, z1)], (0, 1, 0))
        self.quad([(hx, -hy, z0), (hx, hy, z0), (hx, hy, z1), (hx, -hy, z1)], (1, 0, 0))
        self.quad([(-hx, hy, z0), (-hx, -hy, z0), (-hx, -hy, z1), (-hx, hy, z1)], (-1, 0, 0))

    def write(self, name: str) -> str:
        """Write to the shared asset folder (one file per geometry: PyBullet caches
        meshes by file name) atomically; returns the path."""
        path = Path(tempfile.gettempdir()) / "camproj-assets" / f"{name}.obj"
        if not path.exists():
            lines = [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in self.v]
            lines += [f"vn {x:.1f} {y:.1f} {z:.1f}" for x, y, z in self.n]
            lines += [f"f {a}//{k} {b}//{k} {c}//{k}" for a, b, c, k in self.f]
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text("\n".join(lines) + "\n")
            os.replace(tmp, path)  # atomic: parallel workers never read half a file
        return str(path)


def _rectangles(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of a 2-D mask with disjoint rectangles ``(i0, i1, j0, j1)``
    (rows ``i0..i1-1``, columns ``j0..j1-1``): each row's runs, a run merged with the
    one below it when both span the same columns."""
    open_: dict[tuple[int, int], int] = {}  # (j0, j1) -> first row
    out = []
    for i in range(mask.shape[0] + 1):
        runs = set()
        if i < mask.shape[0]:
            row = np.concatenate([[False], mask[i], [False]]).astype(np.int8)
            d = np.diff(row)
            runs = set(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))
        for span in list(open_):
            if span not in runs:
                out.append((open_.pop(span), i, span[0], span[1]))
        for span in runs:
            open_.setdefault(span, i)
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * K @ K


FRONT_MARGIN_PX = 16.0  # a whole view: the squared area's margin from the image border
FRONT_NEAR_M = 0.45  # the nearest board distance, low in the image (m)
FRONT_LOW_HEIGHT_M = (0.02, 0.06)  # a board laid low: its centre's height (m)
FRONT_CANDIDATES = 20  # poses that fit, tried per outer cell for the farthest reach
FRONT_MIN_CORNERS = 15  # inner corners a partial view must bring into the image
FRONT_OVERHANG = 0.25  # how far past the image's border (of its size) an outer view's
# centre may go: the board then runs past the border and its corners reach the image's


class SimBoardPresenter:
    """The person holding the calibration board (simulated).

    ``show_front(k, n)`` holds the printed side toward the Kinect in the k-th of n
    varied poses (0.6-1.0 m away where the table allows it, tilted 30-40 deg, or laid
    nearly flat low in the image), spread over a 3 x 3 grid of the image's cells: in
    the centre cell the board is seen whole, in the eight outer ones it is pushed past
    the image's border so that its corners reach the image's corners and edges (a
    ChArUco board's corners are identified in part views, issue 13);
    ``show_toward(k, target_px)`` pushes it past the border so that its corners come as
    near the image pixel ``target_px`` as they can while the markers around them show
    (the calibration's planned views into cells no corner reached);
    ``show_back(k, n, box_px)`` holds the plain back toward the rig where the projector
    draws the projector pixel box ``(u0, v0, u1, v1)``, tilted 15-30 deg;
    ``take_away()`` clears the views. Poses are drawn from ``seed`` and kept only if
    the board stays above the table, as a person would. The rig's nominal device poses
    (the rig configuration, what the person sees on the monitor) are used; the
    calibration itself never reads them.
    """

    front_tilt_deg = (30.0, 40.0)
    front_distance_m = (0.6, 1.0)
    back_tilt_deg = (15.0, 30.0)

    def __init__(self, rig: object, model: BoardModel | None = None, seed: int = 0) -> None:
        self.rig = rig
        self.target = BoardTarget(rig, model)
        self.model = self.target.model
        self.seed = int(seed)
        cfg = rig.world.rig  # type: ignore[attr-defined]
        self._kinect = cfg.kinect
        self._projector = cfg.projector
        self._table_half = (cfg.table_size_m[0] / 2, cfg.table_size_m[1] / 2)

    # -- the presenter protocol --------------------------------------------------------
    def show_front(self, index: int, count: int) -> None:
        rng = np.random.default_rng([self.seed, 1, index])
        self.target.set_pose(self._front_pose(index, count, rng))

    def show_toward(self, index: int, target_px: tuple[float, float]) -> None:
        rng = np.random.default_rng([self.seed, 3, index])
        self.target.set_pose(self._toward_pose(target_px, rng))

    def show_back(self, index: int, count: int, box_px: tuple[float, ...]) -> None:
        rng = np.random.default_rng([self.seed, 2, index])
        self.target.set_pose(self._back_pose(index, count, box_px, rng))

    def take_away(self) -> None:
        self.target.park()

    def close(self) -> None:
        self.target.remove()

    # -- poses -------------------------------------------------------------------------
    def _pinhole_px(self, T_table_board: np.ndarray, P_board: np.ndarray) -> np.ndarray:
        """Nominal Kinect pinhole pixels (N, 2) of board-frame points (NaN behind 0.3 m)."""
        intr = self._kinect.intrinsics
        Pk = transform_points(
            inv_T(self._kinect.T_table_view), transform_points(T_table_board, P_board)
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.column_stack(
                [intr.fx * Pk[:, 0] / Pk[:, 2] + intr.cx, intr.fy * Pk[:, 1] / Pk[:, 2] + intr.cy]
            )
        uv[Pk[:, 2] < 0.3] = np.nan
        return uv

    def _inside(self, uv: np.ndarray, margin_px: float) -> np.ndarray:
        intr = self._kinect.intrinsics
        with np.errstate(invalid="ignore"):
            return (
                (uv[:, 0] > margin_px)
                & (uv[:, 0] < intr.width - 1 - margin_px)
                & (uv[:, 1] > margin_px)
                & (uv[:, 1] < intr.height - 1 - margin_px)
            )

    def _in_kinect_image(self, T_table_board: np.ndarray, margin_px: float) -> bool:
        """Whether the squared area and a bit of white around it is in the Kinect's
        image, ``margin_px`` in from its border."""
        s = self.model.square_m
        hx, hy = self.model.size_m[0] / 2 + 0.3 * s, self.model.size_m[1] / 2 + 0.3 * s
        corners = np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]])
        uv = self._pinhole_px(T_table_board, corners)
        return bool(np.all(self._inside(uv, margin_px)))

    def _pattern_in_kinect_image(self, T_table_board: np.ndarray, box_board: np.ndarray) -> bool:
        """Whether the projected pattern's box on the board's back (its four corners
        ``box_board``, board frame), grown by 3 cm, is in the Kinect's image, 6 px in."""
        c = box_board.mean(axis=0)
        grown = c + (box_board - c) * (1 + 0.03 / np.linalg.norm(box_board - c, axis=1))[:, None]
        uv = self._pinhole_px(T_table_board, grown)
        return bool(np.all(self._inside(uv, 6.0)))

    def _seen_corners(self, T_table_board: np.ndarray) -> np.ndarray:
        """The normalised pinhole radii ``|(u - cx) / fx, (v - cy) / fy|`` of the inner
        corners that fall in the image far enough in from its border for the corner's
        two markers to show whole: a square's pixels, plus the lens' outward push."""
        intr = self._kinect.intrinsics
        uv = self._seen_corner_px(T_table_board)
        x, y = (uv[:, 0] - intr.cx) / intr.fx, (uv[:, 1] - intr.cy) / intr.fy
        return np.hypot(x, y)

    def _seen_corner_px(self, T_table_board: np.ndarray) -> np.ndarray:
        """The nominal pinhole pixels (N, 2) of the inner corners that
        :meth:`_seen_corners` counts as seen."""
        intr = self._kinect.intrinsics
        P = self.target.corner_points_board()
        uv = self._pinhole_px(T_table_board, P)
        z = transform_points(inv_T(self._kinect.T_table_view), T_table_board[:3, 3][None])[0, 2]
        margin = FRONT_MARGIN_PX + intr.fx * self.model.square_m / max(z, 0.3)
        return uv[self._inside(uv, margin)]

    def _above_table(self, T_table_board: np.ndarray, clearance_m: float = 0.015) -> bool:
        P = transform_points(T_table_board, self.target.corners_board())
        back = P - T_table_board[:3, 2] * self.target.thickness_m
        return bool(np.all(P[:, 2] > clearance_m) and np.all(back[:, 2] > clearance_m))

    def _front_pose(self, index: int, count: int, rng: np.random.Generator) -> np.ndarray:
        intr = self._kinect.intrinsics
        # spread the board's centre over a 3 x 3 grid of cells covering the whole image
        # (shuffled order), as OpenCV's and Bouguet's calibration guides ask: the corner
        # cells put the board into the image corners, where the lens distorts most and
        # where a distortion fitted only to the centre extrapolates worst (issue 13);
        # nearer than 0.6 m only where the table leaves no room (low in the image)
        order = np.random.default_rng([self.seed, 0]).permutation(9)
        cell = int(order[index % 9])
        gu, gv = cell % 3, cell // 3
        # in the centre cell the board is seen whole; in the eight outer cells the person
        # pushes it past the image's border, keeping FRONT_MIN_CORNERS corners in view,
        # the best of FRONT_CANDIDATES such poses by how far out its corners reach
        lo = [(-FRONT_OVERHANG, 1 / 3), (1 / 3, 2 / 3), (2 / 3, 1 + FRONT_OVERHANG)]
        best, best_reach, found = None, -1.0, 0
        for attempt in range(3000):
            if best is not None and (cell == 4 or found >= FRONT_CANDIDATES or attempt >= 1500):
                return best
            if attempt < 1500:
                u = rng.uniform(*lo[gu]) * intr.width
                v = rng.uniform(*lo[gv]) * intr.height
            else:
                u, v = rng.uniform(0, intr.width), rng.uniform(0, intr.height)
            T = self._held_at(u, v, gv == 2, attempt, rng)
            if T is None:
                continue
            if cell == 4:
                # a margin in from the pinhole image's border: the lens moves the
                # image's outer parts outward (16.5 px at the corners, docs/rig.md)
                if self._in_kinect_image(T, FRONT_MARGIN_PX):
                    return T
                continue
            radii = self._seen_corners(T)
            if len(radii) >= FRONT_MIN_CORNERS:
                found += 1
                if radii.max() > best_reach:
                    best, best_reach = T, float(radii.max())
        if best is not None:
            return best
        raise _no_pose()

    def _toward_pose(self, target_px: tuple[float, float], rng: np.random.Generator) -> np.ndarray:
        """A pose whose seen corners (:meth:`_seen_corner_px`) come nearest the pixel
        ``target_px``: the board's centre drawn within a third of the image of it (up
        to :data:`FRONT_OVERHANG` past the border), the best of FRONT_CANDIDATES poses
        that show FRONT_MIN_CORNERS corners."""
        intr = self._kinect.intrinsics
        tu, tv = (float(t) for t in target_px)
        w, h = intr.width, intr.height
        span_u = (max(tu - w / 3, -FRONT_OVERHANG * w), min(tu + w / 3, (1 + FRONT_OVERHANG) * w))
        span_v = (max(tv - h / 3, -FRONT_OVERHANG * h), min(tv + h / 3, (1 + FRONT_OVERHANG) * h))
        best, best_gap, found = None, np.inf, 0
        for attempt in range(3000):
            if best is not None and (found >= FRONT_CANDIDATES or attempt >= 1500):
                return best
            u, v = rng.uniform(*span_u), rng.uniform(*span_v)
            T = self._held_at(u, v, v > 2 * h / 3, attempt, rng)
            if T is None:
                continue
            uv = self._seen_corner_px(T)
            if len(uv) >= FRONT_MIN_CORNERS:
                found += 1
                gap = float(np.min(np.hypot(uv[:, 0] - tu, uv[:, 1] - tv)))
                if gap < best_gap:
                    best, best_gap = T, gap
        if best is not None:
            return best
        raise _no_pose()

    def _held_at(
        self, u: float, v: float, low_row: bool, attempt: int, rng: np.random.Generator
    ) -> np.ndarray | None:
        """A board pose drawn with its centre on the Kinect's pinhole ray through
        ``(u, v)`` (0.6-1.0 m, nearer for the image's bottom row ``low_row`` or after 500
        attempts), tilted and rolled, or laid low on the table for the bottom row on
        even attempts; None where it would not stay above the table."""
        intr = self._kinect.intrinsics
        T_table_w = self._kinect.T_table_view
        cam = T_table_w[:3, 3]
        d_lo, d_hi = self.front_distance_m
        if low_row or attempt >= 500:  # the image's bottom row meets the table early
            d_lo = min(d_lo, FRONT_NEAR_M)
        d = rng.uniform(d_lo, d_hi)
        ray_k = np.array([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, 1.0])
        ray = T_table_w[:3, :3] @ (ray_k / np.linalg.norm(ray_k))
        centre = cam + d * ray
        z = -ray  # the printed face toward the camera
        x = T_table_w[:3, 0] - (T_table_w[:3, 0] @ z) * z
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(z, x), z])
        phi = rng.uniform(0, 2 * np.pi)
        tilt = np.radians(rng.uniform(*self.front_tilt_deg))
        if low_row and attempt % 2 == 0 and ray[2] < -0.1:
            # the image's bottom row sees the table close by, where no board held up
            # fits: the person lays the board nearly flat a few cm above the table
            # (seen 30-45 deg off its normal from the Kinect on the default rig)
            centre = cam + ray * ((rng.uniform(*FRONT_LOW_HEIGHT_M) - cam[2]) / ray[2])
            z = np.array([0.0, 0.0, 1.0])
            x = T_table_w[:3, 0] - (T_table_w[:3, 0] @ z) * z
            x /= np.linalg.norm(x)
            R = np.column_stack([x, np.cross(z, x), z])
            tilt = np.radians(rng.uniform(0.0, 10.0))
        axis = R @ np.array([np.cos(phi), np.sin(phi), 0.0])
        roll = np.radians(rng.uniform(-20.0, 20.0))
        R = _rotation_about(axis, tilt) @ R @ _rotation_about([0, 0, 1], roll)
        T = make_T(R, centre)
        return T if self._above_table(T) else None

    def _back_pose(
        self, index: int, count: int, box_px: tuple[float, ...], rng: np.random.Generator
    ) -> np.ndarray:
        pintr = self._projector.intrinsics
        T_tp = self._projector.T_table_view
        u0, v0, u1, v1 = (float(b) for b in box_px)
        box = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]])
        rays_p = np.column_stack(
            [(box[:, 0] - pintr.cx) / pintr.fx, (box[:, 1] - pintr.cy) / pintr.fy, np.ones(4)]
        )
        centre_p = np.array(
            [((u0 + u1) / 2 - pintr.cx) / pintr.fx, ((v0 + v1) / 2 - pintr.cy) / pintr.fy, 1.0]
        )
        centre_p /= np.linalg.norm(centre_p)
        cam = self._kinect.T_table_view[:3, 3]
        half = np.array(self.target.size_m) / 2 - 0.015
        # first the pose asked for (a tilt direction per index, 0.55-0.8 m from the
        # projector), then nearer, then any tilt direction, then a smaller tilt
        for attempt in range(4000):
            d = rng.uniform(0.55 if attempt < 1000 else 0.4, 0.8)
            centre = transform_points(T_tp, d * centre_p)
            # the back (-z of the board) toward the rig, between the projector and the
            # Kinect: z points away from them
            z = _unit(centre - T_tp[:3, 3]) + _unit(centre - cam)
            z /= np.linalg.norm(z)
            x = T_tp[:3, 0] - (T_tp[:3, 0] @ z) * z
            x /= np.linalg.norm(x)
            R = np.column_stack([-x, np.cross(z, -x), z])  # x flipped: seen from the back
            phi = 2 * np.pi * (index + rng.uniform(-0.15, 0.15)) / max(count, 1)
            if attempt >= 2000:
                phi = rng.uniform(0, 2 * np.pi)
            lo, hi = self.back_tilt_deg if attempt < 3000 else (5.0, self.back_tilt_deg[0])
            tilt = np.radians(rng.uniform(lo, hi))
            axis = R @ np.array([np.cos(phi), np.sin(phi), 0.0])
            R = _rotation_about(axis, tilt) @ R
            T = make_T(R, centre)
            # where the box's corner rays meet the board's back face
            T_board_p = inv_T(T) @ T_tp
            o = T_board_p[:3, 3]
            dirs = rays_p @ T_board_p[:3, :3].T
            back_z = -self.target.thickness_m
            s = (back_z - o[2]) / dirs[:, 2]
            hits = o + s[:, None] * dirs
            on_board = np.all(s > 0) and np.all(np.abs(hits[:, :2]) < half)
            to_cam = cam - centre
            facing = -(R[:, 2] @ to_cam) / np.linalg.norm(to_cam) > 0.4
            far_enough = np.linalg.norm(to_cam) > 0.58
            if (
                on_board
                and facing
                and far_enough
                and self._pattern_in_kinect_image(T, hits)
                and self._above_table(T)
            ):
                return T
        raise CalibrationError(
            "board not found",
            "the person holding the board found no pose where the Kinect sees its back "
            "under the projected pattern",
        )


def _no_pose() -> CalibrationError:
    return CalibrationError(
        "board not found",
        "the person holding the board found no pose where the Kinect sees enough of it",
    )


def hand_eye_candidate_poses(rig: object, count: int = 30, seed: int = 0) -> list[np.ndarray]:
    """Arm configurations an operator would jog to for the hand–eye calibration: the
    wrist camera 0.35–0.5 m from the projected board's centre (where the projector aims),
    looking at it from 5–35° off the vertical, turned freely about its axis. The
    operator aims with the wrist camera's nominal mount and the arm's own inverse
    kinematics; whether the camera then sees the whole board is for the calibration to
    find out."""
    from camproj.frames import inv_T, look_at
    from camproj.sim.world import HAND_LINK, wrist_camera_mount

    rng = np.random.default_rng(seed)
    centre = np.array(rig.world.rig.projector.target_table)
    T_c_e = inv_T(wrist_camera_mount())
    out = []
    for _ in range(count):
        dist = rng.uniform(0.35, 0.5)
        tilt, az = np.radians(rng.uniform(5, 35)), rng.uniform(-np.pi, np.pi)
        eye = centre + dist * np.array(
            [np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)]
        )
        spin = rng.uniform(-np.pi, np.pi)
        up = np.array([np.cos(spin), np.sin(spin), 0.0])
        T_a_c = look_at(eye, centre, up=up)
        T_a_e = T_a_c @ T_c_e
        q = pb.calculateInverseKinematics(
            rig.arm.uid, HAND_LINK, T_a_e[:3, 3].tolist(), list(quat_from_R(T_a_e[:3, :3])),
            maxNumIterations=200, physicsClientId=rig.world.client,
        )  # fmt: skip
        out.append(np.array(q[:7]))
    return out
