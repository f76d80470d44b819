"""The simulated rig on PyBullet (implements :mod:`camproj.rig`)."""

from camproj.sim._quiet import quiet_fds

with quiet_fds():
    import pybullet  # noqa: F401  (its C module prints a build banner on import)
