"""A library of everyday-like objects for the scenes, in the spirit of the seed's test set.

Every entry is a scene-file object dict without ``xy``/``yaw_deg`` (see
:mod:`camproj.sim.scene`); sizes in metres. All are graspable by a parallel gripper
opening 0.08 m: no taller than 0.15 m, and at most 0.08 m across in one horizontal
direction (the teddy is soft-looking but rigid in the simulation: grasp it by the head
or the body). The table top is beige
(0.72, 0.66, 0.56); ``cardboard_box`` and ``grey_case`` are the deliberately
low-contrast hard cases, ``spray_can``, ``paper_cup`` and ``baseball`` pale ones.

URDF entries come from ``pybullet_data``; their scales were chosen from the AABB of the
collision geometry (:func:`~camproj.sim.scene.urdf_aabb`, which includes PyBullet's
collision margin of 3-4 mm a side) in the rolled pose (footprint x by y before the yaw,
height, metres at that scale):

- ``mug`` ``objects/mug.urdf`` x0.85: 0.076 x 0.109 (with the handle) x 0.091
- ``teddy`` ``teddy_vhacd.urdf`` x1.0, roll 110 deg: 0.084 x 0.072 x 0.094
- ``duck`` ``duck_vhacd.urdf`` x0.85, roll 90 deg: 0.078 x 0.057 x 0.074
- ``lego_brick`` ``lego/lego.urdf`` x2.0: 0.066 x 0.066 x 0.048

The duck and teddy meshes are modelled y-up (at the identity pose the duck lies on its
side and the teddy on its back), so their ``roll_deg`` stands them up: the duck with its
head up (roll 90), the teddy sitting facing -y, toward the camera at yaw 0. Roll 110, not
90, for the teddy: at 90 its centre of mass is in front of its seat and it tips forward
by about 33 degrees onto its feet, while at 110 it sits still (dropped on a plane it
turns by under 2 degrees in 2 s; so does the duck, which rocks back to roll 90 from
80-100). Lying cylinders and capsules roll unless the simulation gives them some rolling
friction (about 0.002 settles them within a few millimetres).
"""

from __future__ import annotations

import copy

from camproj.errors import SceneError
from camproj.sim.scene import ObjectSpec, parse_object

# name -> object dict (no xy, no yaw_deg); the order here is library_names()'s order
LIBRARY: dict[str, dict] = {
    # boxes
    "eraser": {"shape": "box", "size": [0.12, 0.05, 0.03], "rgba": [0.07, 0.07, 0.08, 1.0]},
    "tea_box": {"shape": "box", "size": [0.14, 0.07, 0.06], "rgba": [0.10, 0.45, 0.20, 1.0]},
    "cereal_box": {"shape": "box", "size": [0.12, 0.05, 0.15], "rgba": [0.90, 0.72, 0.08, 1.0]},
    "juice_box": {"shape": "box", "size": [0.065, 0.04, 0.105], "rgba": [0.95, 0.35, 0.20, 1.0]},
    "sponge": {"shape": "box", "size": [0.10, 0.07, 0.035], "rgba": [0.40, 0.80, 0.30, 1.0]},
    "phone": {"shape": "box", "size": [0.145, 0.072, 0.01], "rgba": [0.15, 0.17, 0.22, 1.0]},
    "toy_cube": {"shape": "box", "size": [0.05, 0.05, 0.05], "rgba": [0.85, 0.10, 0.85, 1.0]},
    "cardboard_box": {
        "shape": "box",
        "size": [0.11, 0.075, 0.07],
        "rgba": [0.74, 0.67, 0.55, 1.0],  # almost the table's beige: a hard case
    },
    "grey_case": {
        "shape": "box",
        "size": [0.16, 0.06, 0.045],
        "rgba": [0.60, 0.58, 0.55, 1.0],  # grey on beige: low contrast
    },
    # cylinders
    "soda_can": {
        "shape": "cylinder",
        "radius": 0.033,
        "height": 0.122,
        "rgba": [0.80, 0.05, 0.08, 1.0],
    },
    "tuna_can": {
        "shape": "cylinder",
        "radius": 0.039,
        "height": 0.04,
        "rgba": [0.25, 0.40, 0.80, 1.0],
    },
    "paper_cup": {
        "shape": "cylinder",
        "radius": 0.036,
        "height": 0.09,
        "rgba": [0.92, 0.90, 0.84, 1.0],
    },
    "glue_stick": {
        "shape": "cylinder",
        "radius": 0.014,
        "height": 0.10,
        "rgba": [0.55, 0.20, 0.75, 1.0],
    },
    "marker": {
        "shape": "cylinder",
        "radius": 0.009,
        "height": 0.13,
        "lying": True,
        "rgba": [0.05, 0.10, 0.60, 1.0],
    },
    "battery": {
        "shape": "cylinder",
        "radius": 0.017,
        "height": 0.061,
        "lying": True,
        "rgba": [0.00, 0.55, 0.55, 1.0],
    },
    # capsules
    "soap_bar": {
        "shape": "capsule",
        "radius": 0.022,
        "height": 0.05,
        "lying": True,
        "rgba": [0.95, 0.55, 0.75, 1.0],
    },
    "spray_can": {
        "shape": "capsule",
        "radius": 0.025,
        "height": 0.11,
        "lying": True,
        "rgba": [0.60, 0.62, 0.66, 1.0],
    },
    # spheres
    "tennis_ball": {"shape": "sphere", "radius": 0.033, "rgba": [0.80, 0.95, 0.20, 1.0]},
    "baseball": {"shape": "sphere", "radius": 0.037, "rgba": [0.96, 0.94, 0.88, 1.0]},
    "orange": {"shape": "sphere", "radius": 0.038, "rgba": [1.00, 0.50, 0.00, 1.0]},
    # meshes from pybullet_data
    "mug": {"urdf": "objects/mug.urdf", "scale": 0.85, "rgba": [0.95, 0.95, 0.92, 1.0]},
    "teddy": {
        "urdf": "teddy_vhacd.urdf",
        "scale": 1.0,
        "roll_deg": 110.0,  # sitting, facing -y (see the module docstring)
        "rgba": [0.50, 0.30, 0.15, 1.0],
    },
    "duck": {"urdf": "duck_vhacd.urdf", "scale": 0.85, "roll_deg": 90.0},  # head up
    "lego_brick": {"urdf": "lego/lego.urdf", "scale": 2.0, "rgba": [0.00, 0.45, 0.95, 1.0]},
}


def library_names() -> list[str]:
    """The library's object names, in a stable order."""
    return list(LIBRARY)


def library_spec(name: str) -> dict:
    """A copy of the library's object dict for ``name`` (no xy, no yaw); ``novel_NNN``
    names are the novel objects of :mod:`camproj.sim.novel` (numbers 600 and up)."""
    from camproj.sim.novel import is_novel_name, novel_spec

    if is_novel_name(name):
        return novel_spec(name)
    if name not in LIBRARY:
        raise SceneError("object", f"unknown library object {name!r} (known: {', '.join(LIBRARY)})")
    return copy.deepcopy(LIBRARY[name])


def known_name(name: str) -> bool:
    """A library name or a kept novel object's name (tuning or test split)."""
    from camproj.sim.novel import is_novel_name, novel_numbers

    if is_novel_name(name):
        n = int(name.removeprefix("novel_"))
        return n in novel_numbers("tune") or n in novel_numbers("test")
    return name in LIBRARY


def object_set(which: str) -> list[str]:
    """The names of an object set: ``library``, ``novel`` (the novel test split,
    600-699), ``novel-tune`` (700-999) or ``all`` (library and novel test)."""
    from camproj.sim.novel import novel_name, novel_numbers

    if which == "library":
        return library_names()
    if which == "novel":
        return [novel_name(n) for n in novel_numbers("test")]
    if which == "novel-tune":
        return [novel_name(n) for n in novel_numbers("tune")]
    if which == "all":
        return library_names() + object_set("novel")
    raise SceneError("objects", f"unknown object set {which!r} (library, novel, novel-tune, all)")


OBJECT_SETS = ("library", "novel", "novel-tune", "all")


def library_object(name: str, xy: tuple[float, float], yaw_deg: float = 0.0) -> ObjectSpec:
    """The library (or novel) object ``name`` at ``xy`` (table frame, metres) turned by ``yaw_deg``
    (degrees), labelled with its name."""
    spec = library_spec(name)
    spec.update(name=name, xy=[float(xy[0]), float(xy[1])], yaw_deg=float(yaw_deg))
    return parse_object(spec, f"library[{name!r}]")
