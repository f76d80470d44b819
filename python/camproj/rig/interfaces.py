"""Interfaces of the rig's devices (seed section 2.1 camera and projector models)."""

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
    n_joints: int

    def joint_positions(self) -> np.ndarray:
        """Encoder readings, radians, shape (n_joints,)."""
        ...

    def joint_velocities(self) -> np.ndarray:
        """Encoder rates, rad/s, shape (n_joints,)."""
        ...

    def command_joint_velocities(self, qdot_rad_s: np.ndarray, dt_s: float) -> None:
        """Apply joint velocities for ``dt_s`` seconds."""
        ...

    def stop(self) -> None:
        """Stop all motion now."""
        ...

    def set_gripper(self, opening_m: float) -> None:
        """Command the finger opening (metres between the fingers)."""
        ...
