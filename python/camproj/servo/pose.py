"""The wrist camera's pose from the four tracked points (seed Sec. 4: the pose error of
PBVS and SIPVS)."""

from __future__ import annotations

import cv2
import numpy as np

from camproj import _core
from camproj.servo.failures import GraspFailure


def normalised(px: np.ndarray, K: np.ndarray) -> np.ndarray:
    return np.column_stack([(px[:, 0] - K[0, 2]) / K[0, 0], (px[:, 1] - K[1, 2]) / K[1, 1]])


def pnp_above_table(
    points_w: np.ndarray, px: np.ndarray, K: np.ndarray, dist: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray] | None:
    """The camera pose from coplanar table points: of the two poses that fit (IPPE), the
    one with the camera above the table, on the Kinect's side of the points' plane;
    (RMS reprojection error px, rvec, tvec) or None."""
    n, rvs, tvs, errs = cv2.solvePnPGeneric(points_w, px, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not n:
        return None
    normal = np.cross(points_w[1] - points_w[0], points_w[2] - points_w[0])
    normal = normal if normal @ (-points_w[0]) > 0 else -normal  # toward the Kinect
    best = None
    for rv, tv, e in zip(rvs, tvs, np.asarray(errs).reshape(-1)):
        centre = -cv2.Rodrigues(rv)[0].T @ tv.reshape(3)
        if (centre - points_w[0]) @ normal > 0 and (best is None or e < best[0]):
            best = (float(e), rv, tv)
    return best


class PoseEstimator:
    """The camera pose in the Kinect frame from the four tracked points (their table
    positions are known), steadied by the arm's odometry.

    A PnP pose of a small coplanar target seen from afar is poorly conditioned (about
    1 px on the points moves the pose by centimetres and degrees at 0.6 m). The camera's
    motion between frames is known much better, from the encoders and the hand–eye
    calibration (``T_a_c = T_a_e T_e_c``). Each frame's PnP gives one reading of the
    arm's frame in the Kinect frame, ``A_k = T_w_c,k inv(T_a_c,k)``; their weighted mean,
    with weights growing with the target's size in the image (its fourth power: PnP's
    depth and tilt errors fall as the square of the size) and a forgetting factor (the
    hand–eye error makes the readings drift a little with the arm's configuration), is
    the estimate ``Â``, and the pose is ``Â T_a_c,k``. No prior knowledge of where the arm
    stands: ``Â`` is learnt from the arrow alone (the seed's Sec. 4 point)."""

    def __init__(self, points_w: np.ndarray, K: np.ndarray, dist: np.ndarray,
                 forget: float = 0.95) -> None:  # fmt: skip
        self.points_w, self.K, self.dist, self.forget = points_w, K, dist, forget
        self.T_w_a: np.ndarray | None = None
        self._W = 0.0
        self._R = np.zeros((3, 3))
        self._t = np.zeros(3)
        self.last_pnp: np.ndarray | None = None

    def update(self, px: np.ndarray, T_a_c: np.ndarray) -> np.ndarray:
        """The camera pose ``T_w_c`` of this frame (class docstring). The first frame's
        PnP is IPPE (:func:`pnp_above_table`); after it, the PnP is refined from the
        odometry's prior ``Â T_a_c``. The update is one call of
        ``camproj._core.pose_step`` (cpp/include/camproj/pnp.hpp: the PnP refinement of
        OpenCV's ``solvePnP`` objective by Levenberg-Marquardt, the weighted sums, the
        nearest rotation) where ``dist`` has the five coefficients it models; otherwise
        the refinement is ``cv2.solvePnP`` (SOLVEPNP_ITERATIVE from the prior) and the
        rest the same call. The poses of before issue #18 (``camproj.servo.pose_before``)
        to the minimisers' stopping points (tests/test_servo_pose.py)."""
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        px = np.ascontiguousarray(px, dtype=np.float64)
        refine = self.T_w_a is not None
        if refine:
            prior = self.T_w_a @ T_a_c  # T_w_c
            R0 = np.ascontiguousarray(prior[:3, :3].T)
            t0 = -R0 @ prior[:3, 3]
        else:
            best = pnp_above_table(self.points_w, px, self.K, self.dist)
            if best is None:
                raise GraspFailure("features lost", "the pose could not be estimated")
            R0, t0 = cv2.Rodrigues(best[1])[0], best[2].reshape(3)
        if refine and dist.size != 5:  # a model refine_pose does not have
            ok, rv, tv = cv2.solvePnP(
                self.points_w, px, self.K, self.dist, cv2.Rodrigues(R0)[0],
                t0.reshape(3, 1).copy(), useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE,
            )  # fmt: skip
            if not ok:
                raise GraspFailure("features lost", "the pose could not be estimated")
            R0, t0, refine = cv2.Rodrigues(rv)[0], tv.reshape(3), False
        ok, pnp, T_w_a, W, R_sum, t_sum, T_w_c = _core.pose_step(
            np.ascontiguousarray(self.points_w, dtype=np.float64), px,
            np.ascontiguousarray(self.K, dtype=np.float64),
            dist if dist.size == 5 else np.zeros(5), R0, np.ascontiguousarray(t0, np.float64),
            refine, np.ascontiguousarray(T_a_c, dtype=np.float64), float(self._W),
            np.ascontiguousarray(self._R, dtype=np.float64),
            np.ascontiguousarray(self._t, dtype=np.float64), float(self.forget),
        )  # fmt: skip
        if not ok:
            raise GraspFailure("features lost", "the pose could not be estimated")
        self.last_pnp, self.T_w_a = pnp, T_w_a
        self._W, self._R, self._t = W, R_sum, t_sum
        return T_w_c
