"""The ground-truth interface a simulator implements, for evaluators only.

:mod:`camproj.eval` scores what the system did against this; nothing in a domain
package (``calib``, ``perception``, ``feedback``, ``servo`` and the other systems')
may read it (``tests/test_layers.py`` fails if one imports :mod:`camproj.eval` or
:mod:`camproj.sim`). The simulated rig's :class:`camproj.sim.truth.SimTruth` implements
it; a real rig has none (its evaluation would come from a motion-capture system or a
person's judgement, through the same interface).

Poses are 4x4 ``T_table_x`` in the table frame (origin at the centre of the table top,
z up), metres.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from camproj.rig.protocols import Intrinsics


@runtime_checkable
class Truth(Protocol):
    def T_table_w(self) -> np.ndarray:
        """The Kinect colour camera's true optical frame ``w``."""
        ...

    def T_table_p(self) -> np.ndarray:
        """The projector's true optical frame ``p``."""
        ...

    def T_table_c(self) -> np.ndarray:
        """The wrist camera's true optical frame ``c`` now."""
        ...

    def T_table_t(self) -> np.ndarray:
        """The true tool frame ``t`` (between the fingertips) now."""
        ...

    def T_table_arm(self) -> np.ndarray:
        """The arm's reference frame ``a`` (the frame of its ``hand_pose``)."""
        ...

    def T_e_c(self) -> np.ndarray:
        """The wrist camera's true mount on the hand."""
        ...

    def kinect_intrinsics(self) -> Intrinsics:
        """The Kinect colour camera's true pinhole intrinsics."""
        ...

    def projector_intrinsics(self) -> Intrinsics:
        """The projector's true pinhole intrinsics."""
        ...

    def kinect_distortion(self) -> np.ndarray:
        """The Kinect colour camera's true lens distortion, OpenCV's ``(k1, k2, p1, p2,
        k3)`` (zeros for an ideal lens)."""
        ...

    def objects(self) -> list[dict]:
        """Each scene object now: ``index``, ``uid``, ``name``, ``T_table_object``,
        ``position_table``, ``yaw_deg``, ``lying``, ``footprint_table`` (convex hull seen
        from above, counter-clockwise), ``box_table`` (its bounding rectangle)."""
        ...

    def object_position(self, uid: int) -> np.ndarray:
        """Body ``uid``'s position (3,) in the table frame now."""
        ...

    def arm_contacts(self) -> list[int]:
        """Body ids the arm touches now (other than itself)."""
        ...

    def exact_depth_m(self, T_table_view: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
        """(H, W) float32 noiseless depth along the optical axis of a view, metres."""
        ...
