"""The tool's true speed near the person on the empty rig (ISO 10218-1's reduced speed),
and the joints' true rate against the commanded one: the simulator's truth, read only to
measure (``scripts/zone_speed.py``, ``tests/test_ready.py``)."""

from __future__ import annotations

import numpy as np

from camproj.frames import transform_points
from camproj.rig.protocols import Rig
from camproj.servo.motion import ArmMotion
from camproj.servo.params import DEFAULT, GraspParams


class _NoHandEye:  # the motions here use no hand–eye calibration
    T_e_c = np.eye(4)


def joint_rate_ratios(
    rig: Rig, qdot: np.ndarray, steps: int = 12, dt_s: float = 0.05
) -> np.ndarray:
    """From the ready pose, ``steps`` commands of the constant joint rates ``qdot``: per
    step the joints' true rate along ``qdot`` over ``|qdot|`` (1 = as commanded)."""
    arm = rig.arm
    arm.reset_to(np.asarray(DEFAULT.start.ready_q))
    q_true = arm._q_true  # the simulator's joints, not the encoders
    out = []
    for _ in range(steps):
        q0 = q_true()
        arm.command_joint_velocities(qdot, dt_s)
        out.append(float((q_true() - q0) @ qdot / (qdot @ qdot * dt_s)))
    return np.array(out)


def zone_entry_speeds(rig: Rig, params: GraspParams = DEFAULT) -> dict:
    """A gross motion from the ready pose out of the person zone and back into it at full
    speed, then a straight tool motion inside it asked for 0.5 m/s; the tool's true
    speed per control step (from the simulator's tool pose), whether either end of the
    step lies within the zone, and the joints' rate gain the motion measured."""
    arm = rig.arm
    ready = np.asarray(params.start.ready_q)
    arm.reset_to(ready)
    motion = ArmMotion(rig, _NoHandEye(), params)
    rows = [(0.0, rig.truth.T_table_t()[:3, 3].copy())]
    motion.on_tick = lambda: rows.append((motion.t_s, rig.truth.T_table_t()[:3, 3].copy()))
    motion.move_joints(ready + [-1.6, 0.5, 0.0, 0.6, 0.0, -0.3, 0.5])  # out of the zone
    motion.move_joints(ready)  # and back into it at full speed
    T = arm.hand_pose() @ motion.T_e_t
    T[:3, 3] += [0.25, 0.3, -0.2]
    motion.tool_to(T, 0.5)
    handover = transform_points(rig.truth.T_table_arm(), np.asarray(rig.installation.handover_a_m))
    t = np.array([r[0] for r in rows])
    p = np.array([r[1] for r in rows])
    inside = np.linalg.norm(p - handover, axis=1) < rig.installation.person_radius_m
    return {"speed_m_s": np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t),
            "near": inside[1:] | inside[:-1], "rate_gain": motion.rate_gain}  # fmt: skip
