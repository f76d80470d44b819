"""Scene families where the detector's cues should matter (issue #20).

Each family is a pure function of its seed (a NumPy ``Generator``), built on
:func:`camproj.sim.generator.generate_scene`'s multi-object scenes of library objects, and
says what a grasping assistant should do with what is on the table:

- ``plain``: today's scenes (3–5 objects, 3 cm apart). Number every object.
- ``tablecloth``: the same on a printed tablecloth (stripes or checks of a strong colour,
  0.8 mm thick: invisible to depth). Number every object, nothing on the cloth.
- ``low_contrast``: every object coloured within ±0.05 (per channel) of the table's
  colour. Number every object.
- ``distractors``: 2–3 objects plus flat things a person would not want numbered: one
  or two sheets of paper (1 mm thick) and a cable (a lying capsule 7 mm thick). Number
  the objects, never a distractor (:data:`DISTRACTOR_NAMES`).
- ``lighting``: plain scenes under strong, uneven light: a lamp over a random point of the
  workspace (room gain 1.8 at its centre, σ 0.15 m, down to 0.25 of that far away).
  Number every object.
- ``clutter``: 4–5 primitives of different colours packed 2–8 mm apart in a
  0.30 × 0.22 m patch (touching in the camera's view). Number every object.

Scene names are ``<family>-<seed>``.
"""

from __future__ import annotations

import numpy as np

from camproj.errors import SceneError
from camproj.geometry import convex_polygons_distance
from camproj.sim.generator import MAX_SCENE_ATTEMPTS, generate_scene
from camproj.sim.library import LIBRARY, library_names, library_object
from camproj.sim.rig_config import RigConfig
from camproj.sim.scene import ObjectSpec, Scene, parse_object, validate_scene
from camproj.sim.shapes import footprint_table

FAMILIES = ("plain", "tablecloth", "low_contrast", "distractors", "lighting", "clutter")
DISTRACTOR_NAMES = ("paper_sheet", "cable")
# what the assistant should do with each family's things (docs/perception.md)
EXPECTED = {
    "plain": "number every object",
    "tablecloth": "number every object, nothing on the cloth",
    "low_contrast": "number every object",
    "distractors": "number the objects, never a paper sheet or the cable",
    "lighting": "number every object",
    "clutter": "number every object, one number each",
}
CLOTH_COLOURS = ((0.55, 0.10, 0.12), (0.12, 0.20, 0.50), (0.15, 0.40, 0.18), (0.95, 0.95, 0.92))
CLUTTER_COLOURS = (
    (0.85, 0.15, 0.12),
    (0.10, 0.35, 0.80),
    (0.95, 0.80, 0.10),
    (0.15, 0.60, 0.25),
    (0.55, 0.20, 0.60),
    (0.95, 0.50, 0.10),
)
PRIMITIVES = tuple(n for n in library_names() if LIBRARY[n].get("shape", "urdf") != "urdf")


def is_distractor(obj: ObjectSpec) -> bool:
    """Whether a scene object is a flat distractor, which must not be numbered."""
    return obj.name in DISTRACTOR_NAMES


def family_scene(family: str, seed: int) -> Scene:
    """The ``family``'s scene for ``seed`` (module doc); a pure function of both."""
    if family not in FAMILIES:
        raise SceneError("family", f"unknown family {family!r} (known: {', '.join(FAMILIES)})")
    rng = np.random.default_rng([seed, FAMILIES.index(family)])
    name = f"{family}-{seed}"
    cfg = RigConfig()
    if family == "clutter":
        for _ in range(MAX_SCENE_ATTEMPTS):
            scene = _clutter(rng, seed, name, cfg)
            if scene is not None:
                return validate_scene(scene)
        raise SceneError("seed", f"no clutter scene for seed {seed}")
    n = int(rng.integers(2, 4)) if family == "distractors" else None
    base = generate_scene(seed, kind="multi", occlusion=False, n_objects=n)
    objects, rig = list(base.objects), {}
    if family == "tablecloth":
        colour = CLOTH_COLOURS[int(rng.integers(len(CLOTH_COLOURS)))]
        rig["tablecloth"] = {
            "pattern": ("stripes", "checks")[int(rng.integers(2))],
            "period_m": round(float(rng.uniform(0.03, 0.08)), 3),
            "rgba": [*colour, 1.0],
            "yaw_deg": round(float(rng.uniform(-90, 90)), 1),
        }
    elif family == "low_contrast":
        table = np.asarray(cfg.table_rgba[:3])
        objects = [_recoloured(o, table + rng.uniform(-0.05, 0.05, 3)) for o in objects]
    elif family == "lighting":
        (x0, x1), (y0, y1) = cfg.workspace_x_m, cfg.workspace_y_m
        rig["lighting"] = {
            "room_gain": 1.8,
            "lamp_x_m": round(float(rng.uniform(x0, x1)), 3),
            "lamp_y_m": round(float(rng.uniform(y0, y1)), 3),
            "lamp_sigma_m": 0.15,
            "lamp_floor": 0.25,
        }
    elif family == "distractors":
        for _ in range(MAX_SCENE_ATTEMPTS):
            extra = _distractors(rng, objects, cfg)
            if extra is not None:
                objects += extra
                break
        else:
            raise SceneError("seed", f"no room for the distractors with seed {seed}")
    return validate_scene(Scene(name, seed, tuple(objects), rig))


def _recoloured(o: ObjectSpec, rgb: np.ndarray) -> ObjectSpec:
    from dataclasses import replace

    rgba = tuple(round(float(v), 3) for v in np.clip(rgb, 0, 1)) + (1.0,)
    return replace(o, rgba=rgba)


def _free(obj: ObjectSpec, placed: list[ObjectSpec], gap_m: float, cfg: RigConfig) -> bool:
    foot = footprint_table(obj)
    (x0, x1), (y0, y1) = cfg.workspace_x_m, cfg.workspace_y_m
    margin = 0.05  # a distractor may reach a little beyond the workspace, not off the table
    if not (
        np.all(foot[:, 0] >= x0 - margin)
        and np.all(foot[:, 0] <= x1 + margin)
        and np.all(foot[:, 1] >= y0 - margin)
        and np.all(foot[:, 1] <= y1 + margin)
    ):
        return False
    return all(convex_polygons_distance(foot, footprint_table(o)) >= gap_m for o in placed)


def _distractors(
    rng: np.random.Generator, objects: list[ObjectSpec], cfg: RigConfig
) -> list[ObjectSpec] | None:
    placed = list(objects)
    out = []
    sheets = int(rng.integers(1, 3))
    for k in range(sheets + 1):
        is_cable = k == sheets
        for _ in range(200):
            x = float(rng.uniform(*cfg.workspace_x_m))
            y = float(rng.uniform(*cfg.workspace_y_m))
            yaw = round(float(rng.uniform(-180, 180)), 1)
            if is_cable:
                grey = float(rng.uniform(0.05, 0.2))
                spec = {
                    "shape": "capsule",
                    "radius": 0.0035,
                    "lying": True,
                    "height": round(float(rng.uniform(0.20, 0.30)), 3),
                    "rgba": [grey, grey, grey, 1.0],
                    "name": "cable",
                }
            else:
                w, h = ((0.148, 0.21), (0.105, 0.148), (0.21, 0.297))[int(rng.integers(3))]
                c = float(rng.uniform(0.9, 1.0))
                spec = {
                    "shape": "box",
                    "size": [w, h, 0.001],
                    "rgba": [c, c, 0.97 * c, 1.0],
                    "name": "paper_sheet",
                }
            spec.update(xy=[round(x, 4), round(y, 4)], yaw_deg=yaw)
            obj = parse_object(spec, "distractor")
            if _free(obj, placed, 0.02, cfg):
                placed.append(obj)
                out.append(obj)
                break
        else:
            return None
    return out


def _clutter(rng: np.random.Generator, seed: int, name: str, cfg: RigConfig) -> Scene | None:
    n = int(rng.integers(4, 6))
    names = [PRIMITIVES[i] for i in rng.permutation(len(PRIMITIVES))[:n]]
    colours = [CLUTTER_COLOURS[i] for i in rng.permutation(len(CLUTTER_COLOURS))[:n]]
    cx = float(rng.uniform(-0.08, 0.08))
    cy = float(rng.uniform(-0.04, 0.04))
    placed: list[ObjectSpec] = []
    for obj_name, colour in zip(names, colours):
        for _ in range(300):
            xy = (
                round(cx + float(rng.uniform(-0.15, 0.15)), 4),
                round(cy + float(rng.uniform(-0.11, 0.11)), 4),
            )
            obj = _recoloured(
                library_object(obj_name, xy, round(float(rng.uniform(-180, 180)), 1)),
                np.asarray(colour),
            )
            foot = footprint_table(obj)
            gaps = [convex_polygons_distance(foot, footprint_table(o)) for o in placed]
            if placed and not (min(gaps) <= 0.008 and min(gaps) >= 0.002):
                continue
            if _free(obj, placed, 0.002, cfg):
                placed.append(obj)
                break
        else:
            return None
    return Scene(name, seed, tuple(placed), {})
