"""Opening rigs: the one place above ``camproj.sim`` that makes a simulated rig for the
layers above it (the studies), so they never build one themselves."""

from __future__ import annotations

from camproj.sim.rig import SimRig
from camproj.sim.scene import Scene


def open_sim_rig(
    scene: Scene, sensor_seed: int | None = None, sensors: str | None = None
) -> SimRig:
    """The simulated rig with ``scene`` on it (close it, or use it as a context), in
    sensor mode ``sensors`` (None: the scene's, by default realistic)."""
    return SimRig(scene, sensor_seed=sensor_seed, sensors=sensors)
