"""The PyBullet world of the simulated rig: table, objects, arm.

The PyBullet world frame is the table frame (origin at the table-top centre, z up, y
away from the camera-projector rig), so object poses read from PyBullet are table-frame
poses. The world is built from a :class:`~camproj.sim.scene.Scene` and a
:class:`~camproj.sim.rig_config.RigConfig`; objects are dropped onto the table and the
physics settles before anything is sensed.
"""

from __future__ import annotations

import atexit
import logging
import os
import tempfile
import weakref
from pathlib import Path

import numpy as np
import pybullet as pb
import pybullet_data

from camproj.frames import make_T
from camproj.sim._quiet import quiet_fds
from camproj.sim.render import Renderer
from camproj.sim.rig_config import TABLECLOTH_LIFT_M, RigConfig
from camproj.sim.scene import ObjectSpec, Scene
from camproj.sim.shapes import resting_height_m, spawn_orientation_quat

log = logging.getLogger("camproj.sim")

PHYSICS_HZ = 240.0
DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)

# Panda joints as pybullet_data's franka_panda/panda.urdf numbers them.
ARM_JOINTS = tuple(range(7))
FINGER_JOINTS = (9, 10)
HAND_LINK = 8
TCP_LINK = 11  # panda_grasptarget, between the fingertips
# A folded pose that keeps the arm clear of the workspace, the Kinect's view of the
# table and the projector's light, with the wrist camera looking down at the table.
REST_Q = (0.0, -0.55, 0.0, -2.55, 0.0, 2.05, 0.785)
FINGER_MAX_M = 0.04  # per finger


def wrist_camera_mount(tilt_deg: float = 20.0) -> np.ndarray:
    """``T_hand_cam``: the wrist camera's pose in the Panda hand frame.

    The camera sits 7 cm beside the fingers' plane (hand +x), 3 cm along the approach
    axis, its optical axis along the approach axis (hand +z) tilted by ``tilt_deg``
    toward +x, image x along the fingers' motion axis (hand +y).
    """
    a = np.radians(tilt_deg)
    x_c = np.array([0.0, 1.0, 0.0])
    z_c = np.array([np.sin(a), 0.0, np.cos(a)])
    y_c = np.cross(z_c, x_c)
    return make_T(np.column_stack([x_c, y_c, z_c]), [0.07, 0.0, 0.03])


_OPEN: weakref.WeakSet = weakref.WeakSet()


@atexit.register
def _close_open_worlds() -> None:
    """Close the worlds still open when Python exits (a study's cached rig, a library
    user's unclosed one) under :func:`quiet_fds`: left to the interpreter's teardown,
    the EGL plugin would print "Destroy EGL OpenGL window." on the user's terminal."""
    for world in list(_OPEN):
        try:
            world.close()
        except Exception:  # noqa: BLE001 - exiting: a broken world must not stop the rest
            pass


class SimWorld:
    """One PyBullet client holding the rig and a scene.

    ``version`` increases whenever the geometry may have changed (a physics step, a
    joint reset), so that views of an unchanged world can be cached;
    ``scene_version`` whenever bodies were added or removed.
    """

    def __init__(
        self, scene: Scene, rig: RigConfig | None = None, renderer: str | None = None
    ) -> None:
        self.scene = scene
        self.rig = rig if rig is not None else scene.rig_config()
        self.client = pb.connect(pb.DIRECT)
        _OPEN.add(self)  # closed at exit if nobody closes it (_close_open_worlds)
        self.version = 0
        self.scene_version = 0  # increases when the set of bodies changes
        self.steps_total = 0  # physics steps since the world was built (its clock)
        self.step_hooks: list = []  # called after every physics step (sensor histories)
        try:
            pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
            pb.setGravity(0, 0, -9.81, physicsClientId=self.client)
            pb.setTimeStep(1.0 / PHYSICS_HZ, physicsClientId=self.client)
            self.renderer = Renderer(self.client, renderer)
            self.table_uid = self._build_table()
            self.cloth_uids = self._build_cloth(self.rig)
            self.arm_uid = self._load_arm()
            self.object_uids: list[int] = [self._spawn(o) for o in scene.objects]
            self.spawn_poses = [self.link_pose(u, -1) for u in self.object_uids]
            self.settle()
        except Exception:
            pb.disconnect(self.client)
            raise

    # -- construction -------------------------------------------------------------------
    def _build_table(self) -> int:
        c = self.client
        sx, sy = self.rig.table_size_m
        th = self.rig.table_thickness_m
        floor = pb.loadURDF("plane.urdf", [0, 0, -self.rig.table_height_m], physicsClientId=c)
        pb.changeVisualShape(
            floor, -1, rgbaColor=[0.35, 0.35, 0.38, 1], textureUniqueId=-1, physicsClientId=c
        )
        rgba = list(self.rig.table_rgba)
        half = [sx / 2, sy / 2, th / 2]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
        # The visible top is a tessellated matte sheet with an explicit up normal: a box's
        # two big triangles get a visible diagonal from the EGL renderer's vertex lighting.
        top = pb.createVisualShape(
            pb.GEOM_MESH, fileName=_grid_obj("table"), meshScale=[sx, sy, 1.0], rgbaColor=rgba,
            visualFramePosition=[0, 0, th / 2], physicsClientId=c,
        )  # fmt: skip
        uid = pb.createMultiBody(0, col, top, basePosition=[0, 0, -th / 2], physicsClientId=c)
        pb.changeDynamics(uid, -1, lateralFriction=0.9, physicsClientId=c)
        sides = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=[sx / 2, sy / 2, th / 2 - 0.002],
            rgbaColor=[0.6 * v for v in rgba[:3]] + [1.0], physicsClientId=c,
        )  # fmt: skip
        pb.createMultiBody(0, -1, sides, basePosition=[0, 0, -th / 2 - 0.002], physicsClientId=c)
        # A wall behind the table: the seed removes such a background at the disparity
        # histogram's peak (Sec. 3.3), so the rig has one. Its face is a sheet like the top.
        wall = pb.createVisualShape(
            pb.GEOM_MESH, fileName=_grid_obj("wall"), meshScale=[3.0, 2.4, 1.0],
            rgbaColor=[0.82, 0.82, 0.8, 1], physicsClientId=c,
        )  # fmt: skip
        wall_orn = pb.getQuaternionFromEuler([np.pi / 2, 0, 0])  # sheet normal toward -y
        pb.createMultiBody(0, -1, wall, basePosition=[0, 1.3, 0.45], baseOrientation=wall_orn,
                           physicsClientId=c)  # fmt: skip
        return uid

    def _load_arm(self) -> int:
        c = self.client
        yaw = np.radians(self.rig.arm_base_yaw_deg)
        uid = pb.loadURDF(
            "franka_panda/panda.urdf",
            list(self.rig.arm_base_table),
            pb.getQuaternionFromEuler([0, 0, yaw]),
            useFixedBase=True,
            flags=pb.URDF_USE_SELF_COLLISION,
            physicsClientId=c,
        )
        for j, q in zip(ARM_JOINTS, REST_Q):
            pb.resetJointState(uid, j, q, physicsClientId=c)
        for j in FINGER_JOINTS:
            pb.resetJointState(uid, j, FINGER_MAX_M, physicsClientId=c)
        self.hold_arm(uid, REST_Q, FINGER_MAX_M)
        return uid

    def hold_arm(
        self, uid: int, q: tuple[float, ...] | np.ndarray, finger_m: float,
        qdot: np.ndarray | None = None,
    ) -> None:  # fmt: skip
        """Drive the arm to ``q`` (rad), moving at ``qdot`` (rad/s, default still), and the
        fingers to ``finger_m`` each: stiff joint position-velocity control, as a real
        arm's joint controllers track their trajectory."""
        c = self.client
        vel = [0.0] * len(ARM_JOINTS) if qdot is None else [float(v) for v in qdot]
        pb.setJointMotorControlArray(
            uid, list(ARM_JOINTS), pb.POSITION_CONTROL, targetPositions=list(q),
            targetVelocities=vel, positionGains=[0.6] * 7, velocityGains=[1.0] * 7,
            forces=[87.0] * 4 + [12.0] * 3, physicsClientId=c,
        )  # fmt: skip
        if self.rig.realistic:  # the Franka Hand's finite force and speed (sim.sensors)
            g = self.rig.sensor_model.gripper
            # a grasp force set below the hand's (SimGripper.set_force_limit_n) holds too
            force = min(g.force_n, getattr(self, "finger_force_n", g.force_n))
            for j in FINGER_JOINTS:
                pb.setJointMotorControl2(
                    uid, j, pb.POSITION_CONTROL, targetPosition=finger_m, force=force,
                    maxVelocity=g.speed_m_s, physicsClientId=c,
                )  # fmt: skip
            return
        pb.setJointMotorControlArray(
            uid, list(FINGER_JOINTS), pb.POSITION_CONTROL, targetPositions=[finger_m] * 2,
            forces=[getattr(self, "finger_force_n", 20.0)] * 2, physicsClientId=c,
        )  # fmt: skip

    def _spawn(self, o: ObjectSpec) -> int:
        c = self.client
        z = resting_height_m(o) + 0.002
        quat = spawn_orientation_quat(o)
        pos = [o.xy[0], o.xy[1], z]
        if o.shape == "urdf":
            uid = pb.loadURDF(o.urdf, pos, quat, globalScaling=o.scale, physicsClientId=c)
            if o.rgba is not None:
                for link in range(-1, pb.getNumJoints(uid, physicsClientId=c)):
                    pb.changeVisualShape(
                        uid, link, rgbaColor=list(o.rgba), textureUniqueId=-1, physicsClientId=c
                    )
        else:
            rgba = list(o.rgba) if o.rgba is not None else list(DEFAULT_RGBA)
            if o.shape == "box":
                kw = {"halfExtents": [s / 2 for s in o.size]}
                geom = pb.GEOM_BOX
                vkw = kw
            elif o.shape == "sphere":
                geom, kw = pb.GEOM_SPHERE, {"radius": o.radius}
                vkw = kw
            elif o.shape == "cylinder":
                geom = pb.GEOM_CYLINDER
                kw = {"radius": o.radius, "height": o.height}
                vkw = {"radius": o.radius, "length": o.height}
            else:  # capsule
                geom = pb.GEOM_CAPSULE
                kw = {"radius": o.radius, "height": o.height}
                vkw = {"radius": o.radius, "length": o.height}
            col = pb.createCollisionShape(geom, physicsClientId=c, **kw)
            vis = pb.createVisualShape(geom, rgbaColor=rgba, physicsClientId=c, **vkw)
            mass = max(0.02, 600.0 * _volume_m3(o))  # light plastic / cardboard density
            uid = pb.createMultiBody(
                mass, col, vis, basePosition=pos, baseOrientation=quat, physicsClientId=c
            )
        pb.changeDynamics(
            uid,
            -1,
            lateralFriction=0.8,
            rollingFriction=0.002,
            spinningFriction=0.002,
            physicsClientId=c,
        )
        return uid

    def replace_scene(self, scene: Scene, rig: RigConfig | None = None) -> None:
        """Swap the objects (and the lighting) for another scene's, keeping the client,
        the renderer and the arm: a study reuses one world across its trials.

        The devices' geometry must not change (a new world is needed for that).
        """
        rig = rig if rig is not None else scene.rig_config()
        same = (rig.kinect, rig.projector, rig.table_size_m, rig.arm_base_table, rig.sensors)
        if (
            same
            != (
                self.rig.kinect,
                self.rig.projector,
                self.rig.table_size_m,
                self.rig.arm_base_table,
                self.rig.sensors,
            )
            or rig.sensor_model != self.rig.sensor_model
        ):  # the devices hold their models
            raise ValueError("replace_scene: the rig's geometry differs; build a new SimWorld")
        for uid in self.object_uids:
            pb.removeBody(uid, physicsClientId=self.client)
        for j, q in zip(ARM_JOINTS, REST_Q):
            pb.resetJointState(self.arm_uid, j, q, physicsClientId=self.client)
        for j in FINGER_JOINTS:
            pb.resetJointState(self.arm_uid, j, FINGER_MAX_M, physicsClientId=self.client)
        self.hold_arm(self.arm_uid, REST_Q, FINGER_MAX_M)
        if rig.tablecloth != self.rig.tablecloth:
            for uid in self.cloth_uids:
                pb.removeBody(uid, physicsClientId=self.client)
            self.cloth_uids = self._build_cloth(rig)
        self.scene, self.rig = scene, rig
        self.object_uids = [self._spawn(o) for o in scene.objects]
        self.spawn_poses = [self.link_pose(u, -1) for u in self.object_uids]
        self.settle()
        self.scene_version += 1

    # -- simulation ---------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        for _ in range(n):
            pb.stepSimulation(physicsClientId=self.client)
            self.steps_total += 1
            for hook in self.step_hooks:
                hook()
        self.version += 1

    def settle(self, max_s: float = 3.0, tol_m_s: float = 2e-3) -> float:
        """Step until every object rests (speed below ``tol_m_s``); returns seconds used."""
        steps = 0
        while steps < max_s * PHYSICS_HZ:
            self.step(24)
            steps += 24
            speeds = [
                np.linalg.norm(pb.getBaseVelocity(u, physicsClientId=self.client)[0])
                for u in self.object_uids
            ]
            if steps >= 48 and (not speeds or max(speeds) < tol_m_s):
                break
        return steps / PHYSICS_HZ

    def close(self) -> None:
        if self.client >= 0:
            # the EGL plugin prints "Destroy EGL OpenGL window." on stdout when unloaded
            with quiet_fds():
                self.renderer.close()
                pb.disconnect(self.client)
            self.client = -1

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- poses the simulator knows (the rig's devices and the evaluators use them) ------
    def link_pose(self, uid: int, link: int) -> np.ndarray:
        """``T_table_link`` of a body's link (-1: the base)."""
        if link < 0:
            pos, orn = pb.getBasePositionAndOrientation(uid, physicsClientId=self.client)
        else:
            s = pb.getLinkState(
                uid, link, computeForwardKinematics=True, physicsClientId=self.client
            )
            pos, orn = s[4], s[5]
        R = np.reshape(pb.getMatrixFromQuaternion(orn), (3, 3))
        return make_T(R, pos)

    def _build_cloth(self, rig: RigConfig) -> list[int]:
        """The tablecloth's tiles (visual only, no collision: a printed cloth), or none.

        Stripes: tiles period/2 wide and one period long in every period along both axes;
        checks: period/2 squares on the two diagonals of every period cell; the grid turned
        by ``yaw_deg``, tiles kept whose centre is at least one period inside the table."""
        cloth = rig.tablecloth
        if cloth is None:
            return []
        c, p = self.client, cloth.period_m
        half = 0.5 * min(rig.table_size_m) - p
        a = np.radians(cloth.yaw_deg)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        n = int(np.ceil(half * 1.5 / p))
        cells = [(i * p, j * p) for i in range(-n, n + 1) for j in range(-n, n + 1)]
        if cloth.pattern == "stripes":
            size, offsets = (0.5 * p, p), [(0.0, 0.0)]
        else:
            size, offsets = (0.5 * p, 0.5 * p), [(0.0, 0.0), (0.5 * p, 0.5 * p)]
        mesh = _grid_obj("cloth-" + "-".join(f"{v:.3f}" for v in cloth.rgba), n=1)
        vis = pb.createVisualShape(
            pb.GEOM_MESH, fileName=mesh, meshScale=[size[0], size[1], 1.0],
            rgbaColor=list(cloth.rgba), physicsClientId=c,
        )  # fmt: skip
        orn = pb.getQuaternionFromEuler([0.0, 0.0, float(a)])
        uids = []
        for cx, cy in cells:
            for ox, oy in offsets:
                xy = R @ np.array([cx + ox, cy + oy])
                if np.all(np.abs(xy) <= half):
                    pos = [float(xy[0]), float(xy[1]), TABLECLOTH_LIFT_M]
                    body = pb.createMultiBody(
                        0, -1, vis, basePosition=pos, baseOrientation=orn, physicsClientId=c
                    )
                    uids.append(body)
        return uids

    def T_table_c(self) -> np.ndarray:
        return self.link_pose(self.arm_uid, HAND_LINK) @ wrist_camera_mount()


def _grid_obj(name: str, n: int = 8) -> str:
    """Path of a unit square sheet (z = 0, normal +z) of n x n quads, as an OBJ file.

    One file per use: PyBullet caches meshes by file name, colour included.
    """
    path = Path(tempfile.gettempdir()) / "camproj-assets" / f"sheet{n}-{name}.obj"
    if not path.exists():
        g = np.linspace(-0.5, 0.5, n + 1)
        lines = [f"v {x:.6f} {y:.6f} 0" for y in g for x in g] + ["vn 0 0 1"]
        for i in range(n):
            for j in range(n):
                a = i * (n + 1) + j + 1
                b, cc, d = a + 1, a + n + 1, a + n + 2
                lines += [f"f {a}//1 {b}//1 {d}//1", f"f {a}//1 {d}//1 {cc}//1"]
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text("\n".join(lines) + "\n")
        os.replace(tmp, path)  # atomic: parallel workers never read half a file
    return str(path)


def _volume_m3(o: ObjectSpec) -> float:
    if o.shape == "box":
        return float(np.prod(o.size))
    if o.shape == "sphere":
        return 4.0 / 3.0 * np.pi * o.radius**3
    if o.shape == "cylinder":
        return np.pi * o.radius**2 * o.height
    return np.pi * o.radius**2 * o.height + 4.0 / 3.0 * np.pi * o.radius**3
