"""Faults in the loop (issue #17 item 6): the person kept safe by speed and separation
monitoring, and each sensor fault detected from the sensor data and ended in its named
state with the arm stopped. The checks on synthetic data first, then a short grasp of
the default scene per fault (each stopped within about a second of the servo)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from camproj.eval.grasp import count_person_speed_violations
from camproj.rig.protocols import SafetyScan
from camproj.servo.failures import FaultStop
from camproj.servo.params import DEFAULT
from camproj.servo.safety import (
    FaultMonitor,
    KinectWatch,
    protective_separation_m,
    reduced_speed_separation_m,
)
from camproj.trials.fault_study import EXPECTED  # the named state each fault must end in

SCAN = SafetyScan(0.0, np.zeros((0, 3)), 1.0 / 30.0, 0.04)


def test_protective_separation_is_iso_ts_15066_with_the_documented_figures():
    """S_p = v_h (T_r + T_s) + v_r T_r + S_s + C + Z_d + Z_r, T_r = scan + latency + one
    control period; the figures of docs/reliability.md: 0.4915 m at 0.25 m/s, inside the
    0.5 m zone, and the reduced speed starts at a sensed 0.812 m."""
    T_r = 1 / 30 + 0.04 + 0.05
    want = 2.0 * (T_r + 0.06) + 0.25 * T_r + 0.006 + 0.048 + 0.03 + 0.01
    s_p = protective_separation_m(SCAN, 0.05, 0.25)
    assert s_p == pytest.approx(want, abs=1e-12)
    assert s_p == pytest.approx(0.4915, abs=1e-4)
    reduced = reduced_speed_separation_m(SCAN, 0.05, 0.5, 0.5)
    assert reduced == pytest.approx(0.8117, abs=1e-4)
    assert s_p < 0.5 < reduced


def test_separation_zones_and_protective_stop():
    mon = FaultMonitor()
    tool = np.array([[0.0, 0.0, 0.3]])

    def scan(d):
        return SafetyScan(0.0, np.array([[d, 0.0, 0.3]]), 1 / 30, 0.04)

    assert not mon.separation(scan(1.2), tool, 0.0, 0.5, 0.25, 0.5, 0.05)
    assert mon.separation(scan(0.7), tool, 0.05, 0.5, 0.25, 0.5, 0.05)
    assert mon.state == "reduced speed"
    assert not mon.separation(scan(1.0), tool, 0.10, 0.5, 0.25, 0.5, 0.05)
    assert mon.state == "full speed"
    with pytest.raises(FaultStop, match="protective stop"):
        mon.separation(scan(0.45), tool, 0.15, 0.5, 0.25, 0.5, 0.05)
    assert [e["state"] for e in mon.events] == ["reduced speed", "full speed", "protective stop"]
    assert mon.events[-1]["value"] == pytest.approx(0.45)


def test_encoder_jump_against_the_commanded_step():
    mon = FaultMonitor()
    q = np.zeros(7)
    mon.encoders(q, 0.0)
    step = np.full(7, 0.08)  # a fast joint step: 1.6 rad/s for 50 ms
    mon.commanded(step)
    mon.encoders(q + 0.9 * step, 0.05)  # lagging the command: fine
    mon.commanded(np.zeros(7))
    mon.encoders(q + 0.9 * step + 0.02, 0.10)  # the lag catching up after a stop: fine
    q2 = q + 0.9 * step + 0.02
    q2[3] += 0.3
    with pytest.raises(FaultStop, match="encoder jump: joint 4"):
        mon.encoders(q2, 0.15)


def test_wrist_black_and_frozen_frames():
    rng = np.random.default_rng(0)

    def frame():
        return rng.integers(20, 200, (48, 64, 3), dtype=np.uint8)

    mon = FaultMonitor()
    for _ in range(5):
        mon.wrist_frame(frame(), 0.002, 0.0)
    still = frame()
    for _ in range(4):  # identical frames of a camera that did not move: legitimate
        mon.wrist_frame(still, 0.0, 0.0)
    with pytest.raises(FaultStop, match="wrist camera black"):
        mon.wrist_frame(np.zeros((48, 64, 3), np.uint8), 0.002, 0.1)
    mon = FaultMonitor()
    mon.wrist_frame(still, 0.002, 0.0)
    mon.wrist_frame(still, 0.002, 0.05)  # one repeat: not yet
    with pytest.raises(FaultStop, match="wrist camera frozen"):
        mon.wrist_frame(still, 0.002, 0.10)


def test_kinect_watch_blocked_and_object_moved_but_not_the_arm_passing():
    ref = np.full((120, 160), 1.0, np.float32)
    ref[40:60, 60:80] = 0.95  # the object, 5 cm tall
    ref[::17, ::13] = 0.0  # the sensor's holes
    bbox = (55, 35, 84, 64)
    mon = FaultMonitor()
    watch = KinectWatch(ref, bbox, 0.05)
    arm = ref.copy()
    arm[20:70, 50:90] = 0.6  # the arm in front: nearer, never deeper
    watch.check(arm, 0.0, mon)
    moved = ref.copy()
    moved[40:60, 60:80] = 1.0
    moved[40:60, 90:110] = 0.95
    with pytest.raises(FaultStop, match="object moved"):
        watch.check(moved, 0.5, mon)
    blocked = ref.copy()
    blocked[10:110, 10:150] = 0.0
    with pytest.raises(FaultStop, match="kinect blocked"):
        KinectWatch(ref, bbox, 0.05).check(blocked, 1.0, FaultMonitor())


def test_person_speed_violations_are_counted_on_the_truth():
    row = [0.0, 0, 0, 0, 0, 0, 0, 1]
    rows = [[*row, 0.0, 0.9], [*row, 0.3, 0.6], [*row, 0.3, 0.49], [*row, 0.2, 0.3],
            [*row, 0.2, None], [*row, 0.4, None]]  # fmt: skip
    # the third step is too fast with the person at 0.49 m; the last has no person
    assert count_person_speed_violations(rows) == 1


def test_arm_motion_slows_and_stops_for_a_sensed_person():
    """ArmMotion's bound on the simulated rig with a safety sensor's scan: the full speed
    with nobody near, the reduced speed with the person sensed within the reduced-speed
    separation, a protective stop (arm held) inside S_p."""
    from camproj.app.grasp import start_trial
    from camproj.servo.motion import ArmMotion
    from camproj.sim.rig import SimRig
    from camproj.sim.scene import parse_scene

    class _HE:
        T_e_c = np.eye(4)

    class _Sensor:
        points = np.zeros((0, 3))

        def read(self):
            return SafetyScan(0.0, self.points, 1 / 30, 0.04)

    with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
        start_trial(rig)
        motion = ArmMotion(rig, _HE())
        motion.safety = sensor = _Sensor()
        far = np.array([-0.3, -0.3, 0.05])  # away from the hand-over zone
        hand = rig.arm.hand_pose()[:3, 3]
        away = (far - hand) / np.linalg.norm(far - hand)
        mp = DEFAULT.motion
        g = motion.rate_gain  # the joints' rate gain, the prior before any motion
        assert g == mp.rate_gain_prior
        assert motion._speed_limit(far) == pytest.approx(mp.v_max_m_s * mp.speed_margin / g)
        sensor.points = (far + 0.65 * away)[None]
        assert motion._speed_limit(far) == pytest.approx(
            mp.v_person_m_s * mp.person_speed_margin / g
        )
        sensor.points = (far + 0.9 * away)[None]
        assert motion._speed_limit(far) == pytest.approx(mp.v_max_m_s * mp.speed_margin / g)
        sensor.points = (far + 0.4 * away)[None]
        with pytest.raises(FaultStop, match="protective stop"):
            motion._speed_limit(far)
        assert [e["state"] for e in motion.monitor.events] == [
            "reduced speed", "full speed", "protective stop"
        ]  # fmt: skip


@pytest.mark.parametrize("kind", list(EXPECTED))
def test_each_fault_ends_in_its_named_state_with_the_arm_stopped(
    kind, calibration, hand_eye, tmp_path
):
    """A grasp of the default scene's object 4 with the fault injected 0.4 s into the
    servo: the run ends in the fault's state, recorded in grasp.json's events, with
    the arm still; in the person's trial no tool.csv step is faster than 0.25 m/s while
    the person is truly within 0.5 m of the tool."""
    import json

    from camproj.app.grasp import GraspOptions, grasp_selected, start_trial
    from camproj.app.select import ask
    from camproj.feedback.choice import FixedChoice
    from camproj.scenes import default_scene_path
    from camproj.sim.rig import SimRig
    from camproj.sim.scene import load_scene

    cal = calibration[0]
    with SimRig(load_scene(default_scene_path())) as rig:
        start_trial(rig)
        shown, answer = ask(rig, cal, FixedChoice(4))
        opts = GraspOptions(record=False, fault=kind, fault_at_s=0.4, fault_seed=1)
        out = tmp_path if kind == "person" else None  # the outputs' figures take seconds
        result = grasp_selected(rig, rig.truth, cal, hand_eye, shown, 4, opts, out)
        assert result["state"] == EXPECTED[kind], result["failure"]
        assert np.abs(rig.arm.joint_velocities()).max() < 0.02
        assert result["arm_speed_at_end_rad_s"] < 0.02
    saved = json.loads((tmp_path / "grasp.json").read_text()) if out else result
    assert saved["events"][-1]["state"] == EXPECTED[kind]
    assert saved["fault"]["injected_at_s"] is not None
    assert saved["events"][-1]["t_s"] >= saved["fault"]["injected_at_s"] - 0.1
    if kind == "person":
        assert [e["state"] for e in saved["events"]][:1] == ["reduced speed"]
        with open(tmp_path / "tool.csv") as f:
            rows = list(csv.reader(f))[1:]
        table = [[*map(float, r[:9]), float(r[9]) if r[9] else None] for r in rows]
        assert any(r[9] is not None and r[9] < 0.5 for r in table)  # the person came near
        assert count_person_speed_violations(table) == 0
        assert saved["person_speed_violations"] == 0


@pytest.fixture(scope="module")
def hand_eye(calibration):
    from camproj.app.setup import hand_eye_cached
    from camproj.scenes import default_scene_path
    from camproj.sim.scene import load_scene

    return hand_eye_cached(load_scene(default_scene_path()), calibration[0])
