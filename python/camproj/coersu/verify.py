"""COERSU's verification by touch before the grasp (seed 002, Sec. 3.7).

The gripper comes down vertically over the target, fingertip tactile sensors pointing
down, and stops at the first contact. The difference between the table's height
(touched off-line, Sec. 3.3 step 2) and this touch height is the criterion: below a
threshold the fingertip touched the table, the target is not under the gripper and the
relative servoing is repeated; above it the target is there and the grasp goes on.
Objects that do not stimulate the sensors (hollow, liquid) are outside this test, as in
the seed.
"""

from __future__ import annotations

import math


def touched_target(touch_z_m: float, table_z_m: float, threshold_m: float = 0.005) -> bool:
    """True when the touch stopped at least ``threshold_m`` above the table: the target
    is under the gripper; False: the table was touched (missed: servo again)."""
    for name, v in (("touch_z_m", touch_z_m), ("table_z_m", table_z_m)):
        if not math.isfinite(v):
            raise ValueError(f"{name}: must be finite, got {v}")
    if not threshold_m > 0:
        raise ValueError(f"threshold_m: must be > 0, got {threshold_m}")
    return (touch_z_m - table_z_m) >= threshold_m
