"""Bench entries of the servo family (cpp/include/camproj/servo.hpp).

One control step each, on inputs of the closed-loop tests (4 points, a pose error of
~10 cm / 20°): ``sipvs_step`` (Eigen), ``ibvs_step_visp`` and ``pbvs_step_visp`` (a
``vpServo`` kept between calls). The reference is the numpy twin
(camproj.reference.servo); no OpenCV peer exists (peer null).
"""

from __future__ import annotations

import numpy as np
from harness import Case, entry

from camproj import _core


def _inputs():
    from camproj.reference import servo as ref

    T_star, X = ref.goal_scene()
    T0 = ref.random_start(np.random.default_rng(0), T_star, X)
    pts, z = ref.observe(T0, X)
    goal, _ = ref.observe(T_star, X)
    p = ref.pose_error(np.linalg.inv(T_star) @ T0)
    v_prev = np.array([0.02, -0.01, 0.03, 0.05, -0.04, 0.02])
    ds = np.ascontiguousarray(
        np.array([ref.point_interaction(x, y, zz) @ v_prev for (x, y), zz in zip(pts, z)])
    )
    return ref, pts, goal, p, z, v_prev, ds


@entry("sipvs_step")
def _sipvs() -> Case:
    """One SIPVS step: depth adaptation + the 14x6 stacked law."""
    ref, pts, goal, p, z, vp, ds = _inputs()
    z0 = z * 1.5
    g = _core.SipvsGains()
    return Case(
        cpp=lambda: _core.sipvs_step(pts, goal, p, z0, vp, ds, g),
        reference=lambda: ref.sipvs_step(pts, goal, p, z0, vp, ds, g),
        peer=None,
        note="peer null (no OpenCV equivalent)",
    )


@entry("ibvs_step_visp")
def _ibvs() -> Case:
    """One IBVS step through vpServo (4 vpFeaturePoint, CURRENT)."""
    ref, pts, goal, _, z, _, _ = _inputs()
    task = _core.IbvsVisp(0.5)
    return Case(
        cpp=lambda: task.step(pts, goal, z),
        reference=lambda: ref.ibvs_step(pts, goal, z, 0.5),
        peer=None,
        note="ViSP vpServo; peer null",
    )


@entry("pbvs_step_visp")
def _pbvs() -> Case:
    """One PBVS step through vpServo (vpFeatureTranslation cdMc + vpFeatureThetaU cdRc)."""
    ref, _, _, p, _, _, _ = _inputs()
    task = _core.PbvsVisp(0.5)
    return Case(
        cpp=lambda: task.step(p),
        reference=lambda: ref.pbvs_step(p, 0.5),
        peer=None,
        note="ViSP vpServo; peer null",
    )
