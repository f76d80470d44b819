"""The COERSU rig on the simulated table (seed 002, Secs. 2-3): the :class:`SimRig` with
the COERSU table layout (:func:`camproj.sim.coersu_objects.coersu_rig`), the arm parked
out of the camera's view, the gripper's fingers painted a distinct colour (the seed
finds "the tooltip ... based on ... the color of the two fingers", Sec. 3.4 step 4),
the seed's objects spawned from a COERSU scene file, and the truth of those objects for
the evaluator (:class:`CoersuTruth`).

The two fingers are coupled by a gear constraint (ratio -1), as a real parallel
gripper's fingers are by its mechanism (the Franka Hand's one drive; the seed's
two-finger tool gripper): PyBullet's Panda has two independent prismatic finger joints,
each driven to the closed position against its force limit, so a held object sat in a
neutral equilibrium between them and slid along the closing axis with both fingers
(the cucumber 15 mm in the 2 s hold, the egg up to 13 mm; issue 15).

A COERSU scene file is JSON::

    {"name": "coersu-default", "seed": 0,
     "objects": [{"name": "cucumber", "xy": [0.05, 0.05], "yaw_deg": 30}, ...]}

(``name`` one of :data:`camproj.sim.coersu_objects.COERSU_OBJECTS`, ``xy`` on the table
in metres, ``yaw_deg`` of the object's long axis). Bad input raises
:class:`camproj.errors.InputError` naming the field.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pybullet as pb

from camproj.errors import InputError
from camproj.sim import coersu_objects as co
from camproj.sim.rig import SimRig
from camproj.sim.scene import Scene
from camproj.sim.truth import SimTruth
from camproj.sim.world import FINGER_JOINTS

TOOLTIP_RGBA = (0.95, 0.05, 0.85, 1.0)  # magenta: no COERSU object has this colour
FINGER_GEAR_MAX_FORCE_N = 50.0  # holds the fingers' difference (each drive is limited below it)


def couple_fingers(world) -> int:  # noqa: ANN001
    """Couple the Panda's two finger joints symmetrically (gear ratio -1): one finger
    opens as much as the other, as in a real parallel gripper; returns the constraint."""
    a, b = FINGER_JOINTS
    c = pb.createConstraint(
        world.arm_uid, a, world.arm_uid, b, jointType=pb.JOINT_GEAR, jointAxis=[1, 0, 0],
        parentFramePosition=[0, 0, 0], childFramePosition=[0, 0, 0],
        physicsClientId=world.client,
    )  # fmt: skip
    pb.changeConstraint(
        c, gearRatio=-1, erp=0.1, maxForce=FINGER_GEAR_MAX_FORCE_N, physicsClientId=world.client
    )
    return c


def load_coersu_scene(path: str | Path) -> dict:
    """Parse and check a COERSU scene file: {name, seed, objects: [(name, (x, y), yaw)]}."""
    src = str(path)
    try:
        d = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError("scene", f"cannot read: {exc}", src) from exc
    except json.JSONDecodeError as exc:
        raise InputError("json", f"not valid JSON: {exc.msg}", src) from exc
    return coersu_scene_from_dict(d, src)


def coersu_scene_from_dict(d: object, source: str | None = None) -> dict:
    """Check a COERSU scene's dict (see the module's docstring)."""
    if not isinstance(d, dict):
        raise InputError("scene", "expected a JSON object", source)
    seed = d.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise InputError("seed", f"expected an integer, got {seed!r}", source)
    objs = d.get("objects")
    if not isinstance(objs, list) or not objs:
        raise InputError("objects", "expected a non-empty list", source)
    placements = []
    for i, o in enumerate(objs):
        if not isinstance(o, dict):
            raise InputError(f"objects[{i}]", "expected an object", source)
        name = o.get("name")
        if name not in co.OBJECTS:
            raise InputError(
                f"objects[{i}].name", f"unknown {name!r} (known: {', '.join(co.OBJECTS)})", source
            )
        xy = o.get("xy")
        if (
            not isinstance(xy, list)
            or len(xy) != 2
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in xy)
        ):
            raise InputError(f"objects[{i}].xy", "expected [x, y] metres", source)
        yaw = o.get("yaw_deg", 0.0)
        if not isinstance(yaw, (int, float)) or not math.isfinite(yaw):
            raise InputError(f"objects[{i}].yaw_deg", "expected a number", source)
        placements.append((name, (float(xy[0]), float(xy[1])), float(yaw)))
    return {"name": str(d.get("name", "coersu")), "seed": seed, "placements": placements}


class CoersuTruth(SimTruth):
    """:class:`SimTruth` whose ``objects()`` are the COERSU bodies (name, uid, pose)."""

    def __init__(self, world, names: list) -> None:  # noqa: ANN001
        super().__init__(world)
        self.names = names

    def objects(self) -> list[dict]:
        out = []
        for i, (uid, name) in enumerate(zip(self.world.object_uids, self.names)):
            if uid in self.removed:
                continue
            T = self.world.link_pose(uid, -1)
            out.append(
                {
                    "index": i,
                    "uid": uid,
                    "name": name,
                    "T_table_object": T,
                    "position_table": T[:3, 3].tolist(),
                    "yaw_deg": float(np.degrees(np.arctan2(T[1, 0], T[0, 0]))),
                }
            )
        return out


class CoersuSimRig(SimRig):
    """The simulated COERSU rig with ``placements`` ((name, (x, y), yaw_deg) each).

    ``kinect_pose_surveyed`` is the camera's pose in the arm's frame as the rig's
    drawing gives it (the set-up's nominal pose, from which the system's rough
    measurement is made, Sec. 3.3 step 1; the arm's frame is the table frame here).
    """

    def __init__(
        self, placements: list, seed: int = 0, renderer: str | None = None,
        sensor_seed: int | None = None,
    ) -> None:  # fmt: skip
        super().__init__(
            Scene(name="coersu", seed=seed), rig=co.coersu_rig(), renderer=renderer,
            sensor_seed=sensor_seed,
        )  # fmt: skip
        w = self.world
        try:
            co.park_arm(w)
            couple_fingers(w)
            for j in FINGER_JOINTS:
                pb.changeVisualShape(
                    w.arm_uid, j, rgbaColor=list(TOOLTIP_RGBA), physicsClientId=w.client
                )
            names = []
            for name, xy, yaw in placements:
                co.spawn_object(w, name, xy, yaw)
                names.append(name)
            w.settle()
        except Exception:
            w.close()
            raise
        self.truth = CoersuTruth(w, names)
        self.truth.removed = set()
        self.kinect_pose_surveyed = np.array(w.rig.kinect.T_table_view, dtype=float)

    def remove_object(self, index: int) -> None:
        """Take object ``index`` off the table (a person removing it after recognition:
        the verification study's disturbance)."""
        uid = self.world.object_uids[index]
        pb.resetBasePositionAndOrientation(
            uid, [5.0, 5.0, -2.0], [0, 0, 0, 1], physicsClientId=self.world.client
        )
        self.truth.removed.add(uid)
        self.world.scene_version += 1
        self.world.version += 1

    def move_object(self, index: int, distance_m: float, seed: int = 0) -> list:
        """Slide object ``index`` ``distance_m`` along the table, in the first of 12 seeded
        directions that keeps it on the table's seen area and 12 cm from the others (a
        person moving it after recognition: the verification study's disturbance);
        returns its new (x, y)."""
        w = self.world
        uid = w.object_uids[index]
        pos, orn = pb.getBasePositionAndOrientation(uid, physicsClientId=w.client)
        others = [
            pb.getBasePositionAndOrientation(u, physicsClientId=w.client)[0][:2]
            for u in w.object_uids if u != uid and u not in self.truth.removed
        ]  # fmt: skip
        a0 = np.random.default_rng([seed, 41]).uniform(0, 2 * np.pi)
        for k in range(12):
            a = a0 + k * np.pi / 6
            xy = np.array(pos[:2]) + distance_m * np.array([np.cos(a), np.sin(a)])
            if (
                abs(xy[0]) < 0.3
                and -0.2 < xy[1] < 0.18
                and all(np.hypot(*(xy - np.array(o))) > 0.12 for o in others)
            ):
                break
        pb.resetBasePositionAndOrientation(
            uid, [float(xy[0]), float(xy[1]), pos[2]], orn, physicsClientId=w.client
        )
        w.settle()
        w.scene_version += 1
        w.version += 1
        return xy.tolist()

    def set_objects(self, placements: list) -> None:
        """Replace the table's objects by ``placements`` and settle (training views)."""
        co.remove_objects(self.world)
        names = []
        for name, xy, yaw in placements:
            co.spawn_object(self.world, name, xy, yaw)
            names.append(name)
        self.world.settle()
        self.truth.names = names
        self.truth.removed = set()
