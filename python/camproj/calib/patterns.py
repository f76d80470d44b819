"""Bitmaps the projector shows for calibration and tests (seed Sec. 3.1, 3.2).

The seed calibrates the projector against the Kinect by projecting a checkerboard on
the table; its inner corners, found in the camera image, are paired with the projector
pixels that drew them.
"""

from __future__ import annotations

import numpy as np

from camproj.rig.protocols import Intrinsics


def checkerboard(
    intr: Intrinsics, inner_corners: tuple[int, int] = (9, 6), square_px: int = 64,
    centre_px: tuple[float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """A black-and-white checkerboard bitmap and its inner corners' projector pixels.

    ``inner_corners`` is (columns, rows) of inner corners; the board has one more square
    each way plus a white border of one square. Returns ``(bitmap, corners_px)`` with
    ``bitmap`` (H, W) uint8 and ``corners_px`` (rows*cols, 2) float64 in projector pixel
    coordinates (a corner lies between pixels, at a half-integer coordinate), ordered
    row by row as OpenCV's ``findChessboardCorners`` reports them.
    """
    cols, rows = inner_corners
    if cols < 2 or rows < 2 or square_px < 2:
        raise ValueError("checkerboard: need at least 2x2 inner corners and 2 px squares")
    W, H = intr.width, intr.height
    bw, bh = (cols + 1) * square_px, (rows + 1) * square_px
    cx, cy = centre_px if centre_px is not None else (W / 2.0, H / 2.0)
    x0 = int(round(cx - bw / 2.0))
    y0 = int(round(cy - bh / 2.0))
    if (
        x0 - square_px < 0
        or y0 - square_px < 0
        or x0 + bw + square_px > W
        or y0 + bh + square_px > H
    ):
        raise ValueError("checkerboard: the board with its border does not fit the bitmap")
    bitmap = np.zeros((H, W), dtype=np.uint8)
    bitmap[y0 - square_px : y0 + bh + square_px, x0 - square_px : x0 + bw + square_px] = 255
    yy, xx = np.mgrid[0:bh, 0:bw]
    cells = ((yy // square_px) + (xx // square_px)) % 2 == 0
    bitmap[y0 : y0 + bh, x0 : x0 + bw] = np.where(cells, 0, 255).astype(np.uint8)
    gx, gy = np.meshgrid(np.arange(1, cols + 1), np.arange(1, rows + 1))
    corners = np.column_stack(
        [(x0 + gx * square_px - 0.5).ravel(), (y0 + gy * square_px - 0.5).ravel()]
    )
    return bitmap, corners.astype(np.float64)


def white(intr: Intrinsics) -> np.ndarray:
    """Full white."""
    return np.full((intr.height, intr.width), 255, dtype=np.uint8)


def black(intr: Intrinsics) -> np.ndarray:
    """Full black (the projector blanked)."""
    return np.zeros((intr.height, intr.width), dtype=np.uint8)
