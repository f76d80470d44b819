"""Simulated devices implementing the interfaces of :mod:`camproj.rig`.

Each gives only what its hardware would: colour and noisy depth from the Kinect, colour
from the wrist camera, the bitmap the system chose for the projector, joint encoders
from the arm. Poses and masks stay in :mod:`camproj.sim.truth`.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from camproj.frames import inv_T, look_at, quat_from_R, rotation_angle_deg
from camproj.rig.protocols import Intrinsics, RGBDFrame
from camproj.sim.depth_model import KinectDepthModel
from camproj.sim.light import ProjectorLight
from camproj.sim.sensors import (
    STREAM_ENCODERS,
    STREAM_KINECT_RGB,
    STREAM_WRIST,
    ColourSensor,
    JointTracker,
    motion_blur,
)
from camproj.sim.world import (
    ARM_JOINTS,
    FINGER_JOINTS,
    FINGER_MAX_M,
    HAND_LINK,
    PHYSICS_HZ,
    TCP_LINK,
    SimWorld,
    wrist_camera_mount,
)


def as_bitmap(image: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Validate a projector image: (H, W) or (H, W, 3) uint8 at the projector's size."""
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise TypeError(f"projector bitmap: expected dtype uint8, got {a.dtype}")
    if a.ndim == 3 and a.shape[2] == 4:
        a = a[:, :, :3]
    if (
        a.shape[:2] != (intr.height, intr.width)
        or a.ndim not in (2, 3)
        or (a.ndim == 3 and a.shape[2] != 3)
    ):
        raise ValueError(
            f"projector bitmap: expected shape ({intr.height}, {intr.width}) or "
            f"({intr.height}, {intr.width}, 3), got {a.shape}"
        )
    return np.ascontiguousarray(a)


class SimProjector:
    """The DLP projector: shows a bitmap; its light reaches the cameras' views."""

    def __init__(self, world: SimWorld) -> None:
        self.intrinsics = world.rig.projector.intrinsics
        self._bitmap = np.zeros((self.intrinsics.height, self.intrinsics.width), dtype=np.uint8)
        self.light = ProjectorLight(world)

    def show(self, bitmap: np.ndarray) -> None:
        self._bitmap = as_bitmap(bitmap, self.intrinsics).copy()

    def blank(self) -> None:
        self._bitmap = np.zeros((self.intrinsics.height, self.intrinsics.width), dtype=np.uint8)

    @property
    def bitmap(self) -> np.ndarray:
        return self._bitmap


class SimKinect:
    """Kinect-like RGB-D camera: registered colour and depth, depth with sensor defects.

    ``sensor_seed`` seeds the depth noise; frame k of a run draws from the stream
    ``(sensor_seed, k)`` (the colour noise from ``(sensor_seed, 1, k)``), so a trial is
    a pure function of its seeds. In realistic mode the colour image has the RGB
    camera's noise, drift and lens distortion (:mod:`camproj.sim.sensors`), and the
    depth, registered to it, goes through the same distortion. ``intrinsics`` are the
    pinhole part (the distortion is what calibration estimates).
    """

    def __init__(self, world: SimWorld, projector: SimProjector, sensor_seed: int = 0) -> None:
        self.world = world
        self.projector = projector
        self.intrinsics = world.rig.kinect.intrinsics
        self.model = KinectDepthModel()
        self.sensor_seed = sensor_seed
        self.frames_taken = 0
        rig = world.rig
        self.colour = (
            ColourSensor(rig.sensor_model.kinect_rgb, self.intrinsics) if rig.realistic else None
        )

    fault = None  # a filter of every frame (camproj.sim.faults), None: none

    def capture(self) -> RGBDFrame:
        frame = self._capture()
        return frame if self.fault is None else self.fault(frame)

    def capture_depth(self) -> np.ndarray:
        """The depth of one frame alone: ``capture().depth_m``, the same numbers (the
        same depth render, noise stream and lens), for a consumer that reads no colour
        (the safety monitor's Kinect watch during the servo), without the colour and
        segmentation passes, the projector's light and the colour camera's model
        (docs/grasping.md, "Throughput"). It counts as a frame. With a fault filter set
        the whole frame is taken and filtered, as :meth:`capture` does."""
        if self.fault is not None:
            return self.capture().depth_m
        T = self.world.rig.kinect.T_table_view
        depth = self._sensed_depth(self.world.renderer.render_depth(T, self.intrinsics))
        self.frames_taken += 1
        return depth

    def _sensed_depth(self, depth_m: np.ndarray) -> np.ndarray:
        """The render's depth through the sensor's defects (this frame's stream) and,
        in realistic mode, the lens the colour image has."""
        rng = np.random.default_rng([self.sensor_seed, self.frames_taken])
        depth = self.model.apply(depth_m, rng)
        return depth if self.colour is None else self.colour.distort(depth, nearest=True)

    def _capture(self) -> RGBDFrame:
        T = self.world.rig.kinect.T_table_view
        view = self.world.renderer.render(T, self.intrinsics)
        rgb, _ = self.projector.light.composite(view, T, self.intrinsics, self.projector.bitmap)
        depth = self._sensed_depth(view.depth_m)
        if self.colour is not None:
            crng = np.random.default_rng([self.sensor_seed, STREAM_KINECT_RGB, self.frames_taken])
            rgb = self.colour.expose(self.colour.distort(rgb), crng)
        self.frames_taken += 1
        return RGBDFrame(rgb=rgb, depth_m=depth, intrinsics=self.intrinsics)


class SimWristCamera:
    """Colour camera on the arm's hand (mount: :func:`camproj.sim.world.wrist_camera_mount`).

    In realistic mode the image returned was exposed ``latency_s`` ago (one control
    period: the image used at servo step k was taken at step k-1), is blurred by the
    camera's motion over the exposure (:func:`camproj.sim.sensors.motion_blur`, the
    image motion of the scene point at the view's centre), distorted by the lens and
    noisy (:class:`camproj.sim.sensors.ColourSensor`; frame k draws from
    ``(sensor_seed, 2, k)``). The camera's past poses come from a history recorded at
    every physics step.
    """

    def __init__(self, world: SimWorld, projector: SimProjector, sensor_seed: int = 0) -> None:
        self.world = world
        self.projector = projector
        w, h = world.rig.wrist_camera_px
        self.intrinsics = Intrinsics.from_hfov(w, h, world.rig.wrist_camera_hfov_deg)
        self.sensor_seed = sensor_seed
        self.frames_taken = 0
        rig = world.rig
        self.colour = None
        if rig.realistic:
            self.colour = ColourSensor(rig.sensor_model.wrist, self.intrinsics)
            self._history: dict[int, np.ndarray] = {}
            world.step_hooks.append(self._record_pose)

    def _record_pose(self) -> None:
        t = self.world.steps_total
        self._history[t] = self.world.T_table_c()
        keep = int(round((self.colour.model.latency_s + self.colour.model.exposure_s) * PHYSICS_HZ))
        self._history.pop(t - keep - 2, None)

    def _pose_at(self, step: int) -> np.ndarray:
        """The camera's pose at physics step ``step`` (the nearest recorded one before
        it; the present pose when the history does not reach back, e.g. after a reset)."""
        older = [k for k in self._history if k <= step]
        if not older:
            return self.world.T_table_c()
        return self._history[max(older)]

    fault = None  # a filter of every image (camproj.sim.faults), None: none

    def capture(self) -> np.ndarray:
        img = self._capture()
        return img if self.fault is None else self.fault(img)

    def _capture(self) -> np.ndarray:
        if self.colour is None:
            T = self.world.T_table_c()
            view = self.world.renderer.render(T, self.intrinsics)
            rgb, _ = self.projector.light.composite(view, T, self.intrinsics, self.projector.bitmap)
            return rgb
        m = self.colour.model
        now = self.world.steps_total
        self._history[now] = self.world.T_table_c()  # joints reset without a step
        t_mid = now - int(round(m.latency_s * PHYSICS_HZ))
        half = int(round(0.5 * m.exposure_s * PHYSICS_HZ))
        T = self._pose_at(t_mid)
        view = self.world.renderer.render(T, self.intrinsics)
        rgb, _ = self.projector.light.composite(view, T, self.intrinsics, self.projector.bitmap)
        rgb = motion_blur(rgb, self._image_motion_px(view.depth_m, t_mid - half, t_mid + half))
        rng = np.random.default_rng([self.sensor_seed, STREAM_WRIST, self.frames_taken])
        self.frames_taken += 1
        return self.colour.expose(self.colour.distort(rgb), rng)

    def _image_motion_px(self, depth_m: np.ndarray, t0: int, t1: int) -> np.ndarray:
        """Image displacement (px) over steps ``t0..t1`` of the scene point seen at the
        centre of the view (at the median depth of the central quarter)."""
        T0, T1 = self._pose_at(t0), self._pose_at(t1)
        if np.allclose(T0, T1):
            return np.zeros(2)
        h, w = depth_m.shape
        centre = depth_m[h * 3 // 8 : h * 5 // 8, w * 3 // 8 : w * 5 // 8]
        z = float(np.median(centre[centre > 0])) if np.any(centre > 0) else 0.5
        K = self.intrinsics.K
        X_c = np.array([0.0, 0.0, z, 1.0])  # on the optical axis: pixel (cx, cy)
        T_mid = self._pose_at((t0 + t1) // 2)
        X = T_mid @ X_c
        uv = []
        for Ti in (T0, T1):
            p = inv_T(Ti) @ X
            uv.append(K[:2, :2] @ (p[:2] / p[2]) + K[:2, 2])
        return uv[1] - uv[0]


# Franka Emika Panda data sheet: joint acceleration limits, rad/s^2 (the rate limits come
# from the URDF: 2.175 rad/s for joints 1-4, 2.61 rad/s for 5-7)
PANDA_MAX_ACCELERATION_RAD_S2 = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])


def synchronised_trapezoid(
    dq: np.ndarray, v_max: np.ndarray, a_max: np.ndarray
) -> tuple[float, float, float]:
    """The fastest straight joint-space motion by ``dq`` within per-joint rate and
    acceleration limits: all joints follow one path parameter s in [0, 1] with a
    trapezoidal (or, for short moves, triangular) rate profile, so they start and stop
    together. Returns (peak ṡ in 1/s, s̈ in 1/s², duration in s).

    References: L. Biagiotti, C. Melchiorri, *Trajectory Planning for Automatic
    Machines and Robots*, Springer 2008, Sec. 3.2.2 (trapezoidal velocity profile) and
    Sec. 5.1 (synchronisation of multi-axis motions).
    """
    d = np.abs(np.asarray(dq, dtype=float))
    if not np.any(d > 1e-9):
        return 0.0, 0.0, 0.0
    V = float(np.min(v_max[d > 1e-9] / d[d > 1e-9]))
    A = float(np.min(a_max[d > 1e-9] / d[d > 1e-9]))
    if V * V / A >= 1.0:  # never reaches the peak rate: triangular
        V = float(np.sqrt(A))
        return V, A, 2.0 / V
    return V, A, 1.0 / V + V / A


def trapezoid_s(t: float, V: float, A: float, T: float) -> tuple[float, float]:
    """(s, ṡ) at time ``t`` of the profile of :func:`synchronised_trapezoid`."""
    if T <= 0.0 or t >= T:
        return 1.0, 0.0
    ta = V / A
    if t < ta:
        return 0.5 * A * t * t, A * t
    if t > T - ta:
        r = T - t
        return 1.0 - 0.5 * A * r * r, A * r
    return 0.5 * A * ta * ta + V * (t - ta), V


class _KinematicModel:
    """The arm's kinematic model apart from the simulated arm: the same URDF at the same
    mounting in a physics client of its own, so inverse kinematics moves the model's
    joints and never the arm's (the arm moves only through its controllers)."""

    def __init__(self, world: SimWorld, arm_uid: int) -> None:
        import weakref

        import pybullet_data

        self.client = pb.connect(pb.DIRECT)
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        # the mounting as the world loads the arm (the base's reported position is its
        # inertial frame's, not the URDF link frame loadURDF takes)
        yaw = np.radians(world.rig.arm_base_yaw_deg)
        self.uid = pb.loadURDF(
            "franka_panda/panda.urdf", list(world.rig.arm_base_table),
            pb.getQuaternionFromEuler([0, 0, yaw]), useFixedBase=True, physicsClientId=self.client,
        )  # fmt: skip
        weakref.finalize(self, _disconnect, self.client)

    def set_joints(self, q: np.ndarray) -> None:
        for j, qj in zip(ARM_JOINTS, q):
            pb.resetJointState(self.uid, j, float(qj), physicsClientId=self.client)

    def hand_pose(self) -> np.ndarray:
        st = pb.getLinkState(self.uid, HAND_LINK, computeForwardKinematics=True,
                             physicsClientId=self.client)  # fmt: skip
        R = np.reshape(pb.getMatrixFromQuaternion(st[5]), (3, 3))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, st[4]
        return T


def _disconnect(client: int) -> None:
    try:
        pb.disconnect(client)
    except pb.error:  # already gone with the process's other clients
        pass


class SimArm:
    """The 7-dof Panda with its two-finger gripper, driven by joint velocities."""

    n_joints = len(ARM_JOINTS)
    max_acceleration_rad_s2 = PANDA_MAX_ACCELERATION_RAD_S2

    def __init__(self, world: SimWorld, sensor_seed: int = 0) -> None:
        self.world = world
        self.uid = world.arm_uid
        c = world.client
        info = [pb.getJointInfo(self.uid, j, physicsClientId=c) for j in ARM_JOINTS]
        self.lower_rad = np.array([i[8] for i in info])
        self.upper_rad = np.array([i[9] for i in info])
        self.max_velocity_rad_s = np.array([i[11] for i in info])
        self._finger_m = FINGER_MAX_M
        self._model = _KinematicModel(world, self.uid)
        # realistic mode (camproj.sim.sensors.ArmModel): encoder noise, the controller's
        # kinematic model off by fixed joint offsets, lagged and limited joint tracking
        rig = world.rig
        self.realistic = rig.realistic
        self.sensor_seed = sensor_seed
        self._reads = 0
        self._offsets = np.zeros(self.n_joints)
        if self.realistic:
            model = rig.sensor_model.arm
            self._offsets = model.joint_offsets_rad(model.rig_seed, self.n_joints)
            self._tracker = JointTracker(model)
            self._last_command_step = -1

    def _q_true(self) -> np.ndarray:
        s = pb.getJointStates(self.uid, list(ARM_JOINTS), physicsClientId=self.world.client)
        return np.array([x[0] for x in s])

    fault = None  # a filter of every encoder reading (camproj.sim.faults), None: none

    def joint_positions(self) -> np.ndarray:
        """The encoders (rad): in realistic mode with their noise."""
        q = self._joint_positions()
        return q if self.fault is None else self.fault(q)

    def _joint_positions(self) -> np.ndarray:
        q = self._q_true()
        if not self.realistic:
            return q
        rng = np.random.default_rng([self.sensor_seed, STREAM_ENCODERS, self._reads])
        self._reads += 1
        return q + self.world.rig.sensor_model.arm.encoder_noise_rad * rng.standard_normal(len(q))

    def _model_hand_pose(self, q_rad: np.ndarray) -> np.ndarray:
        """The hand's pose by the controller's kinematic model at encoder angles ``q_rad``:
        the true kinematics at ``q_rad + offsets``, on the model's own copy of the arm
        (:class:`_KinematicModel`: the simulated arm is never moved to compute it)."""
        self._model.set_joints(np.asarray(q_rad) + self._offsets)
        return self._model.hand_pose()

    def joint_velocities(self) -> np.ndarray:
        s = pb.getJointStates(self.uid, list(ARM_JOINTS), physicsClientId=self.world.client)
        return np.array([x[1] for x in s])

    def command_joint_velocities(self, qdot_rad_s: np.ndarray, dt_s: float) -> None:
        """Integrate ``qdot_rad_s`` (clipped to the joint's rate limits) for ``dt_s`` seconds.

        The servo tracks the integrated joint positions with PyBullet's position control,
        which holds the arm against gravity like the real robot's joint controllers.
        """
        qdot = np.clip(
            np.asarray(qdot_rad_s, dtype=float), -self.max_velocity_rad_s, self.max_velocity_rad_s
        )
        if qdot.shape != (self.n_joints,):
            raise ValueError(f"qdot_rad_s: expected shape ({self.n_joints},), got {qdot.shape}")
        n = max(1, int(round(dt_s * PHYSICS_HZ)))
        if self.realistic:
            self._track_velocity(qdot, n)
            return
        q = self.joint_positions()
        for k in range(1, n + 1):
            target = np.clip(q + qdot * k / PHYSICS_HZ, self.lower_rad, self.upper_rad)
            self.world.hold_arm(self.uid, target, self._finger_m, qdot)
            self.world.step(1)

    def _track_velocity(self, qdot: np.ndarray, n: int) -> None:
        """Realistic mode: ``n`` physics steps in which the joints' velocity follows
        ``qdot`` with the first-order lag and the Panda's velocity, acceleration and jerk
        limits (:class:`camproj.sim.sensors.JointTracker`). The tracker's state carries
        over between consecutive commands and restarts from rest after anything else
        moved the arm (a ``move_to``, a wait)."""
        if self._last_command_step != self.world.steps_total:
            self._tracker.reset()
        target = self._q_true()
        for _ in range(n):
            v = self._tracker.step(qdot, 1.0 / PHYSICS_HZ)
            target = np.clip(target + v / PHYSICS_HZ, self.lower_rad, self.upper_rad)
            self.world.hold_arm(self.uid, target, self._finger_m, v)
            self.world.step(1)
        self._last_command_step = self.world.steps_total

    def stop(self) -> None:
        if self.realistic:
            self._tracker.reset()
        self.world.hold_arm(self.uid, self._q_true(), self._finger_m)

    def move_to(
        self, q_rad: np.ndarray, speed_fraction: float = 1.0, settle_steps: int = 30
    ) -> None:
        """Go to joint configuration ``q_rad`` (clipped to the limits) and hold there.

        A straight joint-space motion with the synchronised trapezoidal profile of
        :func:`synchronised_trapezoid` at ``speed_fraction`` of the joint rate and
        acceleration limits, its positions and rates fed to the joint controllers at
        every physics step (the physics moves the arm, nothing places it), then
        ``settle_steps`` physics steps holding the goal.
        """
        q1 = np.clip(np.asarray(q_rad, dtype=float), self.lower_rad, self.upper_rad)
        q0 = self.joint_positions()
        f = float(np.clip(speed_fraction, 1e-3, 1.0))
        V, A, T = synchronised_trapezoid(
            q1 - q0, f * self.max_velocity_rad_s, f * self.max_acceleration_rad_s2
        )
        for k in range(1, int(np.ceil(T * PHYSICS_HZ)) + 1):
            s, sd = trapezoid_s(k / PHYSICS_HZ, V, A, T)
            self.world.hold_arm(self.uid, q0 + s * (q1 - q0), self._finger_m, sd * (q1 - q0))
            self.world.step(1)
        self.world.hold_arm(self.uid, q1, self._finger_m)
        self.world.step(settle_steps)

    def reset_to(self, q_rad: np.ndarray, settle_steps: int = 30) -> None:
        """Trial set-up only: put the arm at ``q_rad`` (clipped to the limits) at rest,
        without a motion (PyBullet's joint reset), and hold it there. Nothing after a
        trial's start calls it: every later motion is :meth:`move_to` or
        :meth:`command_joint_velocities`."""
        q = np.clip(np.asarray(q_rad, dtype=float), self.lower_rad, self.upper_rad)
        self._set_joints(q)  # positions set, rates zeroed
        self.world.hold_arm(self.uid, q, self._finger_m)
        self.world.step(settle_steps)

    def hand_pose(self) -> np.ndarray:
        """Forward kinematics from the encoders: the hand (end-effector) pose in the
        arm's reference frame (here the table frame the arm is mounted in). In realistic
        mode the encoders are noisy and the model's joint zeros are off (not the true
        pose: that is in :class:`camproj.sim.truth.SimTruth`)."""
        if self.realistic:
            return self._model_hand_pose(self.joint_positions())
        return self.world.link_pose(self.uid, HAND_LINK)

    def start_pose_candidates(self, eye_offset_m: tuple = (0.0, 0.02, 0.65)) -> list[np.ndarray]:
        """Start configurations for grasping (set-up poses of the rig, like taught home
        poses): the wrist camera ``eye_offset_m`` from the workspace centre, looking at
        it, turned about its axis in 30° steps; those within the joint limits, the ones
        leaving the joints the most range first. Inverse kinematics of the arm's model,
        computed once."""
        if getattr(self, "_starts", None) is None:
            self._model.set_joints(self.joint_positions() + self._offsets)
            rig = self.world.rig
            centre = np.array([np.mean(rig.workspace_x_m), np.mean(rig.workspace_y_m), 0.0])
            scored = []
            for a in np.radians(np.arange(0, 360, 30)):
                up = (np.sin(a), np.cos(a), 0.0)
                T_a_c = look_at(centre + np.asarray(eye_offset_m), centre, up=up)
                T_a_e = T_a_c @ inv_T(wrist_camera_mount())
                q = self._solve_ik(T_a_e, maxNumIterations=300)
                if q is None:
                    continue
                scored.append((self.limit_margin(q), q))
            scored.sort(key=lambda m_q: -m_q[0])
            self._starts = [q for _, q in scored] or [np.zeros(7)]
        return [q.copy() for q in self._starts]

    def _set_joints(self, q: np.ndarray) -> None:
        for j, qj in zip(ARM_JOINTS, q):
            pb.resetJointState(self.uid, j, float(qj), physicsClientId=self.world.client)

    def _solve_ik(self, T_a_e: np.ndarray, **options: object) -> np.ndarray | None:
        """One inverse-kinematics solve of the arm's model from the model's present joints
        (PyBullet's, with ``options``); the solution if it lies within the joint limits
        and its forward kinematics reaches ``T_a_e`` within 5 mm and 1° (the model's
        joints are left there), else None. The arm itself does not move."""
        m = self._model
        q = np.array(
            pb.calculateInverseKinematics(
                m.uid, HAND_LINK, T_a_e[:3, 3].tolist(), list(quat_from_R(T_a_e[:3, :3])),
                physicsClientId=m.client, **options,
            )[:7]
        )  # fmt: skip
        if np.any(q < self.lower_rad) or np.any(q > self.upper_rad):
            return None
        m.set_joints(q)
        got = m.hand_pose()  # the controller's model: true kinematics at q (= encoders + offsets)
        close = np.linalg.norm(got[:3, 3] - T_a_e[:3, 3]) <= 0.005
        q = q - self._offsets  # in the encoders' angles (zero offsets in ideal mode)
        return q if close and rotation_angle_deg(got[:3, :3].T @ T_a_e[:3, :3]) <= 1.0 else None

    def inverse_kinematics(
        self, T_a_e: np.ndarray, seeds: list[np.ndarray] | None = None, roomiest: bool = False
    ) -> np.ndarray | None:
        """Joint angles reaching hand pose ``T_a_e`` (frame of :meth:`hand_pose`) within
        5 mm and 1° and inside the joint limits, or None; the arm's own model, iterated
        from each of ``seeds`` (default: the present configuration and a mid-range one):
        the first solution found, or with ``roomiest`` the one whose joints are farthest
        from their limits (relative to their ranges). The arm does not move."""
        q_before = self.joint_positions()  # the encoders: the controller knows no more
        mid = 0.5 * (self.lower_rad + self.upper_rad)
        best, best_margin = None, -np.inf
        for seed in seeds if seeds is not None else [q_before, mid]:
            self._model.set_joints(np.asarray(seed) + self._offsets)
            found = self._solve_ik(
                T_a_e, lowerLimits=self.lower_rad.tolist(), upperLimits=self.upper_rad.tolist(),
                jointRanges=(self.upper_rad - self.lower_rad).tolist(), restPoses=list(mid),
                maxNumIterations=400,
            )  # fmt: skip
            if found is None:
                continue
            margin = self.limit_margin(found)
            if margin > best_margin:
                best, best_margin = found, margin
            if not roomiest:
                break
        return best

    def limit_margin(self, q: np.ndarray) -> float:
        """The smallest distance of a joint of ``q`` to its limits, as a fraction of its
        range."""
        span = self.upper_rad - self.lower_rad
        return float(np.min(np.minimum(q - self.lower_rad, self.upper_rad - q) / span))

    def ik_seeds(self, n: int = 24) -> list[np.ndarray]:
        """``n`` configurations spread over the joint ranges (a fixed draw): starting
        points for :meth:`inverse_kinematics` where the present pose's branch fails."""
        rng = np.random.default_rng(7)
        return [rng.uniform(self.lower_rad, self.upper_rad) for _ in range(n)]

    def jacobian(self) -> np.ndarray:
        """(6, 7) geometric Jacobian of the hand frame's origin (linear; angular) in the
        frame of :meth:`hand_pose`, from the encoders and the arm's model."""
        q = list(self.joint_positions() + self._offsets) + [self._finger_m, self._finger_m]
        zeros = [0.0] * len(q)
        # The point is given as [0, 0, 0]: for this PyBullet (3.2.x) the Jacobian's point
        # is in the link frame, whatever the docs say about the centre of mass (checked
        # against finite differences of the forward kinematics in tests/test_sim_rig.py)
        lin, ang = pb.calculateJacobian(
            self.uid, HAND_LINK, [0.0, 0.0, 0.0], q, zeros, zeros,
            physicsClientId=self.world.client,
        )  # fmt: skip
        # PyBullet gives it in the arm's base frame; hand_pose is in the frame the arm is
        # mounted in: turn by the mounting (part of the installation, like the base pose
        # a real arm's controller is configured with)
        _, orn = pb.getBasePositionAndOrientation(self.uid, physicsClientId=self.world.client)
        R = np.reshape(pb.getMatrixFromQuaternion(orn), (3, 3))
        return np.vstack([R @ np.asarray(lin)[:, :7], R @ np.asarray(ang)[:, :7]])

    def contact_links(self) -> set[int]:
        """The arm's links touching anything but the arm itself: the simulated contact
        sensing (a real arm's external-torque estimate or skin tells where it is
        touched, not what touches it)."""
        pts = pb.getContactPoints(bodyA=self.uid, physicsClientId=self.world.client)
        return {int(p[3]) for p in pts if p[2] != self.uid}


class SimGripper:
    """The Panda's two-finger gripper on :class:`SimArm`'s hand (the fingers are joints
    of the arm's model, held by the same controllers)."""

    max_opening_m = 2 * FINGER_MAX_M

    def __init__(self, arm: SimArm) -> None:
        self.arm = arm

    def tool_in_hand(self) -> np.ndarray:
        """``T_e_t``: the tool frame (between the fingertips) in the hand frame, from the
        gripper's model (the URDF's fixed joints; seed Sec. 4.2, "via a CAD model")."""
        arm = self.arm  # fixed joints: the same at any joint angles, model or true
        return inv_T(arm.world.link_pose(arm.uid, HAND_LINK)) @ arm.world.link_pose(
            arm.uid, TCP_LINK
        )

    def set_opening(self, opening_m: float) -> None:
        arm = self.arm
        arm._finger_m = float(np.clip(opening_m / 2.0, 0.0, FINGER_MAX_M))
        arm.world.hold_arm(arm.uid, arm._q_true(), arm._finger_m)

    def opening_m(self) -> float:
        arm = self.arm
        s = pb.getJointStates(arm.uid, list(FINGER_JOINTS), physicsClientId=arm.world.client)
        return float(s[0][0] + s[1][0])

    def finger_links(self) -> set[int]:
        """The gripper's finger links (a grasp touches only these)."""
        return set(FINGER_JOINTS)

    # -- tactile sensing (the optional TactileGripper protocol) ---------------------------
    tactile_noise_n = 0.05  # standard deviation of each finger's force reading

    def finger_forces_n(self) -> np.ndarray:
        """(2,) contact force on each finger, newtons: the sum of PyBullet's contact
        normal forces on the finger link against anything but the arm, plus seeded
        Gaussian noise (``tactile_noise_n``), clipped at 0. A force, not what touched."""
        arm = self.arm
        c = arm.world.client
        rng = getattr(self, "_tactile_rng", None)
        if rng is None:
            rng = self._tactile_rng = np.random.default_rng([arm.world.scene.seed, 17])
        out = np.zeros(2)
        for i, link in enumerate(FINGER_JOINTS):
            pts = pb.getContactPoints(bodyA=arm.uid, linkIndexA=link, physicsClientId=c)
            out[i] = sum(p[9] for p in pts if p[2] != arm.uid)
        return np.clip(out + rng.normal(0.0, self.tactile_noise_n, 2), 0.0, None)

    def set_force_limit_n(self, force_n: float) -> None:
        """The largest force each finger's drive applies, newtons (the grip force of a
        closed grasp; 20 N by default)."""
        if not (np.isfinite(force_n) and force_n > 0):
            raise ValueError(f"force_n: must be > 0, got {force_n}")
        arm = self.arm
        arm.world.finger_force_n = float(force_n)
        arm.world.hold_arm(arm.uid, arm.joint_positions(), arm._finger_m)


class SimStereoCamera:
    """A stereo pair on the arm's hand (seed 003 §IV: narrow baseline, grey, 320 x 240):
    renders the left and right views at the true mount and extrinsics; reports only the
    nominal ones (``T_e_l``, ``T_l_r``), as a calibration would."""

    def __init__(
        self, renderer: object, T_w_e_fn: object, intrinsics: Intrinsics,
        true_T_e_l: np.ndarray, true_T_l_r: np.ndarray, *, nominal_T_e_l: np.ndarray,
        nominal_T_l_r: np.ndarray,
    ) -> None:  # fmt: skip
        self.renderer = renderer
        self._T_w_e = T_w_e_fn
        self.intrinsics = intrinsics
        self._T_e_l, self._T_l_r = true_T_e_l, true_T_l_r
        self.T_e_l, self.T_l_r = nominal_T_e_l, nominal_T_l_r
        self.frames_taken = 0

    def true_T_w_l(self) -> np.ndarray:
        return self._T_w_e() @ self._T_e_l

    def capture(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) grey uint8 images."""
        T_l = self.true_T_w_l()
        out = []
        for T in (T_l, T_l @ self._T_l_r):
            rgb = self.renderer.render(T, self.intrinsics).rgb
            out.append(np.ascontiguousarray(rgb.mean(axis=2).round().astype(np.uint8)))
        self.frames_taken += 1
        return out[0], out[1]
