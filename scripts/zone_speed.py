"""The joints' true rate against the commanded one and the tool's true speed near the
person, on the empty realistic rig (docs/grasping.md, step 10).

    python scripts/zone_speed.py
"""

import numpy as np

from camproj.eval.speed import joint_rate_ratios, zone_entry_speeds
from camproj.sim.rig import SimRig
from camproj.sim.scene import parse_scene

with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
    for name, qd in (("joint 1", [0.3, 0, 0, 0, 0, 0, 0]), ("joint 4", [0, 0, 0, 0.3, 0, 0, 0]),
                     ("joint 7", [0, 0, 0, 0, 0, 0, 1.0]),
                     ("all", [0.2, 0.2, -0.1, 0.3, 0.2, -0.2, 0.3])):  # fmt: skip
        r = joint_rate_ratios(rig, np.array(qd, dtype=float))
        print(f"{name}: true / commanded rate per step {np.round(r, 3).tolist()}")
    z = zone_entry_speeds(rig)
    s, near = z["speed_m_s"], z["near"]
    print(
        f"peak true tool speed within the person zone {s[near].max():.3f} m/s, outside "
        f"{s[~near].max():.3f} m/s; rate gain measured {z['rate_gain']:.3f}"
    )
