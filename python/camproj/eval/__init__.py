"""Evaluators: everything that reads the simulator's truth, to score the system.

Reached through :class:`camproj.rig.truth.Truth` (the simulator implements it). No
domain package imports this package (``tests/test_layers.py``); the application layer
and the studies call it after the system has acted.

- :mod:`camproj.eval.detection` — the seed's Sec. 5.2 detection criterion, ``truth.json``
- :mod:`camproj.eval.landing` — where the projected patterns really land
- :mod:`camproj.eval.grasp` — the grasp's camera errors, grasped, delivered (Sec. 5.3)
- :mod:`camproj.eval.calibration` — the calibrations against the truth
"""
