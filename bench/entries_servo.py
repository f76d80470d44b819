"""Bench entries of the servo family (cpp/include/camproj/servo.hpp).

One control step each, on inputs of the closed-loop tests (4 points, a pose error of
~10 cm / 20°): ``sipvs_step`` (Eigen), ``ibvs_step_visp`` and ``pbvs_step_visp`` (a
``vpServo`` kept between calls). The reference is the numpy twin
(camproj.reference.servo); no OpenCV peer exists (peer null).

The tracking of one servo step (issue #18: control + tracking <= 1 ms a step), on the
inputs recorded from a grasp trial (bench/data/servo_step.*, ``bench/grasp_profile.py
--record bench/data``): ``servo_recentre_on_dots`` (cpp/include/camproj/dots.hpp against
its numpy twin), ``servo_pose_update`` (the pose estimator, its PnP by
cpp/include/camproj/pnp.hpp, against the estimator of before, camproj.servo.pose_before,
whose PnP is OpenCV's solvePnP) and ``servo_tracking_step`` (both).
"""

from __future__ import annotations

import numpy as np
from harness import Case, cv2, entry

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


def _recorded_step():
    """The recorded inputs of one servo step's tracking (bench/data/servo_step.*, saved by
    ``bench/grasp_profile.py --record bench/data``: scene seed 7000, start ready, SIPVS,
    realistic sensors, servo step RECORD_STEP): the grey wrist view with the points and
    radii ``recentre_on_dots`` got, and the pose estimator's state and arguments."""
    import json
    from pathlib import Path

    data = Path(__file__).resolve().parent / "data"
    rec = json.loads((data / "servo_step.json").read_text())
    img = cv2.imread(str(data / "servo_step.png"), cv2.IMREAD_GRAYSCALE)
    return img, rec["recentre"], rec["update"]


def _estimator(cls, state: dict):
    """A PoseEstimator of class ``cls`` with the recorded state (a fresh copy per call)."""
    est = cls.__new__(cls)
    for k, v in state.items():
        setattr(est, k, v if v is None or isinstance(v, float) else np.array(v))
    return est


def _tracking_parts():
    """(ours, before) of the recorded step's two parts, each a no-argument callable, and
    the largest difference of their results."""
    from camproj.reference import dots as ref_dots
    from camproj.servo import pose_before as ref_pose
    from camproj.servo.dots import recentre_on_dots
    from camproj.servo.params import DEFAULT
    from camproj.servo.pose import PoseEstimator

    img, rc, up = _recorded_step()
    px, r_px = np.array(rc["px"]), np.array(rc["radius_px"])
    u_px, T_a_c = np.array(up["px"]), np.array(up["T_a_c"])

    def recentre(kernel):
        return lambda: recentre_on_dots(img, px, r_px, DEFAULT, kernel=kernel)

    def update(cls):
        return lambda: _estimator(cls, up["state"]).update(u_px, T_a_c)

    ours = {"recentre": recentre(None), "update": update(PoseEstimator)}
    before = {
        "recentre": recentre(ref_dots.recentre_on_dots),
        "update": update(ref_pose.PoseEstimator),
    }
    diff = {k: float(np.abs(ours[k]() - before[k]()).max()) for k in ours}
    return ours, before, diff


@entry("servo_recentre_on_dots")
def _recentre() -> Case:
    """recentre_on_dots on a recorded servo step (4 dots, windows of 27-29 px): the C++
    kernel against the numpy of before (one dot_centroid per point, its twin)."""
    ours, before, diff = _tracking_parts()
    assert diff["recentre"] == 0.0, "the kernel differs from its twin"
    note = "recorded step (bench/data); bit-equal to the twin; no OpenCV peer"
    return Case(cpp=ours["recentre"], reference=before["recentre"], peer=None, note=note)


@entry("servo_pose_update")
def _pose_update() -> Case:
    """PoseEstimator.update on a recorded servo step (its state restored before each call,
    inside the timing): ours (PnP by the C++ refine_pose) against the update of before
    (camproj.servo.pose_before: cv2.solvePnP, SOLVEPNP_ITERATIVE from the prior)."""
    ours, before, diff = _tracking_parts()
    assert diff["update"] < 1e-3, diff  # OpenCV's LM stops short of the minimum (pnp.hpp)
    return Case(cpp=ours["update"], reference=before["update"], peer=None,
                note=f"recorded step (bench/data); pose within {diff['update']:.1e} of before; "
                "the reference's PnP is OpenCV's (the peer a user would call)")  # fmt: skip


@entry("servo_tracking_step")
def _tracking_step() -> Case:
    """One servo step's Python tracking on recorded inputs: recentre_on_dots then
    PoseEstimator.update, ours against the code of before (issue #18's goal: control +
    tracking <= 1 ms a step, with klt_track and the law)."""
    ours, before, diff = _tracking_parts()

    def run(parts):
        return lambda: (parts["recentre"](), parts["update"]())

    return Case(cpp=run(ours), reference=run(before), peer=None,
                note="recorded step (bench/data: grasp_profile.py --record, scene seed 7000, "
                "servo step 20); with klt_track and the law for the issue's 1 ms")  # fmt: skip
