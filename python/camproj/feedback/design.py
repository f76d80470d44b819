"""Pattern design on the table (seed Sec. 3.4, from "When there is a single detected object").

Every vertex is designed in the pattern frame F_π of its object — origin p_π, axes w
(the facing direction, toward the camera) and w′ = N_π × w — as 2-D coordinates (a, b)
meaning p_π + a w + b w′, then carried into the Kinect frame and on to the projector
(:mod:`camproj.feedback.bitmap`).

- **Arrow** (one detection): three segments. The tip a lies at distance d from p_π along
  w; the shaft runs from a along w for the object's longest principal extent L; the head
  segments are L/2 long at ±30° to the shaft. The seed sets d = L/2 and takes L as "the
  largest eigenvalue" — a variance in m², so here L is the inlier points' extent along x₁
  (clamped to [4, 15] cm), and d = max(L/2, the object's reach along w + 1.5 cm) so the
  tip never lands on the object.
- **Number** (several detections): seven-segment digits (numbers above 9 too), placed
  along w in front of the object, upright as read from the camera and user's side (the
  digits' up is −w, toward the object), their height set by the object's size (half its
  larger horizontal extent, clamped to [3, 6] cm), the stroke an eighth of the height
  (4–8 mm).

Beyond the seed (which left 3.1 % of its scenes with overlapping patterns): a pattern is
the convex hull of its segments widened by half the stroke; it must not overlap another
pattern or any object's footprint (as the depth map sees it), and must stay on the
visible table and inside the projector's frustum. Conflicts are found in the table plane
and resolved, in this order of preference, by moving the pattern along w (up to 10 cm
further, or 2 cm nearer while clearing its object), rotating it about p_π toward free
space (up to ±75°), or shrinking it (down to 60 %); if nothing fits, nothing is
projected for that object, and the output says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from camproj.geometry import convex_polygons_overlap
from camproj.perception.detect import DetectedObject

# seven-segment layout in a unit digit box (0..1 wide, 0..2 high, up = +y)
SEVEN_SEGMENTS = {
    "a": ((0, 2), (1, 2)),
    "b": ((1, 2), (1, 1)),
    "c": ((1, 1), (1, 0)),
    "d": ((0, 0), (1, 0)),
    "e": ((0, 0), (0, 1)),
    "f": ((0, 1), (0, 2)),
    "g": ((0, 1), (1, 1)),
}
DIGIT_SEGMENTS = {
    "0": "abcdef", "1": "bc", "2": "abged", "3": "abgcd", "4": "fgbc",
    "5": "afgcd", "6": "afgedc", "7": "abc", "8": "abcdefg", "9": "abcdfg",
}  # fmt: skip

ARROW_HEAD_DEG = 30.0  # the seed's Sec. 3.4: the arrow head's lines at ±30° to the shaft


@dataclass(frozen=True)
class DesignParams:
    """The patterns' placement and conflict resolution (beyond the seed's Sec. 3.4,
    which leaves overlaps to future work). Metres and degrees."""

    clearance_m: float = 0.015  # the pattern's start beyond the object's keep-out polygon
    pattern_gap_m: float = 0.02  # between two patterns, so that "2" and "3" never read "23"
    footprint_margin_m: float = 0.015  # around an object's footprint as the depth map sees it
    hidden_depth_m: float = 0.04  # the camera does not see an object's far side: sweep it
    move_further_m: tuple[float, ...] = (0.01, 0.02, 0.03, 0.04, 0.06, 0.08, 0.10)
    move_nearer_m: tuple[float, ...] = (-0.01, -0.02)
    rotate_deg: tuple[int, ...] = (15, -15, 30, -30, 45, -45, 60, -60, 75, -75)
    shrink: tuple[float, ...] = (0.8, 0.6)


DEFAULT_DESIGN = DesignParams()


@dataclass
class PatternSpec:
    """One object's pattern, designed in its F_π (2-D, metres)."""

    number: int
    kind: str  # "arrow" or "number"
    segments_pi: np.ndarray  # (M, 2, 2) in (a along w, b along w')
    stroke_m: float
    p_pi_w: np.ndarray
    w_w: np.ndarray
    w_prime_w: np.ndarray
    shown: bool = True
    adjustment: str | None = None
    segments_w: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))

    def vertices_w(self) -> np.ndarray:
        return self.segments_w.reshape(-1, 3)


def arrow_segments(L_m: float, d_m: float, head_deg: float = ARROW_HEAD_DEG) -> np.ndarray:
    """Arrow in F_π: tip a at d along w, shaft a→b of length L, head a→c, a→d, each arm
    ``head_deg`` off the shaft."""
    a = np.array([d_m, 0.0])
    b = np.array([d_m + L_m, 0.0])
    h = 0.5 * L_m
    t = np.radians(head_deg)
    c = a + h * np.array([np.cos(t), np.sin(t)])
    dd = a + h * np.array([np.cos(t), -np.sin(t)])
    return np.array([[a, b], [a, c], [a, dd]])


def number_segments(number: int, height_m: float, centre_a_m: float) -> np.ndarray:
    """Seven-segment digits of ``number`` in F_π, centred at (centre_a, 0).

    Read from the camera side: the digits' up is −w (toward the object), their right is
    w′ (a reader facing −w with N_π up has (−w) × N_π = N_π × w = w′ on the right).
    """
    text = str(int(number))
    digit_w = 0.5 * height_m
    gap = 0.35 * digit_w
    total = len(text) * digit_w + (len(text) - 1) * gap
    segs = []
    for k, ch in enumerate(text):
        x0 = -total / 2 + k * (digit_w + gap)
        for name in DIGIT_SEGMENTS[ch]:
            (x1, y1), (x2, y2) = SEVEN_SEGMENTS[name]
            p = [
                (x0 + x1 * digit_w, (y1 - 1) * height_m / 2),
                (x0 + x2 * digit_w, (y2 - 1) * height_m / 2),
            ]
            # reader's (right, up) -> F_π (a, b): up = -w, right = w'
            segs.append([[centre_a_m - up, right] for right, up in p])
    return np.array(segs, dtype=np.float64)


def widened_hull(points_2d: np.ndarray, radius_m: float) -> np.ndarray:
    """Convex hull of points widened by ``radius_m`` (an octagonal Minkowski sum), CCW."""
    import cv2

    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = radius_m / np.cos(np.pi / 8) * np.column_stack([np.cos(ang), np.sin(ang)])
    pts = (points_2d[:, None, :] + ring[None, :, :]).reshape(-1, 2).astype(np.float32)
    return cv2.convexHull(pts).reshape(-1, 2).astype(np.float64)


def _inside_convex(poly: np.ndarray, pts: np.ndarray) -> bool:
    """Are all ``pts`` inside the convex CCW polygon ``poly``?"""
    e = np.roll(poly, -1, axis=0) - poly
    rel = pts[:, None, :] - poly[None, :, :]
    cross = e[None, :, 0] * rel[:, :, 1] - e[None, :, 1] * rel[:, :, 0]
    return bool(np.all(cross >= -1e-9))


def _any_inside_convex(poly: np.ndarray, pts: np.ndarray) -> bool:
    e = np.roll(poly, -1, axis=0) - poly
    rel = pts[:, None, :] - poly[None, :, :]
    cross = e[None, :, 0] * rel[:, :, 1] - e[None, :, 1] * rel[:, :, 0]
    return bool(np.any(np.all(cross >= 0, axis=1)))


@dataclass(frozen=True)
class TableCoords:
    """2-D coordinates on the table (the calibration's table frame) for conflict checks."""

    T_table_w: np.ndarray  # estimated table frame from the calibration, inverted

    def to_2d(self, X_w: np.ndarray) -> np.ndarray:
        X = np.asarray(X_w, dtype=float).reshape(-1, 3)
        return (X @ self.T_table_w[:3, :3].T + self.T_table_w[:3, 3])[:, :2]

    def dir_2d(self, v_w: np.ndarray) -> np.ndarray:
        return (self.T_table_w[:3, :3] @ np.asarray(v_w, dtype=float))[:2]


def lift(spec: PatternSpec) -> np.ndarray:
    """F_π segments to Kinect-frame 3-D points on the table (seed Sec. 3.4, M_ci)."""
    s = spec.segments_pi
    return (
        spec.p_pi_w[None, None, :]
        + s[..., 0:1] * spec.w_w[None, None, :]
        + s[..., 1:2] * spec.w_prime_w[None, None, :]
    )


def _rotate(spec: PatternSpec, deg: float) -> PatternSpec:
    """The pattern turned about p_π by ``deg`` in the table plane (w toward w′)."""
    t = np.radians(deg)
    w = np.cos(t) * spec.w_w + np.sin(t) * spec.w_prime_w
    wp = -np.sin(t) * spec.w_w + np.cos(t) * spec.w_prime_w
    return replace(spec, w_w=w, w_prime_w=wp)


def _move(spec: PatternSpec, da_m: float) -> PatternSpec:
    s = spec.segments_pi.copy()
    s[..., 0] += da_m
    return replace(spec, segments_pi=s)


def _shrink(spec: PatternSpec, k: float) -> PatternSpec:
    """Scale the pattern about its end nearest the object, keeping that end in place."""
    s = spec.segments_pi.copy()
    a_near = s[..., 0].min()
    s[..., 0] = a_near + k * (s[..., 0] - a_near)
    s[..., 1] *= k
    return replace(spec, segments_pi=s, stroke_m=max(0.003, spec.stroke_m * k))


def _reach_along(footprint_2d: np.ndarray, p_2d: np.ndarray, w_2d: np.ndarray) -> float:
    if len(footprint_2d) == 0:
        return 0.0
    return float(np.max((footprint_2d - p_2d) @ w_2d))


@dataclass
class DesignLimits:
    """Where patterns may go (table plane, the calibration's table frame, metres)."""

    allowed_2d: np.ndarray  # convex CCW polygon: the visible table inside the projector frustum
    # every depth point standing above the table (objects seen or not detected), 2-D
    occupied_2d: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def design(
    objects: list, plane: TableCoords, limits: DesignLimits, force_kind: str | None = None,
    head_deg: float = ARROW_HEAD_DEG, params: DesignParams = DEFAULT_DESIGN,
) -> list[PatternSpec]:  # fmt: skip
    """Patterns for detected objects (an arrow for one, numbers for several), resolved.

    ``objects``: :class:`camproj.perception.detect.DetectedObject` (their ``number``,
    ``p_pi_w``, ``w_w``, ``w_prime_w``, ``extent_m`` and ``footprint_w`` are used).
    """
    kind = force_kind or ("arrow" if len(objects) == 1 else "number")
    feet = {
        o.number: obstacle(
            plane.to_2d(o.footprint_w), plane.to_2d(o.p_pi_w)[0], plane.dir_2d(o.w_w), params
        )
        for o in objects
    }
    placed: list[tuple[int, np.ndarray]] = []
    out = []
    for o in sorted(objects, key=lambda o: o.number):
        nominal = nominal_pattern(o, kind, plane, head_deg, params)
        spec = _resolve(nominal, plane, limits, feet, placed, params)
        if spec.shown:
            placed.append((o.number, pattern_hull(spec, plane)))
        out.append(spec)
    return out


def obstacle(
    footprint_2d: np.ndarray, p_2d: np.ndarray, w_2d: np.ndarray,
    params: DesignParams = DEFAULT_DESIGN,
) -> np.ndarray:  # fmt: skip
    """An object's keep-out polygon: its seen footprint swept ``hidden_depth_m`` away from
    the camera (−w: the side the depth map cannot see) and widened by
    ``footprint_margin_m``."""
    if len(footprint_2d) < 3:
        return footprint_2d
    w = w_2d / max(np.linalg.norm(w_2d), 1e-12)
    swept = np.concatenate([footprint_2d, footprint_2d - params.hidden_depth_m * w])
    return widened_hull(swept, params.footprint_margin_m)


def keep_out(
    o: DetectedObject, plane: TableCoords, params: DesignParams = DEFAULT_DESIGN
) -> np.ndarray:
    """The keep-out polygon of a detected object, table 2-D (see :func:`obstacle`)."""
    fp, p = plane.to_2d(o.footprint_w), plane.to_2d(o.p_pi_w)[0]
    return obstacle(fp, p, plane.dir_2d(o.w_w), params)


def nominal_pattern(
    o: DetectedObject, kind: str, plane: TableCoords, head_deg: float = ARROW_HEAD_DEG,
    params: DesignParams = DEFAULT_DESIGN,
) -> PatternSpec:  # fmt: skip
    """The seed's pattern for one object, before any conflict resolution."""
    p2 = plane.to_2d(o.p_pi_w)[0]
    w2 = plane.dir_2d(o.w_w)
    w2 = w2 / max(np.linalg.norm(w2), 1e-12)
    # the pattern starts just beyond the object's keep-out polygon along w
    clearance = params.clearance_m
    reach = _reach_along(keep_out(o, plane, params), p2, w2) - clearance + 0.005
    size = float(max(o.extent_m[0], o.extent_m[1]))
    if kind == "arrow":
        L = float(np.clip(o.extent_m[0], 0.04, 0.15))
        d = max(L / 2, reach + clearance)
        segs = arrow_segments(L, d, head_deg)
        stroke = 0.006
    else:
        h = float(np.clip(0.5 * size, 0.03, 0.06))
        stroke = float(np.clip(h / 8, 0.004, 0.008))
        d = reach + clearance + h / 2 + stroke / 2
        segs = number_segments(o.number, h, d)
    return PatternSpec(o.number, kind, segs, stroke, o.p_pi_w, o.w_w, o.w_prime_w)


def pattern_hull(spec: PatternSpec, plane: TableCoords) -> np.ndarray:
    return widened_hull(plane.to_2d(lift(spec).reshape(-1, 3)), spec.stroke_m / 2)


def _conflict(
    spec: PatternSpec, plane: TableCoords, limits: DesignLimits, feet: dict, placed: list,
    params: DesignParams,
) -> str | None:  # fmt: skip
    hull = pattern_hull(spec, plane)
    if not _inside_convex(limits.allowed_2d, hull):
        return "off the table or outside the projector"
    for num, fp in feet.items():
        if len(fp) >= 3 and convex_polygons_overlap(hull, fp, tol_m=0.0):
            return f"object {num}" if num != spec.number else "its own object"
    if len(limits.occupied_2d):
        near = widened_hull(hull, params.footprint_margin_m)
        lo, hi = near.min(axis=0), near.max(axis=0)
        pts = limits.occupied_2d
        box = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
        if len(box) and _any_inside_convex(near, box):
            return "an object the depth map sees there"
    gapped = widened_hull(hull, params.pattern_gap_m)
    for num, other in placed:
        if convex_polygons_overlap(gapped, other, tol_m=0.0):
            return f"number {num}" if spec.kind == "number" else f"pattern {num}"
    return None


def _resolve(
    nominal: PatternSpec, plane: TableCoords, limits: DesignLimits, feet: dict, placed: list,
    params: DesignParams,
) -> PatternSpec:  # fmt: skip
    """The nominal pattern, or the first candidate that clears every conflict: moved along
    w, then rotated (toward free space) and moved, then shrunk, rotated and moved."""

    def clear(cand: PatternSpec) -> bool:
        return _conflict(cand, plane, limits, feet, placed, params) is None

    why = _conflict(nominal, plane, limits, feet, placed, params)
    if why is None:
        return finalise(nominal)
    further, angles = params.move_further_m, params.rotate_deg
    for da in further + params.move_nearer_m:
        cand = _move(nominal, da)
        if clear(cand):
            verb = "moved" if da > 0 else "moved nearer"
            return finalise(
                replace(cand, adjustment=f"{verb} {abs(da):.2f} m along w to clear {why}")
            )
    for deg in _toward_free_space(angles, nominal, plane, feet, placed):
        for da in (0.0,) + further:
            cand = _move(_rotate(nominal, deg), da)
            if clear(cand):
                extra = f", moved {da:.2f} m" if da else ""
                return finalise(
                    replace(cand, adjustment=f"rotated {deg:+d} deg{extra} to clear {why}")
                )
    for k in params.shrink:
        small = _shrink(nominal, k)
        for deg in (0,) + _toward_free_space(angles, nominal, plane, feet, placed):
            for da in (0.0,) + further:
                cand = _move(_rotate(small, deg), da)
                if clear(cand):
                    how = f"shrunk to {int(100 * k)} %, rotated {deg:+d} deg, moved {da:.2f} m"
                    return finalise(replace(cand, adjustment=f"{how} to clear {why}"))
    return finalise(replace(nominal, shown=False, adjustment=f"not shown: no place clears {why}"))


def _toward_free_space(
    angles: tuple, spec: PatternSpec, plane: TableCoords, feet: dict, placed: list
) -> tuple:
    """Rotation angles ordered so that turning away from the nearest obstacle comes first."""
    p2 = plane.to_2d(spec.p_pi_w)[0]
    wp2 = plane.dir_2d(spec.w_prime_w)
    obstacles = [fp for n, fp in feet.items() if n != spec.number and len(fp)] + [
        h for _, h in placed
    ]
    if not obstacles:
        return tuple(angles)
    centres = np.array([o.mean(axis=0) for o in obstacles])
    nearest = centres[np.argmin(np.linalg.norm(centres - p2, axis=1))]
    side = np.sign(float((nearest - p2) @ wp2)) or 1.0
    # positive angles turn w toward w'; turn away from the side the obstacle is on
    return tuple(sorted(angles, key=lambda a: (abs(a), a * side > 0)))


def finalise(spec: PatternSpec) -> PatternSpec:
    return replace(spec, segments_w=lift(spec))
