"""The scene file: a JSON list of objects on the table and its validation (the objects'
data: :mod:`camproj.sim.spec`; their geometry: :mod:`camproj.sim.shapes`).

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
``projector``, ``lighting``, ``sensors`` (``"realistic"``, the default, or ``"ideal"``)
and ``colour_noise_scale`` (both colour cameras' shot and read noise σ times this, ≥ 0,
default 1; see :meth:`RigConfig.with_overrides`) and ``ideal_components`` (realistic
models made ideal, the residual study's switch:
:meth:`camproj.sim.sensors.SensorModel.with_ideal`).

A URDF object's ``xy`` is where its base link frame goes (PyBullet's ``loadURDF``
``basePosition``), not its centre of mass. Every error is a :class:`SceneError` whose
field names the culprit, e.g. ``objects[2].radius``, ``objects[1]`` (off the table) or
``objects[0]/objects[3]`` (interpenetrating).
"""

from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path
from typing import Any

from camproj.errors import SceneError
from camproj.geometry import convex_polygons_penetration
from camproj.sim.rig_config import RigConfig
from camproj.sim.shapes import footprint_table, pybullet_data_path, resolve_urdf, urdf_aabb
from camproj.sim.spec import PRIMITIVE_SHAPES, ObjectSpec, Scene

__all__ = ["ObjectSpec", "Scene", "load_scene", "parse_object", "parse_scene", "save_scene"]

INTERPENETRATION_TOL_M = 0.001  # footprints may overlap by this much (touching is fine)

TOP_KEYS = ("name", "seed", "objects", "camera", "projector", "lighting", "sensors", "tablecloth",
            "colour_noise_scale", "ideal_components")  # fmt: skip
RIG_KEYS = ("camera", "projector", "lighting", "sensors", "tablecloth", "colour_noise_scale",
            "ideal_components")  # fmt: skip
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
def _is_number(v: object) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond the float range
        return False


def _numbers(v: object, n: int) -> bool:
    return isinstance(v, (list, tuple)) and len(v) == n and all(_is_number(x) for x in v)


def _positive(d: dict, key: str, where: str, what: str, source: str | None) -> float:
    v = d[key]
    if not _is_number(v):
        raise SceneError(f"{where}.{key}", f"expected a number ({what}), got {v!r}", source)
    if v <= 0:
        raise SceneError(f"{where}.{key}", f"must be positive ({what}), got {v!r}", source)
    return float(v)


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
