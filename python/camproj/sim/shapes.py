"""The geometry of a scene's objects: footprints on the table, heights, spawn poses,
and the extents of URDF meshes (from a private PyBullet client)."""

from __future__ import annotations

import functools
import math
import os

import numpy as np

from camproj.frames import quat_from_R, rot_x, rot_y, rot_z
from camproj.sim.spec import ObjectSpec

CIRCLE_SEGMENTS = 32


def pybullet_data_path() -> str:
    """The folder of the ``pybullet_data`` package, where ``urdf`` paths are looked up."""
    import pybullet_data

    return pybullet_data.getDataPath()


def resolve_urdf(urdf: str) -> str:
    """The absolute path of a URDF given relative to ``pybullet_data``."""
    return os.path.join(pybullet_data_path(), urdf)


# --------------------------------------------------------------------------------------
# URDF extents


_client: dict[str, int] = {}


def _pybullet_client() -> int:
    """A private DIRECT PyBullet client of this process (re-made after a fork)."""
    import pybullet

    pid = os.getpid()
    if _client.get("pid") != pid or not pybullet.isConnected(_client["id"]):
        _client["id"] = pybullet.connect(pybullet.DIRECT)
        _client["pid"] = pid
    return _client["id"]


def _link_boxes(body: int, cid: int) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """Per link (base -1 first): PyBullet's AABB (min, max) of its collision geometry."""
    import pybullet

    out = []
    for link in range(-1, pybullet.getNumJoints(body, physicsClientId=cid)):
        lo, hi = pybullet.getAABB(body, link, physicsClientId=cid)
        out.append((link, np.array(lo), np.array(hi)))
    return out


def _link_vertices(body: int, link: int, cid: int) -> np.ndarray | None:
    """World coordinates (N, 3) of a link's collision mesh vertices, or None where the
    link's collision geometry is not one single mesh (primitives, several shapes)."""
    import pybullet

    shapes = pybullet.getCollisionShapeData(body, link, physicsClientId=cid)
    if len(shapes) != 1 or shapes[0][2] != pybullet.GEOM_MESH:
        return None
    n, verts = pybullet.getMeshData(body, link, physicsClientId=cid)
    if n == 0:
        return None
    if link == -1:
        pos, orn = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)
    else:  # the mesh data is in the link's inertial frame, as the base's is
        state = pybullet.getLinkState(
            body, link, computeForwardKinematics=True, physicsClientId=cid
        )
        pos, orn = state[0], state[1]
    R = np.array(pybullet.getMatrixFromQuaternion(orn)).reshape(3, 3)
    return np.asarray(verts, dtype=float) @ R.T + np.asarray(pos)


@functools.cache
def _urdf_aabb_cached(
    urdf: str, scale: float, roll_deg: float
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    import pybullet

    cid = _pybullet_client()

    def load(orn: tuple[float, ...]) -> int:
        return pybullet.loadURDF(
            resolve_urdf(urdf),
            baseOrientation=orn,
            useFixedBase=True,
            globalScaling=scale,
            physicsClientId=cid,
        )

    # PyBullet pads a mesh's box by its collision margin; measure that pad per link at
    # the identity pose, where PyBullet's box is tight.
    margin: dict[int, float] = {}
    if roll_deg != 0.0:
        body = load((0.0, 0.0, 0.0, 1.0))
        try:
            for link, lo, hi in _link_boxes(body, cid):
                v = _link_vertices(body, link, cid)
                if v is not None:
                    pad = np.concatenate([v.min(axis=0) - lo, hi - v.max(axis=0)])
                    margin[link] = max(0.0, float(pad.max()))
        finally:
            pybullet.removeBody(body, physicsClientId=cid)
    body = load(quat_from_R(rot_x(math.radians(roll_deg))))
    try:
        boxes = []
        for link, lo, hi in _link_boxes(body, cid):
            # a turned mesh's box from PyBullet bounds its turned local box, loose at
            # rolls off multiples of 90 degrees: tighten it with the turned vertices
            v = _link_vertices(body, link, cid) if link in margin else None
            if v is not None:
                lo = np.maximum(lo, v.min(axis=0) - margin[link])
                hi = np.minimum(hi, v.max(axis=0) + margin[link])
            boxes.append((lo, hi))
    finally:
        pybullet.removeBody(body, physicsClientId=cid)
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    return tuple(float(v) for v in lo), tuple(float(v) for v in hi)


@functools.cache
def _urdf_outline_cached(
    urdf: str, scale: float, roll_deg: float
) -> tuple[tuple[float, float], ...]:
    import cv2
    import pybullet

    cid = _pybullet_client()
    body = pybullet.loadURDF(
        resolve_urdf(urdf),
        baseOrientation=quat_from_R(rot_x(math.radians(roll_deg))),
        useFixedBase=True,
        globalScaling=scale,
        physicsClientId=cid,
    )
    try:
        pts = []
        for link, lo, hi in _link_boxes(body, cid):
            v = _link_vertices(body, link, cid)
            if v is None:  # not a single mesh: its box's corners
                v = np.array([[x, y, 0.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])
            pts.append(v[:, :2])
        hull = cv2.convexHull(np.concatenate(pts).astype(np.float32)).reshape(-1, 2)
    finally:
        pybullet.removeBody(body, physicsClientId=cid)
    return tuple((float(x), float(y)) for x, y in hull)


def urdf_outline(urdf: str, scale: float = 1.0, roll_deg: float = 0.0) -> np.ndarray:
    """Counter-clockwise convex hull (N, 2), metres, of a URDF's collision vertices seen
    from above, its base frame at the origin rolled by ``roll_deg`` about x (no yaw):
    tighter than its box for shapes such as the teddy or the mug's handle. Cached."""
    return np.array(_urdf_outline_cached(urdf, float(scale), float(roll_deg)))


def urdf_aabb(
    urdf: str, scale: float = 1.0, roll_deg: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box (min, max), metres, of a ``pybullet_data`` URDF's collision
    geometry (base and links), scaled by ``scale``, with its base frame at the origin
    turned by ``roll_deg`` degrees about x (no yaw). Cached per (urdf, scale, roll).

    It is PyBullet's ``getAABB`` (which pads by the collision margin, a few mm), except
    that when rolled a mesh link's box is cut down to its turned collision vertices with
    the same pad: PyBullet's own is loose at rolls off multiples of 90 degrees.
    """
    lo, hi = _urdf_aabb_cached(urdf, float(scale), float(roll_deg))
    return np.array(lo), np.array(hi)


# --------------------------------------------------------------------------------------
# geometry


def _circle(r_m: float, n: int = CIRCLE_SEGMENTS) -> np.ndarray:
    a = 2.0 * np.pi * np.arange(n) / n
    return r_m * np.column_stack([np.cos(a), np.sin(a)])


def _rectangle(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)


def _stadium(length_m: float, r_m: float, n_half: int = CIRCLE_SEGMENTS // 2) -> np.ndarray:
    """A capsule's outline: segment of ``length_m`` along x with round ends of ``r_m``."""
    a = np.linspace(-np.pi / 2, np.pi / 2, n_half + 1)
    right = np.column_stack([length_m / 2 + r_m * np.cos(a), r_m * np.sin(a)])
    left = np.column_stack([-length_m / 2 - r_m * np.cos(a), -r_m * np.sin(a)])
    return np.vstack([right, left])


def box_local(obj: ObjectSpec) -> np.ndarray:
    """The object's bounding rectangle (4, 2) in its own frame (before yaw and xy): the
    footprint's for primitives, the x-y rectangle of the (rolled) AABB for a URDF. Its
    sides are the "sides" of the evaluator's facing criterion."""
    if obj.shape == "urdf":
        lo, hi = urdf_aabb(obj.urdf, obj.scale, obj.roll_deg)
        return _rectangle(lo[0], hi[0], lo[1], hi[1])
    f = footprint_local(obj)
    lo, hi = f.min(axis=0), f.max(axis=0)
    return _rectangle(lo[0], hi[0], lo[1], hi[1])


def footprint_local(obj: ObjectSpec) -> np.ndarray:
    """The footprint (N, 2) in the object's own frame (before yaw and xy), metres."""
    if obj.shape == "box":
        sx, sy = obj.size[0] / 2, obj.size[1] / 2
        return _rectangle(-sx, sx, -sy, sy)
    if obj.shape == "sphere":
        return _circle(obj.radius)
    if obj.shape in ("cylinder", "capsule"):
        if not obj.lying:
            return _circle(obj.radius)
        if obj.shape == "cylinder":
            h, r = obj.height / 2, obj.radius
            return _rectangle(-h, h, -r, r)
        return _stadium(obj.height, obj.radius)
    if obj.shape == "urdf":
        return urdf_outline(obj.urdf, obj.scale, obj.roll_deg)
    raise ValueError(f"unknown shape {obj.shape!r}")


def footprint_table(obj: ObjectSpec) -> np.ndarray:
    """The object's footprint on the table: an (N, 2) counter-clockwise convex polygon,
    table frame, metres.

    Box: its rectangle; upright cylinder, capsule and sphere: a 32-gon circle; lying
    cylinder: a ``height`` x ``2 radius`` rectangle along the yaw direction; lying
    capsule: the same with round ends; URDF: the convex hull of its scaled collision
    vertices seen from above when rolled by ``roll_deg`` (:func:`urdf_outline`), turned
    by the yaw.
    """
    c, s = math.cos(math.radians(obj.yaw_deg)), math.sin(math.radians(obj.yaw_deg))
    R = np.array([[c, -s], [s, c]])
    return footprint_local(obj) @ R.T + np.asarray(obj.xy)


def box_table(obj: ObjectSpec) -> np.ndarray:
    """:func:`box_local` placed on the table like :func:`footprint_table` (CCW)."""
    c, s = math.cos(math.radians(obj.yaw_deg)), math.sin(math.radians(obj.yaw_deg))
    R = np.array([[c, -s], [s, c]])
    return box_local(obj) @ R.T + np.asarray(obj.xy)


def resting_height_m(obj: ObjectSpec) -> float:
    """Height of the object's base origin above its lowest point in its resting pose,
    metres: the spawn z that sets it on the table (z = 0)."""
    if obj.shape == "box":
        return obj.size[2] / 2
    if obj.shape == "sphere":
        return obj.radius
    if obj.shape in ("cylinder", "capsule"):
        if obj.lying:
            return obj.radius
        return obj.height / 2 + (obj.radius if obj.shape == "capsule" else 0.0)
    if obj.shape == "urdf":
        return float(-urdf_aabb(obj.urdf, obj.scale, obj.roll_deg)[0][2])
    raise ValueError(f"unknown shape {obj.shape!r}")


def object_height_m(obj: ObjectSpec) -> float:
    """Height of the object's top above the table when resting, metres."""
    if obj.shape == "box":
        return obj.size[2]
    if obj.shape == "sphere":
        return 2 * obj.radius
    if obj.shape in ("cylinder", "capsule"):
        if obj.lying:
            return 2 * obj.radius
        return obj.height + (2 * obj.radius if obj.shape == "capsule" else 0.0)
    if obj.shape == "urdf":
        lo, hi = urdf_aabb(obj.urdf, obj.scale, obj.roll_deg)
        return float(hi[2] - lo[2])
    raise ValueError(f"unknown shape {obj.shape!r}")


def spawn_rotation(obj: ObjectSpec) -> np.ndarray:
    """Rotation (3x3) of the object's base frame in the table frame:
    ``Rz(yaw) @ Rx(roll)`` (a URDF's roll about the table's x axis first, then the yaw;
    primitives have no roll), or ``Rz(yaw) @ Ry(90 deg)`` for a lying cylinder or
    capsule (whose axis, PyBullet's local z, then lies along the yaw direction)."""
    R = rot_z(math.radians(obj.yaw_deg))
    if obj.roll_deg != 0.0:
        R = R @ rot_x(math.radians(obj.roll_deg))
    if obj.lying:
        R = R @ rot_y(math.pi / 2)
    return R


def spawn_orientation_quat(obj: ObjectSpec) -> tuple[float, float, float, float]:
    """Spawn orientation as a PyBullet quaternion (x, y, z, w); see :func:`spawn_rotation`."""
    return quat_from_R(spawn_rotation(obj))
