"""A scene's data: its objects (:class:`ObjectSpec`) and the scene (:class:`Scene`).

Parsed and checked from JSON by :mod:`camproj.sim.scene`; their footprints and heights
are in :mod:`camproj.sim.shapes`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

from camproj.sim.rig_config import RigConfig

PRIMITIVE_SHAPES = ("box", "cylinder", "capsule", "sphere")
SHAPES = PRIMITIVE_SHAPES + ("urdf",)
DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)  # mid grey, for primitives without an rgba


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
