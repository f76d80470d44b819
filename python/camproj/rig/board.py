"""The calibration board and the person who holds it: part of a rig's set-up.

Calibration (seed Sec. 3.1) needs a printed checkerboard shown to the Kinect at varied
poses and its plain back held under the projector. :class:`BoardModel` is what the
system knows of the board (its label); a :class:`BoardPresenter` is whoever holds it —
a person at a real rig, :class:`camproj.sim.targets.SimBoardPresenter` in simulation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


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
