"""The protocols a rig implements: what the system may use of its hardware, and nothing
more (seed Sec. 2.1's camera and projector models, Sec. 4.1's arm, camera and gripper).

A rig is a Kinect-class RGB-D camera (frame ``w``, the seed's world frame), a DLP
projector (``p``), a colour camera on the arm's wrist (``c``), an arm (its reference
frame ``a``, its hand ``e``), a two-finger gripper (the tool frame ``t`` between the
fingertips) and the installation they stand in (the table, the person's hand-over
point). The simulated rig (:class:`camproj.sim.rig.SimRig`), recorded data
(:mod:`camproj.recorded`) and, later, a real rig implement these; domain code types
its parameters with them and uses no other member. Frames and the ``T_a_b`` notation:
``docs/frames.md``. Simulator ground truth is not part of a rig: it is the separate
:class:`camproj.rig.truth.Truth`, read by :mod:`camproj.eval` alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels (seed Sec. 2.1, ``p = K m``).

    Pixel ``(u, v)`` has its centre at image coordinate ``(u, v)`` (OpenCV convention):
    ``u = fx * X / Z + cx`` and ``v = fy * Y / Z + cy`` in the optical frame (x right,
    y down, z forward). A projector uses the same model as an inverse camera.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @staticmethod
    def from_hfov(width: int, height: int, hfov_deg: float) -> Intrinsics:
        """Square pixels, centred principal point, horizontal field of view in degrees."""
        f = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
        return Intrinsics(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same frustum sampled at another resolution."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            width,
            height,
            self.fx * sx,
            self.fy * sy,
            (self.cx + 0.5) * sx - 0.5,
            (self.cy + 0.5) * sy - 0.5,
        )

    def to_dict(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
        }


@dataclass(frozen=True)
class RGBDFrame:
    """A registered colour + depth frame, as a Kinect-class sensor gives it.

    ``rgb``: (H, W, 3) uint8. ``depth_m``: (H, W) float32 metres along the optical
    axis, 0 where the sensor has no reading. ``intrinsics`` apply to both.
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    intrinsics: Intrinsics


@runtime_checkable
class ColorCamera(Protocol):
    intrinsics: Intrinsics

    def capture(self) -> np.ndarray:
        """One colour image, (H, W, 3) uint8."""
        ...


@runtime_checkable
class RGBDCamera(Protocol):
    intrinsics: Intrinsics

    def capture(self) -> RGBDFrame:
        """One registered colour + depth frame."""
        ...


@runtime_checkable
class StereoCamera(Protocol):
    """A stereo pair on the arm's hand (seed 003): ``intrinsics`` (both cameras), the
    nominal mount ``T_e_l`` (left camera in the hand frame) and extrinsics ``T_l_r``
    (right camera in the left one), from calibration."""

    intrinsics: Intrinsics
    T_e_l: np.ndarray
    T_l_r: np.ndarray

    def capture(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) grey uint8 images taken together."""
        ...


@runtime_checkable
class Projector(Protocol):
    intrinsics: Intrinsics

    def show(self, bitmap: np.ndarray) -> None:
        """Display ``bitmap`` ((H, W) or (H, W, 3) uint8 at the projector's resolution)."""
        ...

    def blank(self) -> None:
        """Display black."""
        ...

    @property
    def bitmap(self) -> np.ndarray:
        """The bitmap now shown (the system's own choice, so perception may read it)."""
        ...


@runtime_checkable
class Arm(Protocol):
    """A position-controlled serial arm with its own kinematic model and contact sensing.

    Poses are in the arm's reference frame ``a`` (for the simulated rig, the table frame
    it is mounted in); ``T_a_e`` is the hand (end-effector flange) frame ``e``.
    """

    n_joints: int
    lower_rad: np.ndarray  # (n_joints,) joint lower limits, rad
    upper_rad: np.ndarray  # (n_joints,) joint upper limits, rad
    max_velocity_rad_s: np.ndarray  # (n_joints,) joint rate limits
    max_acceleration_rad_s2: np.ndarray  # (n_joints,) joint acceleration limits

    def joint_positions(self) -> np.ndarray:
        """Encoder readings, radians, shape (n_joints,)."""
        ...

    def joint_velocities(self) -> np.ndarray:
        """Encoder rates, rad/s, shape (n_joints,)."""
        ...

    def command_joint_velocities(self, qdot_rad_s: np.ndarray, dt_s: float) -> None:
        """Apply joint velocities for ``dt_s`` seconds (blocks for that long)."""
        ...

    def move_to(self, q_rad: np.ndarray) -> None:
        """Go to the joint configuration ``q_rad`` by a joint-space trajectory within the
        joint rate and acceleration limits, executed by the joint controllers (blocks
        until there), and hold there."""
        ...

    def reset_to(self, q_rad: np.ndarray) -> None:
        """Trial set-up only: put the arm at ``q_rad`` at rest, without a motion (an
        operator's "home the robot" before a run; a real arm would drive there first).
        Nothing after a trial's start calls it."""
        ...

    def stop(self) -> None:
        """Stop all motion now and hold the present configuration."""
        ...

    def hand_pose(self) -> np.ndarray:
        """``T_a_e`` from the encoders and the arm's kinematic model, 4x4, metres."""
        ...

    def jacobian(self) -> np.ndarray:
        """(6, n_joints) geometric Jacobian of ``e``'s origin (linear; angular rows),
        expressed in ``a``, from the encoders and the model."""
        ...

    def inverse_kinematics(
        self, T_a_e: np.ndarray, seeds: list[np.ndarray] | None = None, roomiest: bool = False
    ) -> np.ndarray | None:
        """Joint angles reaching hand pose ``T_a_e`` within 5 mm and 1 deg inside the
        limits, iterated from each of ``seeds``; with ``roomiest`` the solution farthest
        from the limits; None if none. The arm does not move."""
        ...

    def limit_margin(self, q_rad: np.ndarray) -> float:
        """The smallest distance of a joint of ``q_rad`` to its limits, as a fraction of
        that joint's range (0 at a limit, 0.5 mid-range)."""
        ...

    def ik_seeds(self, n: int = 24) -> list[np.ndarray]:
        """``n`` configurations spread over the joint ranges (a fixed draw), as starting
        points for :meth:`inverse_kinematics`."""
        ...

    def start_pose_candidates(self) -> list[np.ndarray]:
        """The installation's taught start configurations, most joint room first."""
        ...

    def contact_links(self) -> set[int]:
        """Indices of the arm's links touching anything but the arm itself (the arm's
        contact sensing: where it is touched, not by what)."""
        ...


@runtime_checkable
class Gripper(Protocol):
    """The two-finger gripper on the arm's hand; the tool frame ``t`` between the
    fingertips."""

    max_opening_m: float

    def tool_in_hand(self) -> np.ndarray:
        """``T_e_t`` from the gripper's CAD model (seed Sec. 4.2)."""
        ...

    def set_opening(self, opening_m: float) -> None:
        """Command the distance between the fingers, metres (0 closes)."""
        ...

    def opening_m(self) -> float:
        """The measured distance between the fingers, metres."""
        ...

    def finger_links(self) -> set[int]:
        """The arm links that are fingers (a grasp touches only these)."""
        ...


@runtime_checkable
class TactileGripper(Gripper, Protocol):
    """A :class:`Gripper` with fingertip tactile sensing and a settable grip force
    (seed 002, Secs. 2.1, 3.7: touching the table and the target, grasping soft objects
    without squeezing them). Optional: rigs without it serve the other systems."""

    def finger_forces_n(self) -> np.ndarray:
        """(2,) contact force on each finger, newtons (noisy, >= 0)."""
        ...

    def set_force_limit_n(self, force_n: float) -> None:
        """The largest force each finger's drive applies, newtons."""
        ...


@dataclass(frozen=True)
class SafetyScan:
    """One scan of a protective-field safety sensor (a 3-D safety laser scanner or
    time-of-flight safety camera watching the cell, ISO 13849 PL d class).

    ``t_s``: when the scan was taken, on the rig's clock (seconds since the sensor
    started; older than the time it is read by the sensor's latency). ``points_a_m``:
    (N, 3) measured points of whatever intrudes into the monitored volume that is not
    the robot (a person's body), in the arm's frame ``a``, metres; (0, 3) when nothing
    does. ``period_s`` and ``latency_s``: the sensor's scan period and its response
    delay, from its data sheet (they enter the protective separation distance).
    """

    t_s: float
    points_a_m: np.ndarray
    period_s: float
    latency_s: float


@runtime_checkable
class SeparationSensor(Protocol):
    """A safety sensor that measures where a person is (speed and separation
    monitoring, ISO/TS 15066 Sec. 5.5.4). Optional: a rig without one has no ``safety``."""

    def read(self) -> SafetyScan:
        """The latest complete scan."""
        ...


@dataclass(frozen=True)
class Installation:
    """Where the rig stands: what a person measures once when setting it up.

    ``handover_a_m``: the hand-over point (where the person takes the object) in the
    arm's frame ``a``, metres. ``person_radius_m``: the reduced-speed zone around it
    (ISO 10218-1: the tool at most ``person_speed_m_s`` inside). ``workspace_x_m`` /
    ``workspace_y_m``: the table area objects are put in, in the table frame, metres.
    """

    handover_a_m: tuple[float, float, float]
    person_radius_m: float = 0.5
    person_speed_m_s: float = 0.25
    workspace_x_m: tuple[float, float] = (-0.25, 0.25)
    workspace_y_m: tuple[float, float] = (-0.15, 0.15)


@runtime_checkable
class Rig(Protocol):
    """The whole rig: its devices, its installation, and the passing of time."""

    kinect: RGBDCamera
    projector: Projector
    wrist: ColorCamera
    arm: Arm
    gripper: Gripper
    installation: Installation

    def wait(self, duration_s: float) -> None:
        """Let ``duration_s`` seconds pass with every device holding (a gripper closing,
        an object settling)."""
        ...
