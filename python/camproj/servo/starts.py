"""Hard starts: camera poses drawn around the goal, where the control laws differ.

The classic visual-servoing test (Chaumette, "Potential problems of stability and
convergence in image-based and position-based visual servoing", 1998; Chaumette &
Hutchinson, IEEE RAM 2006, Sec. V): large rotations about the optical axis make IBVS
retreat (at 180° it moves straight back, toward a local minimum), while PBVS keeps the
camera's path straight in 3-D and may let the features leave the image; the seed's
claim for SIPVS (Sec. 4.4) is that pose and image errors converge together.

The distribution (:class:`~camproj.servo.params.StartParams`, ``hard_*``): the goal
camera pose turned about the arrow's centre by a tilt of up to ±``hard_tilt_deg`` about
each of the camera's x and y axes (the camera orbits, still facing the arrow), then
backed off along its new optical axis so that the camera lies a distance drawn
uniformly in ``hard_distance_m`` from the goal, then rolled about its optical axis by
up to ±``hard_roll_deg``, or, for one start seed in ``hard_flip_every``, by
±``hard_flip_deg`` (the 150°–180° set). A draw is kept if all four arrow vertices are in
the predicted image with ``hard_margin_px`` to spare and the arm reaches it with joint
room; else the next draw from the same seed is tried.
"""

from __future__ import annotations

import cv2
import numpy as np

from camproj.frames import inv_T, make_T
from camproj.rig.protocols import Arm
from camproj.servo.handeye import HandEye
from camproj.servo.params import DEFAULT, GraspParams


def draw_hard_start(T_w_cgoal: np.ndarray, centre_w: np.ndarray, rng: np.random.Generator,
                    flip: bool, params: GraspParams = DEFAULT) -> np.ndarray:  # fmt: skip
    """One camera pose of the distribution (module docstring)."""
    sp = params.start
    R_g = T_w_cgoal[:3, :3]
    tx, ty = np.radians(rng.uniform(-sp.hard_tilt_deg, sp.hard_tilt_deg, 2))
    R_tilt = cv2.Rodrigues(R_g @ np.array([tx, ty, 0.0]))[0]  # about the goal camera's x, y
    T_orbit = make_T(R_tilt, centre_w - R_tilt @ centre_w) @ T_w_cgoal
    D = rng.uniform(*sp.hard_distance_m)
    # back off along the new optical axis until the camera is D from the goal
    back = np.linspace(0.0, 1.0, 2001)
    pos = T_orbit[:3, 3][None] - back[:, None] * T_orbit[:3, 2][None]
    b = back[int(np.argmin(np.abs(np.linalg.norm(pos - T_w_cgoal[:3, 3], axis=1) - D)))]
    if flip:
        roll = rng.uniform(*sp.hard_flip_deg) * rng.choice([-1.0, 1.0])
    else:
        roll = rng.uniform(-sp.hard_roll_deg, sp.hard_roll_deg)
    R_roll = cv2.Rodrigues(np.array([0.0, 0.0, np.radians(roll)]))[0]
    return T_orbit @ make_T(np.eye(3), [0.0, 0.0, -b]) @ make_T(R_roll, np.zeros(3))


def hard_start(arm: Arm, he: HandEye, T_w_cgoal: np.ndarray, pts_w: np.ndarray,
               q_goal: np.ndarray, start_seed: int,
               params: GraspParams = DEFAULT) -> np.ndarray | str:  # fmt: skip
    """The joints of hard start ``start_seed`` (the first kept draw), or why none."""
    from camproj.servo.viewpoint import sees

    sp = params.start
    rng = np.random.default_rng([20_000, int(start_seed)])
    flip = int(start_seed) % sp.hard_flip_every == sp.hard_flip_every - 1
    K, size = he.wrist.K, (he.wrist.width, he.wrist.height)
    T_a_w = inv_T(he.T_w_a)
    centre = pts_w.mean(axis=0)
    for _ in range(sp.hard_draws):
        T = draw_hard_start(T_w_cgoal, centre, rng, flip, params)
        if not sees(T, pts_w, K, size, sp.hard_margin_px):
            continue
        seeds = [q_goal, arm.joint_positions(), *arm.start_pose_candidates()]
        q = arm.inverse_kinematics(T_a_w @ T @ inv_T(he.T_e_c), seeds)
        if q is not None and arm.limit_margin(q) >= 0.02:
            return q
    return f"unreachable: no hard start of seed {start_seed} in {sp.hard_draws} draws"
