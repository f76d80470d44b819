"""Random and systematic scenes built from the object library.

:func:`generate_scene` is a pure function of its arguments (a NumPy ``Generator`` seeded
from ``seed``): one object (``kind="single"``) or a few (``kind="multi"``) at random
poses in the rig's workspace, optionally with an occluding pair as seen from the
Kinect. :func:`single_object_scene` places one library object at the k-th of a fixed
set of spread poses, for the seed's "20 objects x 5 poses" study.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from camproj.errors import SceneError
from camproj.geometry import convex_polygons_distance, convex_polygons_penetration
from camproj.sim.library import known_name, library_names, library_object
from camproj.sim.rig_config import RigConfig
from camproj.sim.scene import ObjectSpec, Scene, validate_scene
from camproj.sim.shapes import footprint_table, object_height_m

KINDS = ("single", "multi")
SEPARATED_GAP_M = 0.03  # min gap between footprints with occlusion=False (patterns fit)
CLEAR_GAP_M = 0.005  # min gap between footprints otherwise
OCCLUSION_GAP_M = (0.002, 0.008)  # gap drawn between the occluding pair's footprints
OCCLUSION_MAX_GAP_M = 0.010
OCCLUDER_MIN_HEIGHT_M = 0.05  # a near object lower than this hides too little
PARTIAL_VISIBLE_M = 0.012  # the far object shows at least this much beside the near one
MAX_SCENE_ATTEMPTS = 200
MAX_OBJECT_DRAWS = 200


def _draw_names(rng: np.random.Generator, pool: list[str], n: int) -> list[str]:
    """``n`` names from ``pool``, without replacement while the pool lasts."""
    out: list[str] = []
    while len(out) < n:
        k = min(n - len(out), len(pool))
        out += [pool[i] for i in rng.permutation(len(pool))[:k]]
    return out


def _draw_pose(rng: np.random.Generator, cfg: RigConfig) -> tuple[tuple[float, float], float]:
    x = round(float(rng.uniform(*cfg.workspace_x_m)), 4)
    y = round(float(rng.uniform(*cfg.workspace_y_m)), 4)
    yaw = round(float(rng.uniform(-180.0, 180.0)), 1)
    return (x, y), yaw


def _in_workspace(xy: tuple[float, float], cfg: RigConfig) -> bool:
    (x0, x1), (y0, y1) = cfg.workspace_x_m, cfg.workspace_y_m
    return x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1


def _on_table(foot: np.ndarray, cfg: RigConfig) -> bool:
    hx, hy = cfg.table_size_m[0] / 2, cfg.table_size_m[1] / 2
    return bool(np.all(np.abs(foot[:, 0]) <= hx) and np.all(np.abs(foot[:, 1]) <= hy))


def _fits(obj: ObjectSpec, placed: list[ObjectSpec], gap_m: float, cfg: RigConfig) -> bool:
    foot = footprint_table(obj)
    if not (_in_workspace(obj.xy, cfg) and _on_table(foot, cfg)):
        return False
    return all(convex_polygons_distance(foot, footprint_table(o)) >= gap_m for o in placed)


def _place_random(
    rng: np.random.Generator,
    name: str,
    placed: list[ObjectSpec],
    gap_m: float,
    cfg: RigConfig,
) -> ObjectSpec | None:
    for _ in range(MAX_OBJECT_DRAWS):
        xy, yaw = _draw_pose(rng, cfg)
        obj = library_object(name, xy, yaw)
        if _fits(obj, placed, gap_m, cfg):
            return obj
    return None


def _angles_seen(foot: np.ndarray, cam_xy: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Bearings (rad) of footprint vertices seen from ``cam_xy``, relative to ``axis``."""
    v = foot - cam_xy
    return np.arctan2(axis[0] * v[:, 1] - axis[1] * v[:, 0], v @ axis)


def _segment_in_polygon(
    p0: np.ndarray, p1: np.ndarray, poly: np.ndarray
) -> tuple[float, float] | None:
    """Parameter interval [t0, t1] of the segment p0 + t (p1 - p0) inside a CCW convex
    polygon (Cyrus-Beck), or None when it misses."""
    d = p1 - p0
    t0, t1 = 0.0, 1.0
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        n = np.array([b[1] - a[1], a[0] - b[0]])  # outward normal of a CCW edge
        num = float(n @ (a - p0))
        den = float(n @ d)
        if abs(den) < 1e-15:
            if num < 0:
                return None
            continue
        t = num / den
        if den < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return None
    return t0, t1


def occludes(near: ObjectSpec, far: ObjectSpec, camera_table: tuple[float, float, float]) -> bool:
    """Whether ``near`` partly hides ``far`` from a camera at ``camera_table`` (metres).

    The sight line from the camera to the far object's centre (its xy at half its height)
    crosses the near object's footprint, and where it passes closest to the near
    object's xy it is below 80 % of the near object's height (so it meets the body, not
    just its bounding prism's corner); and the far object's footprint shows at least
    ``PARTIAL_VISIBLE_M`` beside the near one's (so it is partly, not fully, hidden).
    """
    cam = np.asarray(camera_table, dtype=float)
    target = np.array([far.xy[0], far.xy[1], object_height_m(far) / 2])
    if _segment_in_polygon(cam[:2], target[:2], footprint_table(near)) is None:
        return False
    d = target[:2] - cam[:2]
    t = float(np.clip((np.asarray(near.xy) - cam[:2]) @ d / (d @ d), 0.0, 1.0))
    if cam[2] + t * (target[2] - cam[2]) > 0.8 * object_height_m(near):
        return False
    axis = np.asarray(near.xy) - cam[:2]
    axis /= np.linalg.norm(axis)
    a = _angles_seen(footprint_table(near), cam[:2], axis)
    b = _angles_seen(footprint_table(far), cam[:2], axis)
    margin = PARTIAL_VISIBLE_M / float(np.linalg.norm(np.asarray(far.xy) - cam[:2]))
    return bool(b.min() < a.min() - margin or b.max() > a.max() + margin)


def can_occlude(name: str) -> bool:
    """Whether a library object may be the near object of an occluding pair: a primitive
    at least ``OCCLUDER_MIN_HEIGHT_M`` tall (see :func:`can_be_occluded`)."""
    obj = library_object(name, (0.0, 0.0))
    return obj.shape != "urdf" and object_height_m(obj) >= OCCLUDER_MIN_HEIGHT_M


def can_be_occluded(name: str) -> bool:
    """Whether a library object may be the far object of an occluding pair: a primitive,
    whose footprint is its true outline (a mesh's is only its bounding box, too coarse to
    tell partly from fully hidden)."""
    return library_object(name, (0.0, 0.0)).shape != "urdf"


def _place_occluding_pair(
    rng: np.random.Generator, names: tuple[str, str], cfg: RigConfig
) -> tuple[ObjectSpec, ObjectSpec] | None:
    """The near object at a random pose, the far one just behind it along the camera's
    sight line (footprint gap in ``OCCLUSION_GAP_M``), shifted sideways so that its
    centre is hidden but one side shows."""
    cam = np.asarray(cfg.kinect.position_table, dtype=float)
    if not (can_occlude(names[0]) and can_be_occluded(names[1])):
        return None
    for _ in range(MAX_OBJECT_DRAWS // 4):
        xy, yaw = _draw_pose(rng, cfg)
        near = library_object(names[0], xy, yaw)
        far0 = library_object(names[1], (0.0, 0.0), round(float(rng.uniform(-180.0, 180.0)), 1))
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        u = float(rng.uniform())
        gap = float(rng.uniform(*OCCLUSION_GAP_M))
        near_foot = footprint_table(near)
        if not (_in_workspace(near.xy, cfg) and _on_table(near_foot, cfg)):
            continue
        d = np.asarray(near.xy) - cam[:2]
        d /= np.linalg.norm(d)
        n = np.array([-d[1], d[0]])
        far_foot0 = footprint_table(far0)
        # sideways offset t of the far centre: inside the near one's width, yet far enough
        # out that the far footprint shows beyond it
        w_near = float(np.max(side * ((near_foot - np.asarray(near.xy)) @ n)))
        w_far = float(np.max(side * (far_foot0 @ n)))
        t_lo = max(0.0, w_near + 1.5 * PARTIAL_VISIBLE_M - w_far)
        t_hi = 0.7 * w_near
        if t_lo >= t_hi:
            continue
        base = np.asarray(near.xy) + side * (t_lo + u * (t_hi - t_lo)) * n

        def apart(
            s: float,
            a: np.ndarray = near_foot,
            b: np.ndarray = far_foot0 + base,
            d: np.ndarray = d,
        ) -> bool:
            return convex_polygons_penetration(a, b + s * d) < 0

        # bisect the distance along the sight line at which the footprints touch
        lo, hi = 0.0, 0.5
        if not apart(hi):
            continue
        for _ in range(16):
            mid = (lo + hi) / 2
            if apart(mid):
                hi = mid
            else:
                lo = mid
        p = base + (hi + gap) * d
        far = replace(far0, xy=(round(float(p[0]), 4), round(float(p[1]), 4)))
        g = convex_polygons_distance(near_foot, footprint_table(far))
        if not 0.0 <= g <= OCCLUSION_MAX_GAP_M:
            continue
        if _fits(far, [], 0.0, cfg) and occludes(near, far, tuple(cam)):
            return near, far
    return None


def generate_scene(
    seed: int,
    kind: str = "single",
    occlusion: bool | None = None,
    n_objects: int | None = None,
    object_names: list[str] | None = None,
) -> Scene:
    """A random scene from the library, a pure deterministic function of its arguments.

    ``kind="single"``: one object at a random pose (xy in the workspace, random yaw).
    ``kind="multi"``: ``n_objects`` objects (default 3 to 5, drawn), never
    interpenetrating; with ``occlusion=False`` every two footprints are at least
    ``SEPARATED_GAP_M`` (0.03 m) apart; with ``occlusion=True`` the first two objects
    are an occluding pair seen from the Kinect (near one first, footprints 2-8 mm
    apart, the far one partly hidden; both primitives, see :func:`occludes`,
    :func:`can_occlude`, :func:`can_be_occluded`) and the others keep 0.03 m
    from everything; with ``occlusion=None`` the objects only keep ``CLEAR_GAP_M``
    (5 mm) apart. ``object_names`` restricts the draw to those library names (without
    replacement while they last). Names: ``single-<seed>-<object>``,
    ``multi-<seed>`` (``-sep`` / ``-occ`` with occlusion False / True).
    """
    if kind not in KINDS:
        raise SceneError("kind", f"unknown scene kind {kind!r} (allowed: {', '.join(KINDS)})")
    known = library_names()
    pool = list(object_names) if object_names is not None else known
    if not pool:
        raise SceneError("object_names", "expected at least one library object name")
    for i, name in enumerate(pool):
        if not known_name(name):
            raise SceneError(
                f"object_names[{i}]",
                f"unknown library object {name!r} (known: {', '.join(known)})",
            )
    if kind == "single":
        if occlusion:
            raise SceneError("occlusion", "needs kind 'multi' (a single object hides nothing)")
        if n_objects not in (None, 1):
            raise SceneError("n_objects", f"a 'single' scene has one object, not {n_objects}")
    elif n_objects is not None and (
        isinstance(n_objects, bool) or not isinstance(n_objects, int) or n_objects < 1
    ):
        raise SceneError("n_objects", f"expected a positive integer, got {n_objects!r}")
    elif occlusion and n_objects is not None and n_objects < 2:
        raise SceneError("n_objects", "an occlusion scene needs at least 2 objects")

    if (
        kind == "multi"
        and occlusion
        and not (
            any(can_occlude(name) for name in pool) and any(can_be_occluded(name) for name in pool)
        )
    ):
        raise SceneError(
            "object_names",
            "an occlusion scene needs a primitive (not a URDF) at least "
            f"{OCCLUDER_MIN_HEIGHT_M} m tall to hide another primitive",
        )
    cfg = RigConfig()
    rng = np.random.default_rng(seed)
    for _ in range(MAX_SCENE_ATTEMPTS):
        if kind == "single":
            scene = _try_single(rng, pool, seed, cfg)
        else:
            scene = _try_multi(rng, pool, seed, occlusion, n_objects, cfg)
        if scene is None:
            continue
        try:
            return validate_scene(scene)
        except SceneError:
            continue
    raise SceneError(
        "seed",
        f"could not generate a valid {kind!r} scene for seed {seed} in "
        f"{MAX_SCENE_ATTEMPTS} attempts; try fewer objects or other object_names",
    )


def _try_single(
    rng: np.random.Generator, pool: list[str], seed: int, cfg: RigConfig
) -> Scene | None:
    name = _draw_names(rng, pool, 1)[0]
    obj = _place_random(rng, name, [], 0.0, cfg)
    if obj is None:
        return None
    return Scene(name=f"single-{seed}-{name}", seed=seed, objects=(obj,))


def _try_multi(
    rng: np.random.Generator,
    pool: list[str],
    seed: int,
    occlusion: bool | None,
    n_objects: int | None,
    cfg: RigConfig,
) -> Scene | None:
    n = n_objects if n_objects is not None else int(rng.integers(3, 6))
    names = _draw_names(rng, pool, n)
    placed: list[ObjectSpec] = []
    if occlusion:
        # the near object of the pair: the first drawn one able to
        tall = [i for i, name in enumerate(names) if can_occlude(name)]
        if not tall:
            return None
        names.insert(0, names.pop(tall[0]))
        # the far one: the next drawn primitive
        rest = [i for i, name in enumerate(names) if i > 0 and can_be_occluded(name)]
        if not rest:
            return None
        names.insert(1, names.pop(rest[0]))
        pair = _place_occluding_pair(rng, (names[0], names[1]), cfg)
        if pair is None:
            return None
        placed = list(pair)
        names = names[2:]
    gap = SEPARATED_GAP_M if occlusion is not None else CLEAR_GAP_M
    for name in names:
        obj = _place_random(rng, name, placed, gap, cfg)
        if obj is None:
            return None
        placed.append(obj)
    suffix = {None: "", False: "-sep", True: "-occ"}[occlusion]
    return Scene(name=f"multi-{seed}{suffix}", seed=seed, objects=tuple(placed))


def single_pose(
    pose_index: int, n_poses: int = 5, cfg: RigConfig | None = None
) -> tuple[tuple[float, float], float]:
    """The ``pose_index``-th of ``n_poses`` spread poses: (xy in metres, yaw in degrees).

    Pose 0 is the workspace centre; the others lie evenly on an ellipse at 60 % of the
    workspace's half-extents. Yaws step by 180/n_poses degrees from 15 degrees, so an
    object symmetric under a half turn still shows n_poses different orientations.
    """
    cfg = cfg or RigConfig()
    if not 0 <= pose_index < n_poses:
        raise SceneError("pose_index", f"expected 0 <= pose_index < {n_poses}, got {pose_index}")
    cx, cy = sum(cfg.workspace_x_m) / 2, sum(cfg.workspace_y_m) / 2
    ax = 0.6 * (cfg.workspace_x_m[1] - cfg.workspace_x_m[0]) / 2
    ay = 0.6 * (cfg.workspace_y_m[1] - cfg.workspace_y_m[0]) / 2
    if pose_index == 0:
        xy = (cx, cy)
    else:
        a = 2 * math.pi * (pose_index - 1) / max(n_poses - 1, 1) + math.pi / 4
        xy = (round(cx + ax * math.cos(a), 4), round(cy + ay * math.sin(a), 4))
    yaw = round(15.0 + pose_index * 180.0 / n_poses, 1)
    if yaw > 180.0:
        yaw -= 360.0
    return xy, yaw


def single_object_scene(name: str, pose_index: int, n_poses: int = 5, seed: int = 0) -> Scene:
    """The library object ``name`` at the ``pose_index``-th of ``n_poses`` spread poses
    (see :func:`single_pose`); deterministic. Named ``single-<name>-p<pose_index>``.

    ``seed`` > 0: the pose moved by up to ±4 cm in x and ±3 cm in y and turned to a yaw
    drawn uniformly, from a generator seeded by (seed, pose, the name's CRC-32), so that
    study seeds give disjoint scenes; named ``single-<name>-s<seed>-p<pose_index>``."""
    import zlib

    xy, yaw = single_pose(pose_index, n_poses)
    tag = f"single-{name}-p{pose_index}"
    scene_seed = pose_index
    if seed:
        rng = np.random.default_rng([seed, pose_index, zlib.crc32(name.encode())])
        xy = (round(xy[0] + float(rng.uniform(-0.04, 0.04)), 4),
              round(xy[1] + float(rng.uniform(-0.03, 0.03)), 4))  # fmt: skip
        yaw = round(float(rng.uniform(-180.0, 180.0)), 1)
        tag = f"single-{name}-s{seed}-p{pose_index}"
        scene_seed = seed * 100 + pose_index
    obj = library_object(name, xy, yaw)
    scene = Scene(name=tag, seed=scene_seed, objects=(obj,))
    return validate_scene(scene)
