"""The pose estimator of the servo as it was before issue #18: the reference of
:class:`camproj.servo.pose.PoseEstimator`, whose update is now one C++ call
(``camproj._core.pose_step``, its PnP refinement its own Levenberg-Marquardt in place of
``cv2.solvePnP``). The bench entry ``servo_pose_update`` times both on a recorded step;
tests/test_servo_pose.py holds their poses together to OpenCV's stopping slack.

The estimator (seed Sec. 4: the camera pose that PBVS and SIPVS need, from four tracked
points): each frame's PnP pose gives one reading of the arm's frame in the Kinect frame,
``A_k = T_w_c,k inv(T_a_c,k)``; their mean weighted by the target's image size to the
fourth power, with a forgetting factor, is ``Â``, and the pose is ``Â T_a_c,k``.
"""

from __future__ import annotations

import cv2
import numpy as np

from camproj.frames import inv_T, make_T
from camproj.servo.failures import GraspFailure


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """The rotation nearest ``M`` (Frobenius), as ``camproj.frames.nearest_rotation`` was."""
    U, _, Vt = np.linalg.svd(M)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


class PoseEstimator:
    """See :class:`camproj.servo.pose.PoseEstimator`."""

    def __init__(self, points_w: np.ndarray, K: np.ndarray, dist: np.ndarray,
                 forget: float = 0.95) -> None:  # fmt: skip
        self.points_w, self.K, self.dist, self.forget = points_w, K, dist, forget
        self.T_w_a: np.ndarray | None = None
        self._W = 0.0
        self._R = np.zeros((3, 3))
        self._t = np.zeros(3)
        self.last_pnp: np.ndarray | None = None

    def update(self, px: np.ndarray, T_a_c: np.ndarray) -> np.ndarray:
        from camproj.servo.pose import pnp_above_table

        prior = None if self.T_w_a is None else self.T_w_a @ T_a_c
        if prior is None:
            best = pnp_above_table(self.points_w, px, self.K, self.dist)
            ok = best is not None
            if ok:
                _, rv, tv = best
        else:
            T = inv_T(prior)
            rv0, tv0 = cv2.Rodrigues(T[:3, :3])[0], T[:3, 3].reshape(3, 1).copy()
            ok, rv, tv = cv2.solvePnP(
                self.points_w, px, self.K, self.dist, rv0, tv0, useExtrinsicGuess=True,
                flags=cv2.SOLVEPNP_ITERATIVE,
            )  # fmt: skip
        if not ok:
            raise GraspFailure("features lost", "the pose could not be estimated")
        T_w_c = inv_T(make_T(cv2.Rodrigues(rv)[0], tv.reshape(3)))
        self.last_pnp = T_w_c
        A = T_w_c @ inv_T(T_a_c)
        size = float(np.linalg.norm(px - px.mean(axis=0), axis=1).mean())
        w = (size / 100.0) ** 4
        self._W = self.forget * self._W + w
        self._R = self.forget * self._R + w * A[:3, :3]
        self._t = self.forget * self._t + w * A[:3, 3]
        self.T_w_a = make_T(nearest_rotation(self._R), self._t / self._W)
        return self.T_w_a @ T_a_c
