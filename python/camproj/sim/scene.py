"""The scene file: a JSON list of objects on the table, its validation and its geometry.

A scene is a JSON object; positions are in the table frame (origin at the centre of the
table top, z up, y away from the camera; the PyBullet world is the table frame and the
table top is the plane z = 0), lengths in metres and angles in degrees::

    {"name": "two-things", "seed": 3,
     "objects": [
       {"shape": "box", "size": [0.12, 0.05, 0.04], "rgba": [0.8, 0.1, 0.1, 1],
        "xy": [0.05, 0.02], "yaw_deg": 30},
       {"shape": "cylinder", "radius": 0.03, "height": 0.10, "xy": [-0.1, 0.0],
        "lying": true, "yaw_deg": 80},
       {"shape": "sphere", "radius": 0.035, "xy": [0.15, -0.08]},
       {"urdf": "duck_vhacd.urdf", "scale": 1.0, "xy": [0.0, 0.1], "yaw_deg": 45,
        "roll_deg": 90}]}

Object keys: ``shape`` (``box`` with ``size`` [x, y, z]; ``cylinder`` or ``capsule``
with ``radius`` and ``height``, a capsule's ``height`` being its cylindrical part as in
PyBullet's ``GEOM_CAPSULE``; ``sphere`` with ``radius``) or ``urdf`` (a path relative to
``pybullet_data``, with an optional ``scale``); ``xy`` (required), ``yaw_deg`` (default
0), ``roll_deg`` (URDF only, default 0: a turn about the table's x axis applied before the
yaw, to stand up a mesh modelled y-up; the spawn rotation is ``Rz(yaw) @ Rx(roll)``),
``rgba`` (four numbers in [0, 1]; primitives default to a mid grey, a URDF keeps its own
colours), ``lying`` (cylinder and capsule only: laid on its side, axis along the yaw
direction) and ``name`` (a label). Top-level keys: ``name`` (required), ``seed``
(default 0), ``objects`` (default empty) and the rig overrides ``camera``,
``projector`` and ``lighting`` (see :meth:`RigConfig.with_overrides`).

A URDF object's ``xy`` is where its base link frame goes (PyBullet's ``loadURDF``
``basePosition``), not its centre of mass. Every error is a :class:`SceneError` whose
field names the culprit, e.g. ``objects[2].radius``, ``objects[1]`` (off the table) or
``objects[0]/objects[3]`` (interpenetrating).
"""

from __future__ import annotations

import copy
import functools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from camproj.errors import SceneError
from camproj.frames import quat_from_R, rot_x, rot_y, rot_z
from camproj.sim.rig_config import RigConfig

PRIMITIVE_SHAPES = ("box", "cylinder", "capsule", "sphere")
SHAPES = PRIMITIVE_SHAPES + ("urdf",)
DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)  # mid grey, for primitives without an rgba
INTERPENETRATION_TOL_M = 0.001  # footprints may overlap by this much (touching is fine)
CIRCLE_SEGMENTS = 32

TOP_KEYS = ("name", "seed", "objects", "camera", "projector", "lighting")
RIG_KEYS = ("camera", "projector", "lighting")
OBJECT_KEYS = (
    "shape",
    "urdf",
    "size",
    "radius",
    "height",
    "lying",
    "scale",
    "rgba",
    "xy",
    "yaw_deg",
    "roll_deg",
    "name",
)
# the size keys each kind of object takes
_SIZE_KEYS = {
    "box": ("size",),
    "cylinder": ("radius", "height"),
    "capsule": ("radius", "height"),
    "sphere": ("radius",),
    "urdf": ("scale",),
}


# --------------------------------------------------------------------------------------
# data


@dataclass(frozen=True)
class ObjectSpec:
    """One object of a scene, in the table frame.

    ``shape`` is one of ``box``, ``cylinder``, ``capsule``, ``sphere`` or ``urdf``;
    ``xy`` the object's base origin on the table (metres), ``yaw_deg`` its rotation about
    z (degrees). Sizes in metres: ``size`` (box, x y z), ``radius`` and ``height``
    (cylinder, capsule: height of the cylindrical part), ``radius`` (sphere). ``urdf`` is
    a path relative to ``pybullet_data``, ``scale`` its global scaling and ``roll_deg``
    its turn about the table's x axis before the yaw (degrees; URDF only). ``rgba`` is
    None only for a URDF that keeps its own colours (primitives default to
    :data:`DEFAULT_RGBA`). ``lying`` lays a cylinder or capsule on its side.

    Build one from a dict with :func:`parse_object` to have it checked; the constructor
    only normalises types (lists to tuples, ints to floats).
    """

    shape: str
    xy: tuple[float, float]
    yaw_deg: float = 0.0
    size: tuple[float, float, float] | None = None
    radius: float | None = None
    height: float | None = None
    lying: bool = False
    rgba: tuple[float, float, float, float] | None = None
    urdf: str | None = None
    scale: float = 1.0
    name: str | None = None
    roll_deg: float = 0.0

    def __post_init__(self) -> None:
        def put(key: str, value: object) -> None:
            object.__setattr__(self, key, value)

        put("xy", tuple(float(v) for v in self.xy))
        put("yaw_deg", float(self.yaw_deg))
        if self.size is not None:
            put("size", tuple(float(v) for v in self.size))
        if self.radius is not None:
            put("radius", float(self.radius))
        if self.height is not None:
            put("height", float(self.height))
        put("lying", bool(self.lying))
        put("scale", float(self.scale))
        put("roll_deg", float(self.roll_deg))
        if self.rgba is None and self.shape != "urdf":
            put("rgba", DEFAULT_RGBA)
        elif self.rgba is not None:
            put("rgba", tuple(float(v) for v in self.rgba))

    @property
    def label(self) -> str:
        """A short human-readable description, e.g. ``'mug'`` or ``'a box'``."""
        if self.name:
            return f"'{self.name}'"
        return f"'{self.urdf}'" if self.shape == "urdf" else f"a {self.shape}"


@dataclass(frozen=True)
class Scene:
    """A parsed scene: ``name``, ``seed`` (for the simulation's random draws), the
    ``objects`` and ``rig``, the raw ``camera``/``projector``/``lighting`` overrides."""

    name: str
    seed: int = 0
    objects: tuple[ObjectSpec, ...] = ()
    rig: dict = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "objects", tuple(self.objects))
        object.__setattr__(self, "rig", copy.deepcopy(dict(self.rig)))

    def rig_config(self, source: str | None = None) -> RigConfig:
        """The default :class:`RigConfig` with this scene's overrides applied."""
        return RigConfig().with_overrides(self.rig, source)


# --------------------------------------------------------------------------------------
# parsing


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _numbers(v: object, n: int) -> bool:
    return isinstance(v, (list, tuple)) and len(v) == n and all(_is_number(x) for x in v)


def _positive(d: dict, key: str, where: str, what: str, source: str | None) -> float:
    v = d[key]
    if not _is_number(v):
        raise SceneError(f"{where}.{key}", f"expected a number ({what}), got {v!r}", source)
    if v <= 0:
        raise SceneError(f"{where}.{key}", f"must be positive ({what}), got {v!r}", source)
    return float(v)


def pybullet_data_path() -> str:
    """The folder of the ``pybullet_data`` package, where ``urdf`` paths are looked up."""
    import pybullet_data

    return pybullet_data.getDataPath()


def resolve_urdf(urdf: str) -> str:
    """The absolute path of a URDF given relative to ``pybullet_data``."""
    return os.path.join(pybullet_data_path(), urdf)


def parse_object(
    data: object, where: str = "object", source: str | None = None, check_urdf: bool = True
) -> ObjectSpec:
    """Check one object dict of a scene file and build its :class:`ObjectSpec`.

    ``where`` is the field path used in error messages (e.g. ``objects[2]``); with
    ``check_urdf`` a URDF must exist in ``pybullet_data`` and load in PyBullet.
    """
    if not isinstance(data, dict):
        raise SceneError(where, f"expected an object (a JSON {{...}}), got {data!r}", source)
    for key in data:
        if key not in OBJECT_KEYS:
            allowed = ", ".join(OBJECT_KEYS)
            raise SceneError(f"{where}.{key}", f"unknown key (allowed: {allowed})", source)
    if "shape" in data and "urdf" in data:
        raise SceneError(where, "give either 'shape' or 'urdf', not both", source)
    if "shape" in data:
        shape = data["shape"]
        if shape not in PRIMITIVE_SHAPES:
            raise SceneError(
                f"{where}.shape",
                f"unknown shape {shape!r} (allowed: {', '.join(PRIMITIVE_SHAPES)}; "
                "or give 'urdf' instead)",
                source,
            )
    elif "urdf" in data:
        shape = "urdf"
    else:
        raise SceneError(
            where, f"needs a 'shape' ({', '.join(PRIMITIVE_SHAPES)}) or a 'urdf'", source
        )

    # size keys: those of this shape are required (scale optional), the others refused
    for key in ("size", "radius", "height", "scale"):
        if key in data and key not in _SIZE_KEYS[shape]:
            takes = " and ".join(f"'{k}'" for k in _SIZE_KEYS[shape])
            raise SceneError(f"{where}.{key}", f"not used by a {shape} (it takes {takes})", source)
    kw: dict[str, Any] = {"shape": shape}
    if shape == "box":
        if "size" not in data:
            raise SceneError(f"{where}.size", "a box needs 'size': [x, y, z] in metres", source)
        size = data["size"]
        if not _numbers(size, 3):
            raise SceneError(
                f"{where}.size", f"expected three numbers [x, y, z] in metres, got {size!r}", source
            )
        if min(size) <= 0:
            raise SceneError(f"{where}.size", f"sizes must be positive, got {size!r}", source)
        kw["size"] = size
    elif shape in ("cylinder", "capsule", "sphere"):
        for key in _SIZE_KEYS[shape]:
            if key not in data:
                raise SceneError(f"{where}.{key}", f"a {shape} needs '{key}' in metres", source)
            kw[key] = _positive(data, key, where, "metres", source)
    else:
        urdf = data["urdf"]
        if not isinstance(urdf, str) or not urdf:
            raise SceneError(f"{where}.urdf", "expected a path relative to pybullet_data", source)
        if os.path.isabs(urdf):
            raise SceneError(
                f"{where}.urdf", f"{urdf!r} must be a path relative to pybullet_data", source
            )
        if check_urdf and not os.path.isfile(resolve_urdf(urdf)):
            raise SceneError(
                f"{where}.urdf",
                f"{urdf!r} is not a file in pybullet_data ({pybullet_data_path()})",
                source,
            )
        kw["urdf"] = urdf
        if "scale" in data:
            kw["scale"] = _positive(data, "scale", where, "a scale factor", source)

    if "lying" in data:
        lying = data["lying"]
        if not isinstance(lying, bool):
            raise SceneError(f"{where}.lying", f"expected true or false, got {lying!r}", source)
        if lying and shape not in ("cylinder", "capsule"):
            raise SceneError(
                f"{where}.lying", f"only a cylinder or a capsule can lie, not a {shape}", source
            )
        kw["lying"] = lying
    if "xy" not in data:
        raise SceneError(f"{where}.xy", "required: [x, y] in metres on the table", source)
    if not _numbers(data["xy"], 2):
        raise SceneError(
            f"{where}.xy", f"expected two numbers [x, y] in metres, got {data['xy']!r}", source
        )
    kw["xy"] = data["xy"]
    if "yaw_deg" in data:
        if not _is_number(data["yaw_deg"]):
            raise SceneError(
                f"{where}.yaw_deg", f"expected a number of degrees, got {data['yaw_deg']!r}", source
            )
        kw["yaw_deg"] = data["yaw_deg"]
    if "roll_deg" in data:
        if shape != "urdf":
            raise SceneError(
                f"{where}.roll_deg",
                f"not used by a {shape} (only a 'urdf' object can be rolled)",
                source,
            )
        if not _is_number(data["roll_deg"]):
            raise SceneError(
                f"{where}.roll_deg",
                f"expected a number of degrees, got {data['roll_deg']!r}",
                source,
            )
        kw["roll_deg"] = data["roll_deg"]
    if "rgba" in data:
        rgba = data["rgba"]
        if not _numbers(rgba, 4) or not all(0 <= v <= 1 for v in rgba):
            raise SceneError(
                f"{where}.rgba",
                f"expected four numbers in [0, 1] (red, green, blue, alpha), got {rgba!r}",
                source,
            )
        kw["rgba"] = rgba
    if "name" in data:
        if not isinstance(data["name"], str):
            raise SceneError(f"{where}.name", f"expected a string, got {data['name']!r}", source)
        kw["name"] = data["name"]
    obj = ObjectSpec(**kw)
    if shape == "urdf" and check_urdf:
        try:
            urdf_aabb(obj.urdf, obj.scale, obj.roll_deg)
        except Exception as exc:  # pybullet.error: the file exists but does not load
            raise SceneError(
                f"{where}.urdf", f"PyBullet cannot load {obj.urdf!r}: {exc}", source
            ) from exc
    return obj


def parse_scene(data: dict, source: str | None = None) -> Scene:
    """Check a scene's dict (as read from JSON) and build the :class:`Scene`.

    Checks the schema, the rig overrides, that every object's footprint lies on the
    table top and that no two footprints overlap by more than
    :data:`INTERPENETRATION_TOL_M`. ``source`` (a file name) goes into error messages.
    """
    if not isinstance(data, dict):
        raise SceneError("scene", "expected a JSON object {...} at the top level", source)
    for key in data:
        if key not in TOP_KEYS:
            raise SceneError(key, f"unknown key (allowed: {', '.join(TOP_KEYS)})", source)
    if "name" not in data:
        raise SceneError("name", "required: the scene's name (a string)", source)
    name = data["name"]
    if not isinstance(name, str) or not name.strip():
        raise SceneError("name", f"expected a non-empty string, got {name!r}", source)
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise SceneError("seed", f"expected an integer, got {seed!r}", source)
    rig = {k: copy.deepcopy(data[k]) for k in RIG_KEYS if k in data}
    cfg = RigConfig().with_overrides(rig, source)
    raw_objects = data.get("objects", [])
    if not isinstance(raw_objects, list):
        raise SceneError("objects", "expected a list of objects [...]", source)
    objects = tuple(parse_object(o, f"objects[{i}]", source) for i, o in enumerate(raw_objects))
    check_layout(objects, cfg.table_size_m, source)
    return Scene(name=name, seed=seed, objects=objects, rig=rig)


def check_layout(
    objects: tuple[ObjectSpec, ...] | list[ObjectSpec],
    table_size_m: tuple[float, float],
    source: str | None = None,
) -> None:
    """Raise :class:`SceneError` if a footprint leaves the table top (``table_size_m``,
    x and y extents centred at the origin) or two footprints interpenetrate."""
    hx, hy = table_size_m[0] / 2.0, table_size_m[1] / 2.0
    feet = [footprint_table(o) for o in objects]
    for i, (obj, f) in enumerate(zip(objects, feet)):
        lo, hi = f.min(axis=0), f.max(axis=0)
        if lo[0] < -hx - 1e-9 or hi[0] > hx + 1e-9 or lo[1] < -hy - 1e-9 or hi[1] > hy + 1e-9:
            raise SceneError(
                f"objects[{i}]",
                f"{obj.label} at xy ({obj.xy[0]:.3f}, {obj.xy[1]:.3f}) m is off the table: "
                f"its footprint spans x [{lo[0]:.3f}, {hi[0]:.3f}] m, y [{lo[1]:.3f}, "
                f"{hi[1]:.3f}] m but the table top is x [{-hx:.3f}, {hx:.3f}] m, "
                f"y [{-hy:.3f}, {hy:.3f}] m",
                source,
            )
    for i in range(len(objects)):
        for j in range(i + 1, len(objects)):
            depth = convex_polygons_penetration(feet[i], feet[j])
            if depth > INTERPENETRATION_TOL_M:
                raise SceneError(
                    f"objects[{i}]/objects[{j}]",
                    f"{objects[i].label} and {objects[j].label} interpenetrate: their table "
                    f"footprints overlap by {depth * 1000:.1f} mm (at most "
                    f"{INTERPENETRATION_TOL_M * 1000:.0f} mm allowed); move them apart",
                    source,
                )


def validate_scene(scene: Scene, source: str | None = None) -> Scene:
    """Run a :class:`Scene` built in code through the checks of :func:`parse_scene`."""
    return parse_scene(scene_to_dict(scene), source)


def _no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


class _DuplicateKey(Exception):
    pass


def scene_from_json(text: str, source: str | None = None) -> Scene:
    """Parse a scene from JSON text; bad JSON is a :class:`SceneError` with line/column."""
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicate_keys)
    except json.JSONDecodeError as exc:
        raise SceneError(
            "json", f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}", source
        ) from exc
    except _DuplicateKey as exc:
        raise SceneError(
            "json", f"the key {exc.args[0]!r} appears twice in one object", source
        ) from None
    return parse_scene(data, source)


def load_scene(path: str | os.PathLike) -> Scene:
    """Read and check a scene file (JSON)."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise SceneError("scene", f"cannot read the file: {exc.strerror or exc}", source) from exc
    except UnicodeDecodeError as exc:
        raise SceneError("json", f"not UTF-8 text: {exc.reason}", source) from exc
    return scene_from_json(text, source)


def object_to_dict(obj: ObjectSpec) -> dict:
    """The scene-file dict of one object (defaults left out)."""
    d: dict[str, Any] = {}
    if obj.name is not None:
        d["name"] = obj.name
    if obj.shape == "urdf":
        d["urdf"] = obj.urdf
        if obj.scale != 1.0:
            d["scale"] = obj.scale
    else:
        d["shape"] = obj.shape
        if obj.shape == "box":
            d["size"] = list(obj.size) if obj.size is not None else None
        else:
            d["radius"] = obj.radius
            if obj.shape != "sphere":
                d["height"] = obj.height
    if obj.lying:
        d["lying"] = True
    if obj.rgba is not None:
        d["rgba"] = list(obj.rgba)
    d["xy"] = list(obj.xy)
    if obj.yaw_deg != 0.0:
        d["yaw_deg"] = obj.yaw_deg
    if obj.roll_deg != 0.0:
        d["roll_deg"] = obj.roll_deg
    return d


def scene_to_dict(scene: Scene) -> dict:
    """The scene-file dict: ``parse_scene(scene_to_dict(s)) == s``."""
    d: dict[str, Any] = {"name": scene.name, "seed": scene.seed}
    for k in RIG_KEYS:
        if k in scene.rig:
            d[k] = copy.deepcopy(scene.rig[k])
    d["objects"] = [object_to_dict(o) for o in scene.objects]
    return d


def scene_to_json(scene: Scene) -> str:
    """The scene as JSON text, one object per line."""
    d = scene_to_dict(scene)
    objects = d.pop("objects")
    lines = [f"  {json.dumps(k)}: {json.dumps(v)}," for k, v in d.items()]
    if objects:
        body = ",\n".join(f"    {json.dumps(o)}" for o in objects)
        lines.append(f'  "objects": [\n{body}\n  ]')
    else:
        lines.append('  "objects": []')
    return "{\n" + "\n".join(lines) + "\n}\n"


def save_scene(scene: Scene, path: str | os.PathLike) -> None:
    """Write a scene file (JSON, one object per line)."""
    Path(path).write_text(scene_to_json(scene), encoding="utf-8")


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


def spawn_position(obj: ObjectSpec) -> tuple[float, float, float]:
    """Spawn position of the base origin (x, y, z) in the table frame, metres, resting on
    the table (for a URDF: ``loadURDF``'s ``basePosition``, the base link frame)."""
    return (obj.xy[0], obj.xy[1], resting_height_m(obj))


def _edge_normals(poly: np.ndarray) -> np.ndarray:
    e = np.roll(poly, -1, axis=0) - poly
    n = np.column_stack([e[:, 1], -e[:, 0]])
    length = np.linalg.norm(n, axis=1)
    return n[length > 1e-12] / length[length > 1e-12, None]


def convex_polygons_penetration(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest projection overlap over the edge normals of two convex polygons, metres:
    the penetration depth when positive; when <= 0 they are separated."""
    axes = np.vstack([_edge_normals(a), _edge_normals(b)])
    pa, pb = a @ axes.T, b @ axes.T
    overlap = np.minimum(pa.max(axis=0), pb.max(axis=0)) - np.maximum(
        pa.min(axis=0), pb.min(axis=0)
    )
    return float(overlap.min())


def convex_polygons_overlap(a: np.ndarray, b: np.ndarray, tol_m: float = 0.001) -> bool:
    """Whether two convex polygons (N, 2) overlap by more than ``tol_m`` metres (SAT;
    the depth is the smallest translation that separates them)."""
    return convex_polygons_penetration(np.asarray(a, float), np.asarray(b, float)) > tol_m


def _point_segments_distance(p: np.ndarray, poly: np.ndarray) -> float:
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.einsum("mkd,kd->mk", p[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("kd,kd->k", ab, ab), 1e-24
    )
    t = np.clip(t, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return float(np.linalg.norm(p[:, None, :] - closest, axis=2).min())


def convex_polygons_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Gap between two convex polygons (N, 2), metres: their distance when apart, minus
    the penetration depth (SAT) when they overlap."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    depth = convex_polygons_penetration(a, b)
    if depth > 0:
        return -depth
    return min(_point_segments_distance(a, b), _point_segments_distance(b, a))
