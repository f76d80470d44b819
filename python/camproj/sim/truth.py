"""Simulator ground truth, for evaluators only.

It implements :class:`camproj.rig.truth.Truth`. Perception and control never import
this module: they see what the devices of :mod:`camproj.sim.devices` give. Evaluators,
tests and the report read the settled object poses, the devices' true poses and the
objects' image masks from here.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from camproj.rig.protocols import Intrinsics
from camproj.sim.shapes import box_table, footprint_table
from camproj.sim.world import TCP_LINK, SimWorld, wrist_camera_mount


def planar_motion(T_spawn: np.ndarray, T_settled: np.ndarray) -> tuple[float, np.ndarray]:
    """Rotation about the table normal (rad) and 2-D rigid map of a body's settling.

    Both poses are PyBullet's base frames (for a URDF, its centre-of-mass frame); the
    motion maps the spawn pose's table footprint onto the settled one. A tilt of a few
    degrees while settling is ignored.
    """
    R_delta = T_settled[:3, :3] @ T_spawn[:3, :3].T
    dyaw = float(np.arctan2(R_delta[1, 0] - R_delta[0, 1], R_delta[0, 0] + R_delta[1, 1]))
    c, s = np.cos(dyaw), np.sin(dyaw)
    R2 = np.array([[c, -s], [s, c]])
    t2 = T_settled[:2, 3] - R2 @ T_spawn[:2, 3]
    return dyaw, np.column_stack([R2, t2])


def settled_footprint(
    spec: object, T_spawn: np.ndarray, T_settled: np.ndarray, box: bool = False
) -> np.ndarray:
    """The object's table footprint (or, with ``box``, its bounding rectangle) at its
    settled pose (counter-clockwise, metres)."""
    _, M = planar_motion(T_spawn, T_settled)
    fp = box_table(spec) if box else footprint_table(spec)
    return fp @ M[:, :2].T + M[:, 2]


class SimTruth:
    def __init__(self, world: SimWorld) -> None:
        self.world = world

    def T_table_w(self) -> np.ndarray:
        return self.world.rig.kinect.T_table_view

    def T_table_p(self) -> np.ndarray:
        return self.world.rig.projector.T_table_view

    def T_table_c(self) -> np.ndarray:
        return self.world.T_table_c()

    def T_table_t(self) -> np.ndarray:
        return self.world.link_pose(self.world.arm_uid, TCP_LINK)

    def T_table_arm(self) -> np.ndarray:
        return np.eye(4)  # SimArm.hand_pose is in the table frame it is mounted in

    def T_e_c(self) -> np.ndarray:
        return wrist_camera_mount()

    def kinect_intrinsics(self) -> Intrinsics:
        return self.world.rig.kinect.intrinsics

    def projector_intrinsics(self) -> Intrinsics:
        return self.world.rig.projector.intrinsics

    def kinect_distortion(self) -> np.ndarray:
        rig = self.world.rig
        if not rig.realistic:
            return np.zeros(5)
        return rig.sensor_model.kinect_rgb.distortion.coefficients

    def object_position(self, uid: int) -> np.ndarray:
        c = self.world.client
        return np.array(pb.getBasePositionAndOrientation(int(uid), physicsClientId=c)[0])

    def exact_depth_m(self, T_table_view: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
        return self.world.renderer.render(T_table_view, intrinsics).depth_m

    def objects(self) -> list[dict]:
        """Settled pose of every scene object in the table frame."""
        out = []
        world = self.world
        for i, (spec, uid) in enumerate(zip(world.scene.objects, world.object_uids)):
            T = world.link_pose(uid, -1)
            T0 = world.spawn_poses[i]
            yaw = spec.yaw_deg + np.degrees(planar_motion(T0, T)[0])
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
                    "shape": spec.shape,
                    "footprint_table": settled_footprint(spec, T0, T).tolist(),
                    "box_table": settled_footprint(spec, T0, T, box=True).tolist(),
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
