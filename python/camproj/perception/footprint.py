"""The footprint rectangle that p_π and w are read from (detect.py, "facing from the
footprint").

The minimum-area rectangle (``cv2.minAreaRect``, rotating calipers: Toussaint, "Solving
geometric problems with the rotating calipers", MELECON 1983) is exact for a box, but for
a footprint with rounded ends it is ill-posed: a mug's body with its handle is a teardrop
whose minimum-area and minimum-width rectangles lie flush with either tangent from the
handle to the body, 20–30° off the mug's axis, and a lying cylinder's stadium has a flat
range of near-minimal widths. The orientation taken here is the middle of the range of
directions in which the footprint's width is within ``WIDTH_TOL`` of its minimum (a circular
mean with period 90°): a box's sharp minimum is kept, a rounded footprint gets its axis of
symmetry.
"""

from __future__ import annotations

import numpy as np

WIDTH_TOL = 0.06  # directions whose width is within 6 % of the minimum
STEP_DEG = 0.5


def footprint_rectangle(
    uv: np.ndarray, angle_deg: float | None = None
) -> tuple[tuple[float, float], tuple[float, float], float]:
    """The bounding rectangle of the (K, 2) points ``uv`` in the robust minimum-width
    orientation, or at ``angle_deg`` when given (the sides of the object's seen faces,
    :func:`side_direction`), as ``cv2.minAreaRect`` returns one: centre, (side along the
    angle, the other side), angle in degrees."""
    uv = np.asarray(uv, dtype=np.float64)
    if angle_deg is None:
        th = np.radians(np.arange(0.0, 90.0, STEP_DEG))
        c, s = np.cos(th), np.sin(th)
        a = uv[:, 0:1] * c + uv[:, 1:2] * s  # (K, T): along each direction
        b = -uv[:, 0:1] * s + uv[:, 1:2] * c  # and across it
        wa, wb = np.ptp(a, axis=0), np.ptp(b, axis=0)
        width = np.minimum(wa, wb)
        near = width <= width.min() * (1.0 + WIDTH_TOL)
        z = np.exp(4j * th[near]).mean()
        t = (np.angle(z) / 4.0) % (np.pi / 2)
    else:
        t = np.radians(angle_deg) % (np.pi / 2)
    ct, st = np.cos(t), np.sin(t)
    pa = uv[:, 0] * ct + uv[:, 1] * st
    pb = -uv[:, 0] * st + uv[:, 1] * ct
    ma, mb = (pa.max() + pa.min()) / 2, (pb.max() + pb.min()) / 2
    centre = (float(ma * ct - mb * st), float(ma * st + mb * ct))
    return centre, (float(np.ptp(pa)), float(np.ptp(pb))), float(np.degrees(t))


def surface_normals(points_map: np.ndarray, labels: np.ndarray, step_px: int) -> np.ndarray:
    """Unit surface normals (H, W, 3) of a point map from central differences ``step_px``
    apart, zero where a neighbour has no depth or lies in another region (``labels``): the
    cross product of the map's two image-direction tangents (a finite-difference
    normal; Hoppe et al., "Surface reconstruction from unorganized points", SIGGRAPH 1992,
    take the plane of the neighbours instead)."""
    k = int(step_px)
    H, W = labels.shape
    n = np.zeros((H, W, 3), np.float64)
    if H <= 2 * k or W <= 2 * k:
        return n
    c = labels[k:-k, k:-k]
    du = points_map[k:-k, 2 * k :] - points_map[k:-k, : -2 * k]
    dv = points_map[2 * k :, k:-k] - points_map[: -2 * k, k:-k]
    ok = (
        (c > 0)
        & (labels[k:-k, 2 * k :] == c)
        & (labels[k:-k, : -2 * k] == c)
        & (labels[2 * k :, k:-k] == c)
        & (labels[: -2 * k, k:-k] == c)
    )
    m = np.cross(du, dv)
    norm = np.linalg.norm(m, axis=2)
    ok &= norm > 0
    m[ok] /= norm[ok][:, None]
    m[~ok] = 0.0
    n[k:-k, k:-k] = m
    return n


def side_direction(
    normals: np.ndarray, up: np.ndarray, e1: np.ndarray, e2: np.ndarray,
    max_up: float, min_pixels: int, min_resultant: float,
) -> float | None:  # fmt: skip
    """The direction of an object's sides from the faces the camera sees, or None.

    Parameters
    ----------
    normals : (K, 3)
        Unit surface normals of the object's pixels (zero rows: none there), camera frame.
    up : (3,)
        The table normal N_π.
    e1, e2 : (3,)
        An orthonormal basis of the table plane; the angle is returned in it.
    max_up : float
        Pixels whose normal has ``|n·N_π|`` above this are not on a side face (tops).
    min_pixels : int
        Fewer side pixels than this: None.
    min_resultant : float
        The side normals' azimuths θ taken with period 90° (a box's four sides are one
        direction): None unless the mean resultant length |mean exp(4iθ)| reaches this.

    Returns
    -------
    angle_deg or None
        The sides' direction in [0, 90) degrees in (e1, e2).

    Notes
    -----
    Beyond the seed (its Sec. 3.4 takes the axes from the PCA of the points): an object
    with flat sides shows them as faces whose normals lie in the table plane, and each
    seen face gives the direction of the object's own sides wherever the rest is hidden
    (a partly hidden box, a blob whose seen outline is turned against its box). The mean
    is the circular mean of 4θ (Mardia & Jupp, "Directional Statistics", 2000, Sec. 2.2,
    for axial data of period 90°). A round object's side normals spread over every
    azimuth and give a short resultant: None, and the footprint rule stays.
    """
    n = np.asarray(normals, np.float64)
    c = n @ up
    side = (np.linalg.norm(n, axis=1) > 0.5) & (np.abs(c) <= max_up)
    if int(side.sum()) < min_pixels:
        return None
    th = np.arctan2(n[side] @ e2, n[side] @ e1)
    z = np.exp(4j * th).mean()
    if abs(z) < min_resultant:
        return None
    return float(np.degrees(np.angle(z) / 4.0) % 90.0)
