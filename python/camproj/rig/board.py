"""The calibration board and the person who holds it: part of a rig's set-up.

Calibration (seed Sec. 3.1) needs a printed board shown to the Kinect at varied poses
and its plain back held under the projector. :class:`BoardModel` is what the system
knows of the board (its label); a :class:`BoardPresenter` is whoever holds it — a
person at a real rig, :class:`camproj.sim.targets.SimBoardPresenter` in simulation.

The printed side is a ChArUco board (Garrido-Jurado et al., "Automatic generation and
detection of highly reliable fiducial markers under occlusion", Pattern Recognition 47,
2014; OpenCV's ``cv2.aruco.CharucoBoard``): a checkerboard whose white squares carry
ArUco markers. Each marker names itself, so each checkerboard corner between two
markers is identified from the markers around it, and a view that shows only part of
the board still gives labelled corners. That lets the board run past the image's
border, putting corners into the image's corners, where the lens distorts most
(issue 13: with a plain checkerboard, which must be seen whole, the image's outer fifth
of radius had no corners and the distortion was extrapolated there).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

CELLS_PER_SQUARE = 10  # the printed pattern's grid: a square is 10 x 10 cells
MARKER_CELLS = 6  # a marker is 6 x 6 cells: 4 x 4 bits and a one-cell black border,
# with two white cells around it: the corners' sub-pixel windows see plain squares


@dataclass(frozen=True)
class BoardModel:
    """The printed ChArUco board as calibration knows it, like a real board's label:
    ``squares`` (columns, rows), the square size in metres and the ArUco dictionary
    (an OpenCV ``cv2.aruco.DICT_*`` name). The markers are 6/10 of a square (a 4 x 4-bit
    marker with its border on a grid of 10 cells a square, so the printed pattern is
    exact on that grid). Its corners are the ``(columns - 1) x (rows - 1)`` inner
    corners of the checkerboard, numbered as OpenCV's ``CharucoBoard`` numbers them."""

    squares: tuple[int, int] = (9, 7)
    square_m: float = 0.05
    dictionary: str = "DICT_4X4_50"

    def __post_init__(self) -> None:
        cols, rows = self.squares
        if cols < 3 or rows < 3:
            raise ValueError(f"BoardModel.squares: need at least 3 x 3, got {self.squares}")
        if not self.square_m > 0:
            raise ValueError(f"BoardModel.square_m: must be positive, got {self.square_m}")
        if not hasattr(cv2.aruco, self.dictionary):
            raise ValueError(f"BoardModel.dictionary: unknown ArUco dictionary {self.dictionary!r}")
        need = (cols * rows) // 2
        have = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        if have.bytesList.shape[0] < need:
            raise ValueError(
                f"BoardModel.dictionary: {self.dictionary} has fewer than the {need} markers "
                f"a {cols} x {rows} board needs"
            )

    @property
    def marker_m(self) -> float:
        return self.square_m * MARKER_CELLS / CELLS_PER_SQUARE

    @property
    def inner_corners(self) -> tuple[int, int]:
        """(columns, rows) of the checkerboard's inner corners."""
        return (self.squares[0] - 1, self.squares[1] - 1)

    @property
    def size_m(self) -> tuple[float, float]:
        """Width and height of the squared area (m)."""
        return (self.squares[0] * self.square_m, self.squares[1] * self.square_m)

    @cached_property
    def charuco(self) -> cv2.aruco.CharucoBoard:
        """OpenCV's board object (its frame: origin at the squared area's top-left
        outer corner as printed, x along a row, y down the columns, z into the board)."""
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(tuple(self.squares), self.square_m, self.marker_m, d)

    def object_points(self) -> np.ndarray:
        """Every inner corner (N, 3) float32 in OpenCV's board frame, by corner id."""
        return np.asarray(self.charuco.getChessboardCorners(), dtype=np.float32).reshape(-1, 3)

    def pattern(self) -> np.ndarray:
        """The printed pattern, one uint8 pixel (0 black, 255 white) per cell of the
        :data:`CELLS_PER_SQUARE` grid, row 0 at the board's top as printed."""
        cols, rows = self.squares
        size = (cols * CELLS_PER_SQUARE, rows * CELLS_PER_SQUARE)
        img = self.charuco.generateImage(size, marginSize=0, borderBits=1)
        return np.where(img > 127, 255, 0).astype(np.uint8)


@runtime_checkable
class BoardPresenter(Protocol):
    """The person who holds the printed board while the system calibrates."""

    model: BoardModel

    def show_front(self, index: int, count: int) -> None:
        """Hold the printed side toward the Kinect: the ``index``-th of ``count`` varied
        poses (any index: a pose that failed may be asked for again with a new one)."""
        ...

    def show_toward(self, index: int, target_px: tuple[float, float]) -> None:
        """Hold the printed side toward the Kinect so that its corners reach the image
        pixel ``target_px`` (a part of the image no view has covered yet), running past
        the image's border as far as needed; ``index`` numbers these views."""
        ...

    def show_back(self, index: int, count: int, box_px: tuple[float, ...]) -> None:
        """Hold the plain back side toward the rig where the projector draws the pixel
        box ``(u0, v0, u1, v1)``, tilted, the ``index``-th of ``count`` poses."""
        ...

    def take_away(self) -> None:
        """Take the board out of every view (the table is left empty)."""
        ...
