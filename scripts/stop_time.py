"""Measure the arm's stopping time and distance after arm.stop() from the reduced speed
(a tool motion at 0.25 m/s, ArmMotion's bound 0.225 m/s), on the realistic arm."""
import numpy as np
from camproj.app.grasp import start_trial
from camproj.app.setup import hand_eye_cached  # noqa
from camproj.frames import make_T
from camproj.servo.motion import ArmMotion
from camproj.servo.failures import GraspFailure
from camproj.sim.rig import SimRig
from camproj.sim.scene import parse_scene
from camproj.sim.world import PHYSICS_HZ


class _HE:  # ArmMotion needs only .T_e_c for tool motions
    T_e_c = np.eye(4)


with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
    for direction in ([1, 0, 0], [0, 1, 0], [0, 0, -1], [-1, 0.5, 0]):
        start_trial(rig)
        motion = ArmMotion(rig, _HE())
        T = rig.arm.hand_pose() @ motion.T_e_t
        d = np.array(direction, float); d /= np.linalg.norm(d)
        goal = make_T(T[:3, :3], T[:3, 3] + 0.3 * d)
        n = [0]
        def check():
            n[0] += 1
            if n[0] == 16:
                raise GraspFailure("stop", "")
        try:
            motion.tool_to(goal, 0.25, check=check)
        except GraspFailure:
            pass
        prev = rig.truth.T_table_t()[:3, 3]
        # the speed over the last physics step before the stop
        rig.arm.stop()
        p0, speeds = prev, []
        for k in range(120):
            rig.world.step(1)
            p = rig.truth.T_table_t()[:3, 3]
            speeds.append(np.linalg.norm(p - prev) * PHYSICS_HZ)
            prev = p
        s = np.array(speeds)
        moving = np.nonzero(s >= 0.005)[0]
        k_stop = (moving[-1] + 1) if len(moving) else 0
        dist = np.linalg.norm(rig.truth.T_table_t()[:3, 3] - p0)
        print(f"dir {direction}: first-step speed {s[0]:.3f} m/s, peak {s.max():.3f}, "
              f"below 5 mm/s after {k_stop / PHYSICS_HZ * 1e3:.0f} ms, stop distance {dist*1e3:.1f} mm")
