"""The simulated arm's stopping time and distance after ``arm.stop()`` from the reduced
speed (a straight tool motion at 0.25 m/s, ArmMotion's bound 0.225 m/s), realistic arm,
four directions: the figures behind ``SafetyParams.stop_time_s`` (docs/reliability.md).

    .venv/bin/python scripts/stop_time.py
"""

import numpy as np

from camproj.app.grasp import start_trial
from camproj.frames import make_T
from camproj.servo.failures import GraspFailure
from camproj.servo.motion import ArmMotion
from camproj.sim.rig import SimRig
from camproj.sim.scene import parse_scene
from camproj.sim.world import PHYSICS_HZ

STEPS_BEFORE_STOP = 16  # control steps of the motion before the stop (0.8 s)


class _HandEye:  # ArmMotion needs only the wrist camera's mount, unused by tool motions
    T_e_c = np.eye(4)


class _Stop:
    def __init__(self) -> None:
        self.n = 0

    def __call__(self) -> None:
        self.n += 1
        if self.n == STEPS_BEFORE_STOP:
            raise GraspFailure("stop")


def main() -> None:
    with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
        for direction in ([1, 0, 0], [0, 1, 0], [0, 0, -1], [-1, 0.5, 0]):
            start_trial(rig)
            motion = ArmMotion(rig, _HandEye())
            T = rig.arm.hand_pose() @ motion.T_e_t
            d = np.array(direction, float) / np.linalg.norm(direction)
            ticks = []
            motion.on_tick = lambda ticks=ticks: ticks.append(rig.truth.T_table_t()[:3, 3])
            try:
                motion.tool_to(make_T(T[:3, :3], T[:3, 3] + 0.3 * d), 0.25, check=_Stop())
            except GraspFailure:
                pass
            rig.arm.stop()
            prev = p0 = rig.truth.T_table_t()[:3, 3]
            speeds = []
            for _ in range(120):
                rig.world.step(1)
                p = rig.truth.T_table_t()[:3, 3]
                speeds.append(np.linalg.norm(p - prev) * PHYSICS_HZ)
                prev = p
            s = np.array(speeds)
            moving = np.nonzero(s >= 0.005)[0]
            t_stop_ms = 1e3 * ((moving[-1] + 1) if len(moving) else 0) / PHYSICS_HZ
            dist_mm = 1e3 * np.linalg.norm(rig.truth.T_table_t()[:3, 3] - p0)
            before = np.linalg.norm(ticks[-1] - ticks[-2]) / motion.params.servo.dt_s
            print(f"direction {direction}: speed {before:.3f} m/s before the stop, {s[0]:.3f} "
                  f"m/s after it, below 5 mm/s "
                  f"after {t_stop_ms:.0f} ms, stopping distance {dist_mm:.1f} mm")  # fmt: skip


if __name__ == "__main__":
    main()
