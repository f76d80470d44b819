"""The detection criterion of seed Sec. 5.2, made exact.

The seed counts a detection as successful "if the generated pattern is aligned with the
center of the object and orientated along the side close to the direction of the
multi-view system". Here, over ``detections.json`` and ``truth.json`` (table frame):

- a detection *matches* a true object when its reference point p_π lies inside the
  object's footprint, or within 3 cm of the footprint's centre, in the table plane;
- a true object is *detected* when exactly one detection matches it and, where the
  footprint's long side exceeds its short side by 30 % or more, that detection's w is
  within 25° of the outward normal of the footprint side facing the camera: the side
  whose outward normal points most nearly at the camera's position projected on the
  table; where two sides are within 15° of each other in that, either side counts. For
  near-symmetric footprints (upright cylinders, spheres, square boxes) any w pointing
  into the camera's half-plane counts;
- a detection matching no object is a false positive and counts against the scene.

The footprint's sides are those of the object's bounding rectangle (``box_table`` of
``truth.json``: its own box for primitives, the box of its rolled collision geometry
for a mesh), or, without one, the footprint's minimum-area rectangle; circles and
rounded footprints so get four sides like boxes.

:func:`score_scene_strict` is the stricter criterion of issue #14, the seed's words taken
literally ("if no pattern is projected ... the detection fails"; "aligned with the
center of the object and orientated along the side close to the direction of the
multi-view system"):

- only detections whose pattern was shown count (``pattern_shown`` of
  ``detections.json``; a detection without that field counts as not shown). A shown
  detection whose p_π is inside an object's footprint or within 3 cm of its centre (the
  lenient match above) is a *candidate* for that object; two or more candidates: a split;
  a shown detection that is no object's candidate: a false positive;
- the single candidate's p_π must lie within 2 cm (:data:`STRICT_CENTRE_RADIUS_M`) of the
  footprint's centre (the area centroid of its convex hull) or inside the footprint shrunk
  by half about that centre (:data:`STRICT_SHRINK`);
- facing, by the true shape: a **round** object — a sphere, an upright cylinder or
  capsule (``shape`` and ``lying`` of ``truth.json``), or any footprint whose hull's
  narrowest width is at least :data:`ROUND_WIDTH_RATIO` (0.9) of its widest (a square is
  0.71, a 32-gon circle 0.995) — needs w within 30° (:data:`ROUND_FACING_TOL_DEG`) of the
  direction from the footprint's centre to the camera; every other object, elongated or
  square, needs w within 25° of the outward normal of a camera-facing side of its
  bounding rectangle, either side where two face the camera within 15° of each other.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from camproj.rig.truth import Truth

CENTRE_RADIUS_M = 0.03
ELONGATION = 1.3
FACING_TOL_DEG = 25.0
SIDE_TIE_DEG = 15.0
# the strict criterion (score_scene_strict)
STRICT_CENTRE_RADIUS_M = 0.02
STRICT_SHRINK = 0.5
ROUND_FACING_TOL_DEG = 30.0
ROUND_WIDTH_RATIO = 0.9


@dataclass
class ObjectScore:
    index: int
    detected: bool
    matches: int  # detections whose p_π matched this object
    number: int | None  # the matching detection's number when exactly one
    position_error_m: float | None  # p_π to the footprint centre
    facing_error_deg: float | None  # w to the accepted side normal (None: symmetric)
    elongated: bool
    reason: str | None  # why not detected


@dataclass
class SceneScore:
    objects: list[ObjectScore]
    false_positives: list[int]  # numbers of detections matching no object

    @property
    def detected(self) -> int:
        return sum(o.detected for o in self.objects)

    @property
    def success(self) -> bool:
        return self.detected == len(self.objects) and not self.false_positives

    def to_dict(self) -> dict:
        return {
            "objects": [asdict(o) for o in self.objects],
            "false_positives": self.false_positives,
            "detected": self.detected,
            "success": self.success,
        }


def _inside(poly: np.ndarray, p: np.ndarray) -> bool:
    return (
        cv2.pointPolygonTest(
            poly.astype(np.float32).reshape(-1, 1, 2), (float(p[0]), float(p[1])), False
        )
        >= 0
    )


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-12))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def side_normals(footprint: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Centre, outward unit normals (4, 2) and long/short side lengths of the footprint's
    minimum-area bounding rectangle."""
    (cx, cy), (w, h), angle = cv2.minAreaRect(footprint.astype(np.float32))
    a = np.radians(angle)
    ex = np.array([np.cos(a), np.sin(a)])
    ey = np.array([-np.sin(a), np.cos(a)])
    normals = np.array([ex, -ex, ey, -ey])
    return np.array([cx, cy]), normals, max(w, h), min(w, h)


def accepted_normals(footprint: np.ndarray, camera_xy: np.ndarray) -> tuple[np.ndarray, bool]:
    """The outward normals w may follow, and whether the footprint counts as elongated."""
    centre, normals, long_m, short_m = side_normals(footprint)
    to_cam = camera_xy - centre
    elongated = long_m >= ELONGATION * max(short_m, 1e-9)
    angles = np.array([_angle_deg(n, to_cam) for n in normals])
    best = angles.min()
    return normals[angles <= best + SIDE_TIE_DEG], elongated


def _table_detections(detections: dict, shown_only: bool = False) -> list[tuple]:
    """(number, reference point, facing) of each detection, table-frame 2-D; with
    ``shown_only`` only those whose pattern was shown."""
    return [
        (
            d["number"],
            np.asarray(d["reference_point_table"][:2], dtype=float),
            np.asarray(d["facing_table"][:2], dtype=float),
        )
        for d in detections.get("objects", [])
        if not shown_only or d.get("pattern_shown", False)
    ]


def _score_objects(dets: list[tuple], truth: dict, judge: object, elongated: object) -> SceneScore:
    """The hit / split / miss tally both criteria share.

    Parameters
    ----------
    dets : list of (number, p_π, w)
        The detections that count, table frame 2-D (:func:`_table_detections`).
    truth : dict
        ``truth.json``.
    judge : callable
        ``judge(obj, footprint, p, w, camera_xy) -> (position_error_m, facing_error_deg,
        reason)`` for an object's single candidate; ``reason`` None means detected.
    elongated : callable
        ``elongated(obj, footprint, camera_xy) -> bool``, the score's ``elongated`` field.

    Returns
    -------
    SceneScore
        Per object: missed (no candidate), split (two or more) or the judge's verdict; the
        detections that are no object's candidate are the false positives.

    References
    ----------
    Seed 000, Sec. 5.2 (a detection succeeds when its pattern is aligned with the object's
    centre and oriented along the side close to the camera); issue #14's strict reading.
    A candidate: p_π inside the footprint or within :data:`CENTRE_RADIUS_M` of the centre
    of its minimum-area rectangle.
    """
    cam = np.asarray(truth["camera_position_table"][:2], dtype=float)
    matched_any: set[int] = set()
    scores = []
    for obj in truth["objects"]:
        fp = np.asarray(obj["footprint_table"], dtype=float)
        centre = fp.mean(axis=0) if len(fp) < 3 else side_normals(fp)[0]
        hits = [
            (num, p, w)
            for num, p, w in dets
            if _inside(fp, p) or np.linalg.norm(p - centre) <= CENTRE_RADIUS_M
        ]
        matched_any.update(num for num, _, _ in hits)
        score = ObjectScore(
            obj["index"], False, len(hits), None, None, None, elongated(obj, fp, cam), None
        )
        if not hits:
            score.reason = "missed"
        elif len(hits) > 1:
            score.reason = f"split into {len(hits)} detections"
        else:
            num, p, w = hits[0]
            score.number = num
            score.position_error_m, score.facing_error_deg, score.reason = judge(obj, fp, p, w, cam)
            score.detected = score.reason is None
        scores.append(score)
    fps = [num for num, _, _ in dets if num not in matched_any]
    return SceneScore(scores, fps)


def _box(obj: dict, fp: np.ndarray) -> np.ndarray:
    return np.asarray(obj.get("box_table", fp), dtype=float)


def _lenient_judge(obj: dict, fp: np.ndarray, p: np.ndarray, w: np.ndarray, cam: np.ndarray):
    centre = fp.mean(axis=0) if len(fp) < 3 else side_normals(fp)[0]
    pos = float(np.linalg.norm(p - centre))
    normals, elongated = accepted_normals(_box(obj, fp), cam)
    if elongated:
        err = min(_angle_deg(w, n) for n in normals)
        return pos, err, None if err <= FACING_TOL_DEG else f"facing off by {err:.0f} deg"
    ok = float(np.dot(w, cam - centre)) > 0
    return pos, None, None if ok else "facing away from the camera"


def score_scene(detections: dict, truth: dict) -> SceneScore:
    """Score one scene's ``detections.json`` against its ``truth.json`` (both as dicts)."""
    return _score_objects(
        _table_detections(detections),
        truth,
        _lenient_judge,
        lambda obj, fp, cam: accepted_normals(_box(obj, fp), cam)[1],
    )


def polygon_centroid(poly: np.ndarray) -> np.ndarray:
    """Area centroid of the convex hull of the (N, 2) points ``poly`` (metres)."""
    hull = cv2.convexHull(np.asarray(poly, np.float32).reshape(-1, 1, 2)).reshape(-1, 2)
    h = hull.astype(np.float64)
    if len(h) < 3:
        return np.asarray(poly, float).mean(axis=0)
    x, y = h[:, 0], h[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = cr.sum() / 2
    if abs(a) < 1e-12:
        return h.mean(axis=0)
    return np.array([((x + xn) * cr).sum(), ((y + yn) * cr).sum()]) / (6 * a)


def width_ratio(poly: np.ndarray, step_deg: float = 1.0) -> float:
    """The footprint's narrowest width over its widest, over directions ``step_deg``
    apart (1 for a circle, 0.71 for a square)."""
    P = np.asarray(poly, float)
    th = np.radians(np.arange(0.0, 180.0, step_deg))
    widths = np.ptp(P @ np.stack([np.cos(th), np.sin(th)]), axis=0)
    return float(widths.min() / max(widths.max(), 1e-12))


def is_round(obj: dict) -> bool:
    """A round object for the strict facing bound (module docstring)."""
    shape = obj.get("shape")
    if shape == "sphere" or (shape in ("cylinder", "capsule") and not obj.get("lying")):
        return True
    return width_ratio(np.asarray(obj["footprint_table"], float)) >= ROUND_WIDTH_RATIO


def _strict_judge(obj: dict, fp: np.ndarray, p: np.ndarray, w: np.ndarray, cam: np.ndarray):
    centre = polygon_centroid(fp)
    err_m = float(np.linalg.norm(p - centre))
    core = centre + STRICT_SHRINK * (fp - centre)
    if err_m > STRICT_CENTRE_RADIUS_M and not _inside(core, p):
        return err_m, None, f"off centre by {100 * err_m:.1f} cm"
    if is_round(obj):
        err, tol = _angle_deg(w, cam - centre), ROUND_FACING_TOL_DEG
    else:
        normals, _ = accepted_normals(_box(obj, fp), cam)
        err, tol = min(_angle_deg(w, n) for n in normals), FACING_TOL_DEG
    return err_m, err, None if err <= tol else f"facing off by {err:.0f} deg"


def score_scene_strict(detections: dict, truth: dict) -> SceneScore:
    """Score one scene by the stricter criterion (module docstring); same output as
    :func:`score_scene` (``elongated`` there means "not round")."""
    return _score_objects(
        _table_detections(detections, shown_only=True),
        truth,
        _strict_judge,
        lambda obj, fp, cam: not is_round(obj),
    )


def truth_dict(truth: Truth) -> dict:
    """``truth.json``: per object its scene index, settled pose, table footprint (the
    convex hull of its shape seen from above) and bounding rectangle (whose sides the
    facing criterion uses), and the Kinect's optical centre, all in the table frame
    (for evaluators)."""
    objects = []
    for o in truth.objects():
        objects.append(
            {
                "index": o["index"],
                "name": o["name"],
                "position_table": [round(v, 5) for v in o["position_table"]],
                "yaw_deg": round(o["yaw_deg"], 3),
                "lying": o["lying"],
                "shape": o.get("shape"),
                "footprint_table": [[round(x, 5), round(y, 5)] for x, y in o["footprint_table"]],
                "box_table": [[round(x, 5), round(y, 5)] for x, y in o["box_table"]],
            }
        )
    cam = truth.T_table_w()[:3, 3]
    return {"camera_position_table": [round(float(v), 5) for v in cam], "objects": objects}
