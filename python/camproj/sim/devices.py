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
    ``(sensor_seed, k)``, so a trial is a pure function of its seeds.
    """

    def __init__(self, world: SimWorld, projector: SimProjector, sensor_seed: int = 0) -> None:
        self.world = world
        self.projector = projector
        self.intrinsics = world.rig.kinect.intrinsics
        self.model = KinectDepthModel()
        self.sensor_seed = sensor_seed
        self.frames_taken = 0

    def capture(self) -> RGBDFrame:
        T = self.world.rig.kinect.T_table_view
        view = self.world.renderer.render(T, self.intrinsics)
        rgb, _ = self.projector.light.composite(view, T, self.intrinsics, self.projector.bitmap)
        rng = np.random.default_rng([self.sensor_seed, self.frames_taken])
        self.frames_taken += 1
        depth = self.model.apply(view.depth_m, rng)
        return RGBDFrame(rgb=rgb, depth_m=depth, intrinsics=self.intrinsics)


class SimWristCamera:
    """Colour camera on the arm's hand (mount: :func:`camproj.sim.world.wrist_camera_mount`)."""

    def __init__(self, world: SimWorld, projector: SimProjector) -> None:
        self.world = world
        self.projector = projector
        w, h = world.rig.wrist_camera_px
        self.intrinsics = Intrinsics.from_hfov(w, h, world.rig.wrist_camera_hfov_deg)

    def capture(self) -> np.ndarray:
        T = self.world.T_table_c()
        view = self.world.renderer.render(T, self.intrinsics)
        rgb, _ = self.projector.light.composite(view, T, self.intrinsics, self.projector.bitmap)
        return rgb


class SimArm:
    """The 7-dof Panda with its two-finger gripper, driven by joint velocities."""

    n_joints = len(ARM_JOINTS)

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self.uid = world.arm_uid
        c = world.client
        info = [pb.getJointInfo(self.uid, j, physicsClientId=c) for j in ARM_JOINTS]
        self.lower_rad = np.array([i[8] for i in info])
        self.upper_rad = np.array([i[9] for i in info])
        self.max_velocity_rad_s = np.array([i[11] for i in info])
        self._finger_m = FINGER_MAX_M

    def joint_positions(self) -> np.ndarray:
        s = pb.getJointStates(self.uid, list(ARM_JOINTS), physicsClientId=self.world.client)
        return np.array([x[0] for x in s])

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
        q = self.joint_positions()
        for k in range(1, n + 1):
            target = np.clip(q + qdot * k / PHYSICS_HZ, self.lower_rad, self.upper_rad)
            self.world.hold_arm(self.uid, target, self._finger_m, qdot)
            self.world.step(1)

    def stop(self) -> None:
        self.world.hold_arm(self.uid, self.joint_positions(), self._finger_m)

    def move_to(self, q_rad: np.ndarray, settle_steps: int = 30) -> None:
        """Go to joint configuration ``q_rad`` (clipped to the limits) and hold there.

        The simulator places the arm (a joint-space move whose path is not of interest,
        as for calibration poses) and lets the controllers settle.
        """
        q = np.clip(np.asarray(q_rad, dtype=float), self.lower_rad, self.upper_rad)
        self._set_joints(q)
        self.world.hold_arm(self.uid, q, self._finger_m)
        self.world.step(settle_steps)

    def hand_pose(self) -> np.ndarray:
        """Forward kinematics from the encoders: the hand (end-effector) pose in the
        arm's reference frame (here the table frame the arm is mounted in)."""
        return self.world.link_pose(self.uid, HAND_LINK)

    def start_pose_candidates(self, eye_offset_m: tuple = (0.0, 0.02, 0.65)) -> list[np.ndarray]:
        """Start configurations for grasping (set-up poses of the rig, like taught home
        poses): the wrist camera ``eye_offset_m`` from the workspace centre, looking at
        it, turned about its axis in 30° steps; those within the joint limits, the ones
        leaving the joints the most range first. Inverse kinematics of the arm's model,
        computed once."""
        if getattr(self, "_starts", None) is None:
            q_before = self.joint_positions()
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
            self._set_joints(q_before)
        return [q.copy() for q in self._starts]

    def _set_joints(self, q: np.ndarray) -> None:
        for j, qj in zip(ARM_JOINTS, q):
            pb.resetJointState(self.uid, j, float(qj), physicsClientId=self.world.client)

    def _solve_ik(self, T_a_e: np.ndarray, **options: object) -> np.ndarray | None:
        """One inverse-kinematics solve from the present joints (PyBullet's, with
        ``options``); the solution if it lies within the joint limits and its forward
        kinematics reaches ``T_a_e`` within 5 mm and 1° (the joints are left there),
        else None (the joints untouched when out of limits)."""
        q = np.array(
            pb.calculateInverseKinematics(
                self.uid, HAND_LINK, T_a_e[:3, 3].tolist(), list(quat_from_R(T_a_e[:3, :3])),
                physicsClientId=self.world.client, **options,
            )[:7]
        )  # fmt: skip
        if np.any(q < self.lower_rad) or np.any(q > self.upper_rad):
            return None
        self._set_joints(q)
        got = self.hand_pose()
        close = np.linalg.norm(got[:3, 3] - T_a_e[:3, 3]) <= 0.005
        return q if close and rotation_angle_deg(got[:3, :3].T @ T_a_e[:3, :3]) <= 1.0 else None

    def inverse_kinematics(
        self, T_a_e: np.ndarray, seeds: list[np.ndarray] | None = None, roomiest: bool = False
    ) -> np.ndarray | None:
        """Joint angles reaching hand pose ``T_a_e`` (frame of :meth:`hand_pose`) within
        5 mm and 1° and inside the joint limits, or None; the arm's own model, iterated
        from each of ``seeds`` (default: the present configuration and a mid-range one):
        the first solution found, or with ``roomiest`` the one whose joints are farthest
        from their limits (relative to their ranges). The arm does not move."""
        q_before = self.joint_positions()
        mid = 0.5 * (self.lower_rad + self.upper_rad)
        best, best_margin = None, -np.inf
        for seed in seeds if seeds is not None else [q_before, mid]:
            self._set_joints(seed)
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
        self._set_joints(q_before)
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
        q = list(self.joint_positions()) + [self._finger_m, self._finger_m]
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
        arm = self.arm
        return inv_T(arm.hand_pose()) @ arm.world.link_pose(arm.uid, TCP_LINK)

    def set_opening(self, opening_m: float) -> None:
        arm = self.arm
        arm._finger_m = float(np.clip(opening_m / 2.0, 0.0, FINGER_MAX_M))
        arm.world.hold_arm(arm.uid, arm.joint_positions(), arm._finger_m)

    def opening_m(self) -> float:
        arm = self.arm
        s = pb.getJointStates(arm.uid, list(FINGER_JOINTS), physicsClientId=arm.world.client)
        return float(s[0][0] + s[1][0])

    def finger_links(self) -> set[int]:
        """The gripper's finger links (a grasp touches only these)."""
        return set(FINGER_JOINTS)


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
