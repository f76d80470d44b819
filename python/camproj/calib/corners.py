"""Finding calibration boards and reading depth at their corners (seed Sec. 3.1, 3.2,
Eq. 1).

The printed ChArUco board in the Kinect's colour image (seen whole or in part), the
projected checkerboard in the ratio image
``(pattern - black) / (white - black)``, the corners' order fixed by the board's two
differently coloured ends, and the depth at a sub-pixel corner from a robust local fit.
"""

from __future__ import annotations

import cv2
import numpy as np

# depth read around a corner: window half size (px) and the share of readings needed
DEPTH_HALF_PX = 6
DEPTH_MIN_VALID = 0.4
LIT_DIFF = 12.0  # white - black difference (DN, smoothed) that counts as "lit by the projector"


def grey(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY).astype(np.float32)


RATIO_SMOOTH_PX = 1.0  # Gaussian sigma on the three images against the camera's noise


def ratio_image(shown: np.ndarray, black: np.ndarray, white: np.ndarray) -> np.ndarray:
    """``(shown - black) / (white - black)`` as uint8, 0 where white adds no light.

    The three grey images are first smoothed (Gaussian, :data:`RATIO_SMOOTH_PX`): a
    camera's noise (about 2.5 DN a frame) divided by a small white-minus-black
    difference (40 DN on the board's back) would otherwise speckle the ratio and break
    the corner detector; a symmetric blur leaves the corners where they are."""
    g, g0, g1 = (cv2.GaussianBlur(grey(x), (0, 0), RATIO_SMOOTH_PX) for x in (shown, black, white))
    den = g1 - g0
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(den > LIT_DIFF, (g - g0) / den, 0.0)
    return np.clip(r * 255.0, 0, 255).astype(np.uint8)


CHARUCO_MIN_CORNERS = 6  # a view of the printed board with fewer corners is not used
CHARUCO_MIN_MARKERS = 1  # markers around an inner corner that must be found to keep it
SADDLE_SIGMA_PX = 1.5  # Gaussian smoothing before the saddle fit
SADDLE_HALF_PX = 2  # the saddle fit's window: (2 half + 1)^2 pixels


def find_charuco(gray: np.ndarray, model: object) -> tuple[np.ndarray, np.ndarray] | None:
    """The printed ChArUco board's corners seen in ``gray``: ``(object points (N, 3)
    float32 in OpenCV's board frame, sub-pixel pixels (N, 2) float64)``, or None when
    fewer than :data:`CHARUCO_MIN_CORNERS` are found.

    OpenCV's ``cv2.aruco.CharucoDetector`` (Garrido-Jurado et al., Pattern Recognition
    2014): the ArUco markers in the white squares are found and decoded; each inner
    corner with at least :data:`CHARUCO_MIN_MARKERS` of its two neighbouring markers
    found is placed from them. The board may be seen in part: every corner is
    identified by its markers, not by its place in a whole grid; with one marker a
    corner next to the image's border, whose other marker the border cuts, is kept too,
    which brings corners 40-60 px nearer the image's corners (issue 13, docs/rig.md).
    Each corner is then refined as the saddle point of the smoothed image
    (:func:`saddle_refine`), which on the renderer's aliased edges is 2-3 times closer
    to the truth than OpenCV's ``cornerSubPix`` (0.10-0.17 against 0.24-0.45 px RMS
    per view on board seed 0).
    ``model``: a :class:`camproj.rig.board.BoardModel`.
    """
    params = cv2.aruco.CharucoParameters()
    params.minMarkers = CHARUCO_MIN_MARKERS
    detector = cv2.aruco.CharucoDetector(model.charuco, params)
    corners, ids, _, _ = detector.detectBoard(np.ascontiguousarray(gray))
    if ids is None or len(ids) < CHARUCO_MIN_CORNERS:
        return None
    ids = np.asarray(ids).reshape(-1)
    uv, ok = saddle_refine(gray, np.asarray(corners, dtype=np.float64).reshape(-1, 2))
    if ok.sum() < CHARUCO_MIN_CORNERS:
        return None
    return model.object_points()[ids[ok]], uv[ok]


def saddle_refine(
    gray: np.ndarray, uv: np.ndarray, half: int = SADDLE_HALF_PX, sigma: float = SADDLE_SIGMA_PX
) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel checkerboard corners as saddle points (Lucchese & Mitra, "Using saddle
    points for subpixel feature detection in camera calibration targets", APCCAS 2002).

    Around a corner the smoothed image is a saddle: a quadratic ``a x² + b xy + c y² +
    d x + e y + f`` is fitted by least squares to the ``(2 half + 1)²`` pixels of the
    image smoothed with a Gaussian of ``sigma`` around the nearest pixel, and the corner
    moves to where its gradient vanishes; repeated until it moves less than 0.001 px (at
    most 6 times). Returns the refined ``uv`` (N, 2) and a mask of the corners that
    stayed saddles (Hessian determinant < 0), within 1.5 px of each step's centre and
    ``half`` pixels inside the image.
    """
    g = cv2.GaussianBlur(np.asarray(gray, dtype=np.float64), (0, 0), sigma)
    H, W = g.shape
    yy, xx = np.mgrid[-half : half + 1, -half : half + 1]
    x, y = xx.ravel().astype(float), yy.ravel().astype(float)
    pinv = np.linalg.pinv(np.column_stack([x * x, x * y, y * y, x, y, np.ones_like(x)]))
    out = np.array(uv, dtype=np.float64).reshape(-1, 2)
    ok = np.zeros(len(out), dtype=bool)
    for k in range(len(out)):
        p = out[k].copy()
        for _ in range(6):
            iu, iv = int(round(p[0])), int(round(p[1]))
            if iu - half < 0 or iv - half < 0 or iu + half >= W or iv + half >= H:
                ok[k] = False
                break
            a, b, c, d, e, _f = (
                pinv @ g[iv - half : iv + half + 1, iu - half : iu + half + 1].ravel()
            )
            hess = np.array([[2 * a, b], [b, 2 * c]])
            step = np.linalg.solve(hess, -np.array([d, e])) if np.linalg.det(hess) < 0 else None
            if step is None or np.abs(step).max() > 1.5:
                ok[k] = False
                break
            new = np.array([iu, iv]) + step
            ok[k] = True
            done = np.abs(new - p).max() < 1e-3
            p = new
            if done:
                break
        out[k] = p
    return out, ok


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
