"""Simulator ground truth, for evaluators only.

Perception and control never import this module: they see what the devices of
:mod:`camproj.sim.devices` give. Evaluators, tests and the report read the settled
object poses, the devices' true poses and the objects' image masks from here.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from camproj.sim.scene import footprint_table
from camproj.sim.world import TCP_LINK, SimWorld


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
            yaw = float(np.degrees(np.arctan2(T[1, 0], T[0, 0])))
            out.append(
                {
                    "index": i,
                    "uid": uid,
                    "name": spec.name,
                    "T_table_object": T,
                    "position_table": T[:3, 3].tolist(),
                    "yaw_deg": yaw,
                    "lying": bool(spec.lying),
                    "footprint_table": footprint_table(spec).tolist(),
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
