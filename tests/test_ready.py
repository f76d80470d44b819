"""Grasping as a user runs it (issue 12): the rig's set-up cache, the ready pose, controlled
joint motions, the viewpoint before the servo, hard starts, tool.csv."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from camproj.scenes import default_scene_path
from camproj.servo.params import DEFAULT
from camproj.sim.devices import synchronised_trapezoid, trapezoid_s
from camproj.sim.rig import SimRig
from camproj.sim.scene import load_scene, parse_scene


def test_setup_cache_is_keyed_by_the_rig_and_reused(tmp_path, monkeypatch, calibration):
    """A calibration folder per rig configuration: the same rig reads the kept file, a
    rig with another device pose gets another folder; a folder given is filled."""
    from camproj.app import setup

    monkeypatch.setenv(setup.CACHE_ENV, str(tmp_path / "cache"))
    a = parse_scene({"name": "a", "objects": []})
    b = parse_scene({"name": "b", "objects": [{"shape": "box", "size": [0.05, 0.05, 0.05],
                                                "xy": [0.0, 0.0]}]})  # fmt: skip
    c = parse_scene({"name": "c", "objects": [],
                     "camera": {"position_table": [0.02, -0.72, 0.52]}})  # fmt: skip
    assert setup.rig_key(a) == setup.rig_key(b)  # objects are not the rig
    assert setup.rig_key(a) != setup.rig_key(c)
    folder = setup.rig_folder(a)
    folder.mkdir(parents=True)
    calibration[0].save(folder / "calibration.json")  # as `camproj calibrate` leaves it
    got = setup.rig_setup(b, hand_eye=False)
    assert got.folder == folder
    assert json.dumps(got.calibration.to_dict()) == json.dumps(calibration[0].to_dict())


def test_synchronised_trapezoid_respects_the_limits():
    v = np.array([2.0, 1.0, 3.0])
    a = np.array([10.0, 5.0, 20.0])
    for dq in (np.array([1.0, -0.5, 0.2]), np.array([0.01, 0.0, -0.02])):
        V, A, T = synchronised_trapezoid(dq, v, a)
        t = np.linspace(0, T, 2001)
        s, sd = np.array([trapezoid_s(x, V, A, T) for x in t]).T
        assert abs(s[0]) < 1e-9 and abs(s[-1] - 1) < 1e-9 and np.all(np.diff(s) >= -1e-12)
        assert np.all(np.abs(dq)[:, None] * sd[None] <= v[:, None] + 1e-9)
        acc = np.diff(sd) / np.diff(t)
        assert np.all(np.abs(dq)[:, None] * np.abs(acc)[None] <= a[:, None] * 1.01)


def test_move_to_is_a_controlled_motion_within_the_joint_limits():
    """No joint is placed: the physics moves the arm, at most at the rate limits, and it
    arrives."""
    with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
        arm = rig.arm
        arm.reset_to(np.array(DEFAULT.start.ready_q))
        goal = np.array(DEFAULT.start.ready_q) + [0.4, 0.2, -0.3, 0.3, 0.2, -0.2, 0.5]
        seen = []
        step = rig.world.step

        def spy(n=1):
            step(n)
            seen.append((n, arm.joint_positions()))

        rig.world.step = spy
        arm.move_to(goal)
        q = np.array([x for _, x in seen])
        n = np.array([k for k, _ in seen])
        rate = np.abs(np.diff(q, axis=0)) * 240.0 / n[1:, None]
        V, A, T = synchronised_trapezoid(goal - q[0], arm.max_velocity_rad_s,
                                         arm.max_acceleration_rad_s2)  # fmt: skip
        assert T > 0.2 and n.sum() >= T * 240  # it took the profile's time
        assert np.all(rate <= arm.max_velocity_rad_s * 1.05)
        assert np.abs(arm.joint_positions() - goal).max() < 0.01


def _read_tool(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    p = np.array([[float(r[k]) for k in "xyz"] for r in rows])
    return t, p


def _check_tool_csv(path, v_max):
    t, p = _read_tool(path)
    assert len(t) > 50 and np.all(np.diff(t) > 0)
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    allowed = v_max * np.diff(t)
    # 10 % for the joint controllers' tracking of the commanded rates
    assert np.all(step <= 1.1 * allowed + 1e-4), float(np.max(step / allowed))
    return t, p


def test_true_tool_speed_near_the_person_stays_under_the_iso_bound():
    """The tool's true speed (the simulator's tool pose at every control step, as in
    tool.csv) within 0.5 m of the hand-over point is at most 0.25 m/s (ISO 10218-1)
    with the realistic joints, which run faster than commanded and lag: a gross motion
    entering the zone at full speed from outside it, and a straight tool motion inside
    it asked for twice the bound. The motions do reach the bound's neighbourhood (not
    a test passed by standing still), and the joints' rate gain was measured."""
    from camproj.eval.speed import joint_rate_ratios, zone_entry_speeds

    with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
        z = zone_entry_speeds(rig)
        ratio = joint_rate_ratios(rig, np.array([0.2, 0.2, -0.1, 0.3, 0.2, -0.2, 0.3]))
    speed, near = z["speed_m_s"], z["near"]
    assert near.sum() > 20 and (~near).sum() > 5
    assert speed[~near].max() > 0.4  # it came in fast
    assert 0.2 < speed[near].max() <= 0.25, float(speed[near].max())
    # the joints do run faster than commanded, and the motion measured it
    assert ratio[-1] > 1.02
    assert 1.0 < z["rate_gain"] < DEFAULT.motion.rate_gain_prior
    assert abs(z["rate_gain"] - ratio[-1]) < 0.02


@pytest.fixture(scope="module")
def rig_setup_default(calibration):
    from camproj.app.setup import rig_setup

    return rig_setup(load_scene(default_scene_path()), calibration[1])


def test_ready_pose_grasp_end_to_end(tmp_path, rig_setup_default):
    """`camproj grasp`'s session from the ready pose on the default scene's object 4 with
    SIPVS: the servo from tens of centimetres to within the issue's bounds (against the
    simulator's truth), the grasp, the hand-over at most 0.25 m/s near the person (the
    tool's true motion); tool.csv has no jump beyond the speed limit; the grasp is graded
    against the true object; every output is written."""
    from camproj.app.grasp import GraspOptions, run_grasp

    out = tmp_path / "g"
    st = rig_setup_default
    res = run_grasp(load_scene(default_scene_path()), st.calibration, st.hand_eye, out, 4,
                    GraspOptions("sipvs", start="ready", record=True),
                    rerun=out / "grasp.rrd" if _has_rerun() else None)  # fmt: skip
    assert res["failure"] is None, res
    assert res["final_image_error_px"] <= 2.0
    assert res["final_translation_error_m"] <= 0.005 and res["final_rotation_error_deg"] <= 1.0
    assert res["grasped"] and res["delivered"]
    assert 0 < res["measured_peak_tool_speed_near_person_m_s"] <= 0.25
    assert res["start"] == "ready" and res["refusal"] is None and res["approach"] == "top"
    assert res["initial_translation_error_m"] > 0.10
    assert res["features_stayed_in_view"]
    assert res["success"], res
    assert res["true_grasp_translation_error_m"] < 0.01
    assert res["neighbours_moved"] == 0
    assert json.loads((out / "grasp.json").read_text()) == res
    rows = (out / "servo.csv").read_text().strip().splitlines()
    assert len(rows) == res["steps"] + 1 and rows[0].startswith("time_s,translation_error_m")
    for name in ("convergence.png", "wrist_initial.png", "wrist_final.png", "grasp.gif"):
        assert (out / name).stat().st_size > 1000, name
    assert (out / "select" / "pattern.json").exists()
    t, p = _check_tool_csv(out / "tool.csv", DEFAULT.motion.v_max_m_s)
    assert t[-1] > 5.0
    if _has_rerun():  # `grasp --rerun`: the recording read back (tests/test_rerun.py)
        _check_grasp_recording(out / "grasp.rrd", res)


def _has_rerun():
    import importlib.util

    return importlib.util.find_spec("rerun") is not None


def _check_grasp_recording(path, res):
    """Every control step's wrist view, tracked and goal points, estimated and true
    errors; the camera's and tool's trajectories and the arm over the steps and the
    motion's ticks; the round shown: frame, cloud, table, objects, patterns, bitmap."""
    import collections

    from rerun.chunk import RrdReader

    n = collections.Counter()
    for chunk in RrdReader(str(path)).stream():
        n[str(chunk.entity_path)] += chunk.num_rows
    steps = res["steps"]
    for e in ("world/wrist/image/rgb", "world/wrist/image/tracked", "world/wrist/image/goal",
              "errors/image_px", "errors/translation_m", "errors/rotation_deg"):  # fmt: skip
        assert n[f"/{e}"] == steps, (e, n[f"/{e}"], steps)
    assert n["/errors/true_image_px"] == len(res["error_curve"])
    for e in ("world/wrist", "world/trajectory/tool", "world/arm"):
        assert n[f"/{e}"] > steps, (e, n[f"/{e}"], steps)  # the motion's ticks besides
    assert n["/world/trajectory/camera"] == n["/world/wrist"] - 1  # a line from 2 points
    for e in ("kinect/image/rgb", "kinect/image/depth", "cloud", "table", "projector",
              "projector/image/bitmap"):  # fmt: skip
        assert n[f"/world/{e}"] == 1, (e, n)
    assert n["/world/patterns/4"] == 1 and n["/world/objects/4"] == 1


def test_hard_start_grasp(tmp_path, rig_setup_default):
    """A hard start (drawn 20-50 cm from the goal, rolled, tilted): SIPVS servoes from it."""
    from camproj.app.grasp import GraspOptions, run_grasp

    out = tmp_path / "h"
    st = rig_setup_default
    res = run_grasp(load_scene(default_scene_path()), st.calibration, st.hand_eye, out, 4,
                    GraspOptions("sipvs", start="random", start_seed=1, record=False))  # fmt: skip
    assert res["start"] == "random" and res["failure"] is None, res
    assert 0.15 <= res["initial_translation_error_m"] <= 0.55
    assert res["converged"], res
    _check_tool_csv(out / "tool.csv", DEFAULT.motion.v_max_m_s)


def test_viewpoint_candidates_look_down_at_the_arrow_turned_as_in_the_goal_image():
    """The first candidate: above the arrow's centre, its optical axis down the table
    normal, the arrow's a→b in the image along the goal image's, all four vertices in view."""
    from camproj.frames import look_at
    from camproj.servo.goal import goal_image
    from camproj.servo.viewpoint import sees, viewpoint_candidates

    K = np.array([[457.0, 0, 320.0], [0, 457.0, 240.0], [0, 0, 1]])
    plane = np.array([0.0, 0.0, 1.0, 0.8])  # z = -0.8, normal up
    pts = np.array([[0.0, 0.0, -0.8], [0.14, 0.0, -0.8], [0.06, -0.035, -0.8],
                    [0.06, 0.035, -0.8]])  # fmt: skip
    T_goal = look_at([0.25, 0.1, -0.55], [0.07, 0.0, -0.8], up=(0, 1, 0))
    goal_px = goal_image(pts, T_goal, K)
    T_w_a = np.eye(4)
    T_w_a[:3, 3] = [0.6, 0.0, -0.8]
    cands = viewpoint_candidates(pts, plane, T_w_a, K, goal_px)
    T = cands[0]
    assert np.allclose(T[:3, 2], [0, 0, -1], atol=1e-9)
    assert np.allclose(T[:2, 3], pts.mean(axis=0)[:2], atol=1e-9)
    px = goal_image(pts, T, K)
    d, g = px[1] - px[0], goal_px[1] - goal_px[0]
    assert np.degrees(np.arccos(d @ g / np.linalg.norm(d) / np.linalg.norm(g))) < 0.1
    assert sees(T, pts, K, (640, 480), 60.0)
    assert len(cands) == len(DEFAULT.view.heights_m) * len(DEFAULT.view.turns_deg) * len(
        DEFAULT.view.tilts_deg
    )


def test_clutter_and_novel_plans_and_the_neighbours_moved_count(calibration):
    """`--clutter` scenes hold an occluding pair (from the library when the pool is novel
    meshes only); `--objects novel` draws from random_urdfs 600-699 only; a neighbour of
    the target pushed 2 cm counts in `neighbours_moved`, one left alone does not."""
    import pybullet as pb

    from camproj.eval.grasp import GraspTruth
    from camproj.frames import inv_T, transform_points
    from camproj.sim.generator import generate_scene
    from camproj.trials.grasp_study import grasp_plan

    novel = grasp_plan(2, ("ready",), ("sipvs",), seed=6, objects=["novel"])
    names = [o["name"] for s in novel for o in s.spec["scene"]["objects"]]
    assert names and all(600 <= int(n.split("_")[1]) <= 699 for n in names)
    assert {s.spec["objects"] for s in novel} == {"novel"}
    occ = grasp_plan(1, ("ready",), ("sipvs",), seed=6, objects=["novel"], clutter=True)
    assert occ[0].spec["clutter"] and occ[0].key.startswith("multi-") and "-occ-" in occ[0].key

    scene = generate_scene(14000, kind="multi", occlusion=True)
    with SimRig(scene, sensors="ideal") as rig:
        objs = rig.truth.objects()
        target = objs[0]
        p_w = transform_points(inv_T(rig.truth.T_table_w()),
                               np.array([target["position_table"]]))[0]  # fmt: skip
        grade = GraspTruth.for_detection(rig.truth, rig, calibration[0], p_w, 0.15)
        assert grade.target_uid == int(target["uid"]) and grade.neighbours_moved() == 0
        other = int(objs[1]["uid"])
        pos, orn = pb.getBasePositionAndOrientation(other, physicsClientId=rig.world.client)
        pb.resetBasePositionAndOrientation(other, [pos[0] + 0.02, pos[1], pos[2]], orn,
                                           physicsClientId=rig.world.client)  # fmt: skip
        assert grade.neighbours_moved() == 1
        # the target itself moving (it is lifted) is not a neighbour moved
        pos, orn = pb.getBasePositionAndOrientation(grade.target_uid,
                                                    physicsClientId=rig.world.client)  # fmt: skip
        pb.resetBasePositionAndOrientation(grade.target_uid, [pos[0], pos[1], pos[2] + 0.1], orn,
                                           physicsClientId=rig.world.client)  # fmt: skip
        assert grade.neighbours_moved() == 1


def _detected_box(number, T_w_table, xy, size, yaw_deg=0.0):
    """A detection of a box as the Kinect would ideally give it (test set-up: the truth's
    geometry in the Kinect frame), x₁ along the box's first side."""
    from camproj.perception.detect import DetectedObject

    c, s_ = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    R = T_w_table[:3, :3]
    axes = R @ np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    p = T_w_table[:3, :3] @ np.array([xy[0], xy[1], 0.0]) + T_w_table[:3, 3]
    corners = [p + sx * size[0] / 2 * axes[:, 0] + sy * size[1] / 2 * axes[:, 1]
               for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]  # fmt: skip
    return DetectedObject(number, p, axes[:, 0], axes[:, 1], axes, p + size[2] / 2 * axes[:, 2],
                          np.array(size, dtype=float), np.ones(3), 1000, (0, 0, 1, 1), number,
                          footprint_w=np.array(corners))  # fmt: skip


def test_side_grasp_chosen_for_a_tall_object_with_a_neighbour_at_its_narrow_side(calibration):
    """A 14 cm box with a 12 cm neighbour 6 mm off its narrow side: the top-down fingers
    would come down on the neighbour (a 6 cm one stays below them: top-down), so the
    side approach is chosen, from the free side, the fingers across the box's long
    side, reachable by the arm; with the neighbour gone, top-down. The detections are
    the boxes' true geometry (the Kinect merges such close pairs often: the perception
    issue's matter). The side motion itself is not built (servo/approach.py)."""
    from camproj.app.setup import rig_setup
    from camproj.frames import inv_T
    from camproj.servo.approach import choose_approach

    # the neighbour 12 cm tall: above the fingertips at the top grasp (10.5 cm up less 7 mm)
    boxes = [((0.0, -0.1), (0.07, 0.035, 0.14)), ((0.0, -0.1485), (0.05, 0.05, 0.12))]
    scene = parse_scene({"name": "side", "objects": [
        {"shape": "box", "size": list(size), "xy": list(xy)} for xy, size in boxes]})  # fmt: skip
    st = rig_setup(scene, calibration[1])
    cal, he = st.calibration, st.hand_eye
    with SimRig(scene) as rig:
        rig.arm.reset_to(np.asarray(DEFAULT.start.ready_q))
        T_w_table = inv_T(rig.truth.T_table_w())
        tall, other = (_detected_box(i + 1, T_w_table, xy, size) for i, (xy, size) in
                       enumerate(boxes))  # fmt: skip
        T_e_t = rig.gripper.tool_in_hand()
        ap = choose_approach(rig.arm, he.T_w_a, T_e_t, tall, [other], cal.plane_w,
                             DEFAULT.motion.open_m)  # fmt: skip
        assert ap.kind == "side", ap.why
        x_t, z_t = ap.T_w_t[:3, 0], ap.T_w_t[:3, 2]
        n = cal.plane_w[:3] / np.linalg.norm(cal.plane_w[:3])
        assert abs(z_t @ n) < 1e-6 and abs(x_t @ n) > 0.999  # horizontal approach, x vertical
        assert z_t @ (T_w_table[:3, :3] @ [0.0, -1.0, 0.0]) > 0.99  # from the free side
        centre = T_w_table[:3, :3] @ [0.0, -0.1, 0.105] + T_w_table[:3, 3]
        assert np.linalg.norm(ap.T_w_t[:3, 3] - centre) < 1e-3  # 3.5 cm under the top
        top = choose_approach(rig.arm, he.T_w_a, T_e_t, tall, [], cal.plane_w,
                              DEFAULT.motion.open_m)  # fmt: skip
        assert top.kind == "top" and top.T_w_t is None
        # a 6 cm neighbour there stays below the fingertips: top-down
        short = _detected_box(2, T_w_table, boxes[1][0], (0.05, 0.05, 0.06))
        assert choose_approach(rig.arm, he.T_w_a, T_e_t, tall, [short], cal.plane_w,
                               DEFAULT.motion.open_m).kind == "top"  # fmt: skip
        low = _detected_box(1, T_w_table, (0.0, -0.1), (0.07, 0.035, 0.05))
        refused = choose_approach(rig.arm, he.T_w_a, T_e_t, low, [other], cal.plane_w,
                                  DEFAULT.motion.open_m)  # fmt: skip
        assert refused.kind == "refused" and refused.why.startswith("blocked"), refused.why


def test_the_hand_body_beside_a_low_target_blocks_the_top_grasp():
    """A layout like round 3's held-out 48008, built from the geometry: a 2 cm-tall
    target and, 11 cm off its centre along the closing axis, a 7.6 cm-tall neighbour.
    The open fingers (5.2 mm beyond the 80 mm opening's half) stay clear of it, the
    hand's body (±0.104 m along that axis, its lowest point 3.9 cm above the tool point,
    which is 1 cm above the table) comes down on it: the hand named. The hand turned
    about its axis clears it (the 3 cm target fits the turned fingers); a target that
    fills the opening is refused. A neighbour lower than the hand's body there, or 16 cm
    off, or off across the closing axis, does not block."""
    from camproj.servo import approach as ap

    depth, K, labels, T, n = _looked_down_at(
        [(1, (-0.025, 0.025), (-0.015, 0.015), 0.02), (2, (-0.035, 0.035), (0.075, 0.145), 0.076)]
    )
    seen = (depth, K, labels)
    target = _detected_box(1, T, (0.0, 0.0), (0.05, 0.03, 0.02))
    orange = _detected_box(2, T, (0.0, 0.11), (0.07, 0.07, 0.076))
    open_m = DEFAULT.motion.open_m
    assert open_m / 2 + ap.FINGER_M < 0.11 - 0.035  # the fingers alone would pass it
    why = ap.top_blocked(target, [orange], open_m)
    assert why == "the hand's body would come down on object 2"
    got = ap.choose_approach(None, T, T, target, [orange], n, open_m, seen)
    # the 3 cm-wide target leaves the fingers room to turn the hand off the orange
    assert got.kind == "top" and got.turn_rad != 0.0 and "hand's body" in got.why
    wide = _detected_box(1, T, (0.0, 0.0), (0.10, 0.075, 0.02))  # fills the opening
    assert ap.top_blocked(wide, [orange], open_m) == "the hand's body would come down on object 2"
    got = ap.choose_approach(None, T, T, wide, [orange], n, open_m, seen)
    assert got.kind == "refused" and "hand's body" in got.why and "too low" in got.why
    assert not ap.top_blocked(target, [_detected_box(2, T, (0.0, 0.11), (0.07, 0.07, 0.03))],
                              open_m)  # fmt: skip
    assert not ap.top_blocked(target, [_detected_box(2, T, (0.0, 0.16), (0.07, 0.07, 0.076))],
                              open_m)  # fmt: skip
    assert not ap.top_blocked(target, [_detected_box(2, T, (0.11, 0.0), (0.07, 0.07, 0.076))],
                              open_m)  # fmt: skip
    # a tall neighbour off across the closing axis reaches link 7 (0.0905 m about the axis)
    tower = _detected_box(2, T, (0.12, 0.0), (0.07, 0.07, 0.20))
    assert ap.top_blocked(target, [tower], open_m) == "link 7 would come down on object 2"
    assert ap.choose_approach(None, T, T, target, [], n, open_m, seen).kind == "top"


def test_the_descent_turns_the_hand_when_joint_7_would_cross_its_limit():
    """From the ready pose with joint 7 at 0.5 % of its range from its upper limit, the
    10 cm descent's joint path would not keep the room: the hand is turned by 180° about
    its axis (joint 7 by −π; the same tool point, the fingers' closing line the same).
    From the ready pose as it is: no turn. A descent the arm cannot reach: the named
    failure, before any motion."""
    from camproj.frames import make_T
    from camproj.servo.deliver import DESCENT_ROOM, descent_start
    from camproj.servo.failures import GraspFailure

    scene = parse_scene({"name": "empty", "objects": []})
    with SimRig(scene) as rig:
        arm, T_e_t = rig.arm, rig.gripper.tool_in_hand()
        damping = DEFAULT.motion.damping
        down_by = make_T(np.eye(3), [0.0, 0.0, DEFAULT.servo.pregrasp_m])
        q = np.asarray(DEFAULT.start.ready_q, dtype=float).copy()
        arm.reset_to(q)
        T_a_t = arm.hand_pose() @ T_e_t
        assert descent_start(arm, T_a_t, T_a_t @ down_by, damping) is None
        span = arm.upper_rad[6] - arm.lower_rad[6]
        q[6] = arm.upper_rad[6] - 0.005 * span
        arm.reset_to(q)
        assert arm.limit_margin(arm.joint_positions()) < DESCENT_ROOM
        T_a_t = arm.hand_pose() @ T_e_t
        q_turn = descent_start(arm, T_a_t, T_a_t @ down_by, damping)
        assert q_turn is not None
        assert abs(q_turn[6] - (q[6] - np.pi)) < 1e-3 and np.allclose(q_turn[:6], q[:6], atol=1e-3)
        arm.reset_to(q_turn)
        T_turned = arm.hand_pose() @ T_e_t
        assert np.linalg.norm(T_turned[:3, 3] - T_a_t[:3, 3]) < 1e-3
        assert T_turned[:3, 2] @ T_a_t[:3, 2] > 0.9999  # the same approach axis
        assert T_turned[:3, 1] @ T_a_t[:3, 1] < -0.9999  # the closing axis reversed
        arm.reset_to(q)
        with pytest.raises(GraspFailure, match="joint limit"):
            descent_start(arm, T_a_t, T_a_t @ make_T(np.eye(3), [0.0, 0.0, 2.0]), damping)


def test_a_blocked_top_grasp_turns_the_hand_where_the_target_fits_the_turned_fingers():
    """Built from the geometry (not from a study's numbers): a round 6 cm target 3 cm
    tall, a 9 cm cup 9 cm off its centre along the closing axis. Untouched, the hand's
    body (±0.104 m along that axis, 3.9 cm above the tool point) comes down on the cup;
    a round target fits the fingers at any turn, so the hand is turned until it clears
    (by 90° at most) and the turned check is clear. A 7 × 10 cm box (a sponge) in the
    same place has no turn that fits the 80 mm opening: refused, as before. A 3 cm wide
    bar may turn only while its span leaves 10 mm per finger (10°, not 30°)."""
    from camproj.servo import approach as ap

    depth, K, labels, T, n = _looked_down_at(
        [(1, (-0.03, 0.03), (-0.03, 0.03), 0.03), (2, (-0.036, 0.036), (0.054, 0.126), 0.09)]
    )
    seen = (depth, K, labels)
    open_m = DEFAULT.motion.open_m
    cup = _detected_box(2, T, (0.0, 0.09), (0.072, 0.072, 0.09))
    disc = _detected_box(1, T, (0.0, 0.0), (0.06, 0.06, 0.03))
    ring = np.linspace(0, 2 * np.pi, 36, endpoint=False)
    disc.footprint_w = np.column_stack([0.03 * np.cos(ring), 0.03 * np.sin(ring), 0 * ring])
    assert ap.top_blocked(disc, [cup], open_m) == "the hand's body would come down on object 2"
    got = ap.choose_approach(None, T, T, disc, [cup], n, open_m, seen)
    assert got.kind == "top" and got.turn_rad != 0.0 and "turned" in got.why
    assert abs(got.turn_rad) <= np.pi / 2 + 1e-9
    assert not ap.top_blocked(disc, [cup], open_m, got.turn_rad)
    # the turned closing line points away from the cup: the cup's centre is farther
    # across it than the hand's half depth plus the margin
    x1t, x2t = ap.turned_axes(disc, got.turn_rad)
    assert abs(np.array([0.0, 0.09, 0.0]) @ x1t) > ap.HAND_HALF_DEPTH_M + ap.CLEAR_M
    sponge = _detected_box(1, T, (0.0, 0.0), (0.10, 0.07, 0.035))
    assert all(not ap.turn_fits(sponge, np.radians(d), open_m) for d in ap.TOP_TURNS_DEG)
    assert ap.choose_approach(None, T, T, sponge, [cup], n, open_m, seen).kind == "refused"
    bar = _detected_box(1, T, (0.0, 0.0), (0.12, 0.03, 0.02))
    assert ap.turn_fits(bar, np.radians(10.0), open_m)  # 0.03 cos + 0.12 sin = 0.050
    assert not ap.turn_fits(bar, np.radians(30.0), open_m)  # 0.086: past the opening


def test_the_hand_turns_by_joint_7_as_the_clearance_check_assumes():
    """The turned top grasp's convention against the arm: the tool frame at the ready
    pose read as the goal's (seed Eq. 3: tool x = x₁, y = −x₂, z = −x₃); joint 7 turned
    by the chosen turn (descent_start) puts the tool's closing axis along the check's
    turned x₂′, the tool point where it was. A turn past joint 7's limit is taken 180°
    the other way (the same closing line)."""
    from camproj.frames import make_T
    from camproj.perception.detect import DetectedObject
    from camproj.servo import approach as ap
    from camproj.servo.deliver import descent_start

    scene = parse_scene({"name": "empty", "objects": []})
    with SimRig(scene) as rig:
        arm, T_e_t = rig.arm, rig.gripper.tool_in_hand()
        damping = DEFAULT.motion.damping
        q = np.asarray(DEFAULT.start.ready_q, dtype=float).copy()
        arm.reset_to(q)
        T_a_t = arm.hand_pose() @ T_e_t
        R = T_a_t[:3, :3]
        axes = np.column_stack([R[:, 0], -R[:, 1], -R[:, 2]])
        p = T_a_t[:3, 3]
        obj = DetectedObject(1, p, axes[:, 0], axes[:, 1], axes, p, np.array([0.05, 0.03, 0.02]),
                             np.ones(3), 1000, (0, 0, 1, 1), 1)  # fmt: skip
        down = T_a_t @ make_T(np.eye(3), [0.0, 0.0, DEFAULT.servo.pregrasp_m])
        for deg in (30.0, -60.0, 90.0):
            turn = np.radians(deg)
            q_turn = descent_start(arm, T_a_t, down, damping, turn)
            assert q_turn is not None
            arm.reset_to(q_turn)
            T_turned = arm.hand_pose() @ T_e_t
            arm.reset_to(q)
            assert np.linalg.norm(T_turned[:3, 3] - p) < 1e-3
            assert abs(T_turned[:3, 1] @ ap.turned_axes(obj, turn)[1]) > 0.9999
        # joint 7 near its upper limit: +90° lies past it, taken as -90°
        span = arm.upper_rad[6] - arm.lower_rad[6]
        q[6] = arm.upper_rad[6] - 0.1 * span
        arm.reset_to(q)
        T_a_t = arm.hand_pose() @ T_e_t
        down = T_a_t @ make_T(np.eye(3), [0.0, 0.0, DEFAULT.servo.pregrasp_m])
        q_turn = descent_start(arm, T_a_t, down, damping, np.pi / 2)
        assert q_turn is not None and abs(q_turn[6] - (q[6] - np.pi / 2)) < 1e-3


def _looked_down_at(boxes, f=525.0, size=(480, 640), table_z=0.9):
    """A depth frame and region image of boxes on a table, the camera 0.9 m above it
    looking straight down (test geometry: the Kinect frame's z down the table normal,
    table x, y as the camera's x, -y): each pixel reads the highest box top its ray
    meets, else the table. ``boxes``: (label, (x0, x1), (y0, y1), height) in table
    coordinates. Returns (depth, K, labels, T_w_table, plane_w)."""
    H, W = size
    K = np.array([[f, 0.0, W / 2], [0.0, f, H / 2], [0.0, 0.0, 1.0]])
    v, u = np.mgrid[0:H, 0:W]
    rx, ry = (u - K[0, 2]) / f, (v - K[1, 2]) / f
    depth = np.full((H, W), table_z)
    labels = np.zeros((H, W), dtype=np.int32)
    for label, (x0, x1), (y0, y1), h in sorted(boxes, key=lambda b: -b[3]):
        z = table_z - h
        x, y = rx * z, -ry * z
        hit = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1) & (labels == 0)
        depth[hit], labels[hit] = z, label
    T_w_table = np.diag([1.0, -1.0, -1.0, 1.0])
    T_w_table[2, 3] = table_z
    return depth, K, labels, T_w_table, np.array([0.0, 0.0, -1.0, table_z])


def test_a_turn_is_taken_only_where_the_kinect_sees_the_turned_fingers_land_free():
    """Tuning scene 28000's case built from geometry: a 10 × 7 cm sponge, 3.5 cm tall,
    of which the detection holds only a 5 × 2.3 cm strip along its near side, and a 9 cm
    cup beyond it. By the footprints alone the strip fits a turned hand that clears the
    cup; in the depth frame the turned fingers come down on the sponge's top: no turn,
    refused. A 3 cm-tall block detected whole beside the same cup, in its own depth
    frame, turns."""
    from camproj.servo import approach as ap

    open_m = DEFAULT.motion.open_m
    # the detection's region: the strip; the sponge's rest another region (label 3)
    strip_px = (1, (-0.025, 0.025), (-0.035, -0.012), 0.035)
    sponge = (3, (-0.05, 0.05), (-0.035, 0.035), 0.035)
    cup = (2, (-0.036, 0.036), (0.074, 0.146), 0.09)
    depth, K, labels, T, plane = _looked_down_at([strip_px, sponge, cup])
    strip = _detected_box(1, T, (0.0, -0.0235), (0.05, 0.023, 0.035))
    cup_d = _detected_box(2, T, (0.0, 0.11), (0.072, 0.072, 0.09))
    assert ap.top_blocked(strip, [cup_d], open_m) == "the hand's body would come down on object 2"
    turns = [np.radians(d) for d in ap.TOP_TURNS_DEG]
    by_footprints = [t for t in turns if ap.turn_fits(strip, t, open_m)
                     and not ap.top_blocked(strip, [cup_d], open_m, t)]  # fmt: skip
    assert by_footprints  # the footprints alone would turn the hand
    assert all(ap.landing_unclear(strip, depth, K, plane, open_m, t, labels) for t in by_footprints)
    got = ap.choose_approach(None, T, T, strip, [cup_d], plane, open_m, (depth, K, labels))
    assert got.kind == "refused" and "hand's body" in got.why
    block = (1, (-0.02, 0.02), (-0.015, 0.015), 0.03)
    cup2 = (2, (-0.036, 0.036), (0.074, 0.146), 0.09)
    depth, K, labels, T, plane = _looked_down_at([block, cup2])
    whole = _detected_box(1, T, (0.0, 0.0), (0.04, 0.03, 0.03))
    cup_d = _detected_box(2, T, (0.0, 0.11), (0.072, 0.072, 0.09))
    got = ap.choose_approach(None, T, T, whole, [cup_d], plane, open_m, (depth, K, labels))
    assert got.kind == "top" and got.turn_rad != 0.0
    assert not ap.landing_unclear(whole, depth, K, plane, open_m, got.turn_rad, labels)
