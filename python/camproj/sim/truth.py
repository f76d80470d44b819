"""Simulator ground truth, for evaluators only.

Perception and control never import this module: they see what the devices of
:mod:`camproj.sim.devices` give. Evaluators, tests and the report read the settled
object poses, the devices' true poses and the objects' image masks from here.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from camproj.sim.scene import footprint_table, spawn_position, spawn_rotation
from camproj.sim.world import TCP_LINK, SimWorld


def settled_yaw_change_rad(spec: object, T_table_object: np.ndarray) -> float:
    """Rotation about the table normal between the spawn and the settled pose, radians."""
    R_delta = T_table_object[:3, :3] @ spawn_rotation(spec).T
    return float(np.arctan2(R_delta[1, 0] - R_delta[0, 1], R_delta[0, 0] + R_delta[1, 1]))


def settled_footprint(spec: object, T_table_object: np.ndarray) -> np.ndarray:
    """The object's table footprint at its settled pose (counter-clockwise, metres).

    The spawn footprint is carried by the planar motion between the spawn pose and the
    settled pose (objects settle flat; a tilt of a few degrees is ignored).
    """
    fp = footprint_table(spec)
    p0 = np.asarray(spawn_position(spec), dtype=float)
    dyaw = settled_yaw_change_rad(spec, T_table_object)
    c, s = np.cos(dyaw), np.sin(dyaw)
    R2 = np.array([[c, -s], [s, c]])
    return (fp - p0[:2]) @ R2.T + T_table_object[:2, 3]


class SimTruth:
    def __init__(self, world: SimWorld) -> None:
        self.world = world

    def T_table_kinect(self) -> np.ndarray:
        return self.world.rig.kinect.T_table_view

    def T_table_projector(self) -> np.ndarray:
        return self.world.rig.projector.T_table_view

    def T_table_wrist(self) -> np.ndarray:
        return self.world.T_table_wrist()

    def T_table_tool(self) -> np.ndarray:
        return self.world.link_pose(self.world.arm_uid, TCP_LINK)

    def objects(self) -> list[dict]:
        """Settled pose of every scene object in the table frame."""
        out = []
        for i, (spec, uid) in enumerate(zip(self.world.scene.objects, self.world.object_uids)):
            T = self.world.link_pose(uid, -1)
            yaw = spec.yaw_deg + np.degrees(settled_yaw_change_rad(spec, T))
            yaw = float((yaw + 180.0) % 360.0 - 180.0)
            out.append(
                {
                    "index": i,
                    "uid": uid,
                    "name": spec.name,
                    "T_table_object": T,
                    "position_table": T[:3, 3].tolist(),
                    "yaw_deg": yaw,
                    "lying": bool(spec.lying),
                    "footprint_table": settled_footprint(spec, T).tolist(),
                }
            )
        return out

    def object_masks(self, segmentation: np.ndarray) -> dict[int, np.ndarray]:
        """Per scene-object index, its pixels in a rendered segmentation image."""
        uid_img = np.where(segmentation >= 0, segmentation & 0xFFFFFF, -1)
        return {i: uid_img == uid for i, uid in enumerate(self.world.object_uids)}

    def arm_contacts(self) -> list[int]:
        """Bodies the arm touches now (other than itself)."""
        pts = pb.getContactPoints(bodyA=self.world.arm_uid, physicsClientId=self.world.client)
        return sorted({p[2] for p in pts if p[2] != self.world.arm_uid})


def truth_dict(truth: SimTruth) -> dict:
    """``truth.json``: per object its scene index, settled pose and table footprint, and
    the Kinect's optical centre, all in the table frame (for evaluators)."""
    objects = []
    for o in truth.objects():
        objects.append(
            {
                "index": o["index"],
                "name": o["name"],
                "position_table": [round(v, 5) for v in o["position_table"]],
                "yaw_deg": round(o["yaw_deg"], 3),
                "lying": o["lying"],
                "footprint_table": [[round(x, 5), round(y, 5)] for x, y in o["footprint_table"]],
            }
        )
    cam = truth.T_table_kinect()[:3, 3]
    return {"camera_position_table": [round(float(v), 5) for v in cam], "objects": objects}
