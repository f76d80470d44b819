"""Goal pose and goal image (seed Sec. 4.1, 4.2).

- The tool frame F_t is the object frame F_o turned 180° about x (``R_o_t``), so the
  gripper approaches along the object's axis closest to vertical (x₃, Sec. 3.4) and its
  fingers — which close along the tool's y — close across x₂, the object's narrower
  horizontal extent: ``T_w_t = T_w_o @ T_o_t`` (Eq. 3).
- ``T_t_c = inv(T_e_t) @ T_e_c`` (Eq. 4) from the gripper's model (``T_e_t``) and the
  hand–eye calibration (``T_e_c``); the goal camera pose ``T_w_c = T_w_t @ T_t_c`` (Eq. 5).
- The goal image: the arrow's vertices projected from the goal camera pose with the wrist
  camera's intrinsics (Sec. 4.2, ``ᶜx_i = K_c ᶜX_i / ᶜz_i``).

Choices where the seed is silent (docs/grasping.md): F_o's origin for the grasp is the
footprint centre lifted by half the object's height, or to ``GRASP_BELOW_TOP_M`` below
its top if that is higher (the points' mean lies on the visible surface, nearer the
camera); both tool frames that close across x₂ (x₁ or −x₁ forward) are offered, and
the grasp takes the one it can reach and see with the most joint room
(:mod:`camproj.servo.loop`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from camproj.frames import inv_T, make_T, transform_points
from camproj.perception.detect import DetectedObject

R_O_T = np.diag([1.0, -1.0, -1.0])  # seed Sec. 4.1, the 180° turn about x
# the hand's palm sits 4.5 cm above the point between the fingertips: a tall object is
# grasped at most this far below its top, so the palm stays clear of it
GRASP_BELOW_TOP_M = 0.035


@dataclass
class GraspGoal:
    T_w_o: np.ndarray  # object frame used for the grasp
    T_w_t: np.ndarray  # goal tool pose (Eq. 3)
    T_w_c: np.ndarray  # goal camera pose (Eq. 5)
    T_t_c: np.ndarray  # (Eq. 4)
    width_m: float  # the object's extent across the fingers


def object_frame_for_grasp(obj: DetectedObject, plane_w: np.ndarray) -> np.ndarray:
    """``T_w_o``: the PCA axes of Sec. 3.4 made orthonormal about the table normal (x₃ = N_π,
    x₁ in the plane), origin at the footprint centre lifted by half the height."""
    n = plane_w[:3] / np.linalg.norm(plane_w[:3])
    x1 = obj.axes_w[:, 0] - (obj.axes_w[:, 0] @ n) * n
    x1 /= np.linalg.norm(x1)
    x3 = n
    x2 = np.cross(x3, x1)
    h = float(obj.extent_m[2])
    origin = obj.p_pi_w + max(0.5 * h, h - GRASP_BELOW_TOP_M) * n
    return make_T(np.column_stack([x1, x2, x3]), origin)


def grasp_goals(
    obj: DetectedObject, plane_w: np.ndarray, T_e_t: np.ndarray, T_e_c: np.ndarray
) -> list[GraspGoal]:
    """Both tool frames of Eqs. (3)–(5) that close the fingers across x₂ (x₁ or −x₁
    forward)."""
    T_t_c = inv_T(T_e_t) @ T_e_c  # Eq. (4)
    out = []
    for flip in (False, True):
        T_w_o = object_frame_for_grasp(obj, plane_w)
        if flip:
            T_w_o = T_w_o @ make_T(np.diag([-1.0, -1.0, 1.0]), np.zeros(3))
        T_w_t = T_w_o @ make_T(R_O_T, np.zeros(3))  # Eq. (3)
        out.append(GraspGoal(T_w_o, T_w_t, T_w_t @ T_t_c, T_t_c, float(obj.extent_m[1])))
    return out


def camera_side_direction(goal: GraspGoal, plane_w: np.ndarray) -> np.ndarray:
    """Unit in-plane direction from the tool toward where the goal camera looks."""
    n = plane_w[:3] / np.linalg.norm(plane_w[:3])
    look = goal.T_w_c[:3, 2]
    d = (goal.T_w_c[:3, 3] - goal.T_w_t[:3, 3]) + 0.1 * look
    d = d - (d @ n) * n
    return d / np.linalg.norm(d)


def goal_image(points_w: np.ndarray, T_w_c: np.ndarray, K_c: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) of Kinect-frame points seen from camera pose ``T_w_c`` (Sec. 4.2)."""
    X = transform_points(inv_T(T_w_c), points_w)
    return np.column_stack(
        [K_c[0, 0] * X[:, 0] / X[:, 2] + K_c[0, 2], K_c[1, 1] * X[:, 1] / X[:, 2] + K_c[1, 2]]
    )
