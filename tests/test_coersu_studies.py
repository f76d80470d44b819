"""COERSU's object grouping (segmentation.group_objects, complete_objects) and the three
studies' plans and report tables (trials/coersu_studies.py): seconds, no simulator."""

import numpy as np
import pytest

from camproj.coersu.segmentation import complete_objects, group_objects
from camproj.trials import coersu_studies as cs
from camproj.trials.runner import TrialSpec

TABLE = (171, 159, 137)


def test_group_joins_close_fragments_and_fills_holes():
    lab = np.zeros((60, 80), np.int32)
    lab[10:20, 10:30] = 1  # one object cut in two by a 3 px gap ...
    lab[10:20, 33:50] = 2
    lab[13:16, 20:24] = 0  # ... with a highlight hole
    lab[40:50, 10:20] = 3  # another object 20 px away
    out, n = group_objects(lab, 3, gap_px=4)
    assert n == 2
    assert out[10, 10] == out[19, 49] > 0 and out[14, 21] == out[10, 10]
    assert out[45, 15] not in (0, out[10, 10])
    assert out[30, 30] == 0  # the gap's dilation gives no pixel to an object
    assert out[10:20, 30:33].max() == 0  # nor does the gap itself
    # no gap bridged, no holes filled: the kernel's three regions stay three
    out0, n0 = group_objects(lab, 3, gap_px=0, fill_holes=False)
    assert n0 == 3 and out0[14, 21] == 0


def test_group_bad_input():
    with pytest.raises(ValueError, match="labels"):
        group_objects(np.zeros((3, 3, 3), np.int32), 1)
    with pytest.raises(ValueError, match="gap_px"):
        group_objects(np.zeros((3, 3), np.int32), 1, gap_px=-1)
    out, n = group_objects(np.zeros((4, 4), np.int32), 0)
    assert n == 0 and not out.any()


def test_complete_objects_takes_unlike_pixels_touching_an_object_only():
    rgb = np.tile(np.array(TABLE, np.uint8), (60, 80, 1))
    rgb[10:20, 10:40] = (235, 199, 45)  # a lit banana flank ...
    lab = np.zeros((60, 80), np.int32)
    lab[10:20, 10:20] = 1  # ... of which the kernel kept one third
    rgb[40:45, 60:70] = (235, 199, 45)  # an unlike patch touching no object
    rgb[30, 30] = (TABLE[0] + 10, TABLE[1], TABLE[2])  # table noise within bg_tol
    m = complete_objects(lab, rgb, bg_tol=21.0)
    assert m[10:20, 10:40].all()
    assert not m[40:45, 60:70].any() and not m[30, 30]
    assert m.sum() == 300


def test_plans_are_disjoint_across_seeds_and_keys_unique():
    a = cs.view_specs(("banana", "spoon"), 3, 2, seed=0)
    b = cs.view_specs(("banana", "spoon"), 3, 2, seed=1)
    assert len(a) == 12 and len({s.key for s in a}) == 12
    pa = {(tuple(s.spec["xy_m"]), s.spec["light_seed"]) for s in a}
    pb = {(tuple(s.spec["xy_m"]), s.spec["light_seed"]) for s in b}
    assert not pa & pb
    # a pose does not depend on how many poses or objects the plan holds
    assert cs.view_specs(("spoon",), 1, 1, 0)[0].spec == a[6].spec
    picks = cs.pick_specs(2, seed=1)
    assert len({s.key for s in picks}) == len(picks) == 2 * (len(cs.PICK_LEVELS) * 2 + 2)
    assert {s.spec["disturb"] for s in picks} == {None, "removed", "moved"}
    assert {s.spec["target"] for s in picks} == set(cs.PICK_TARGETS)


def test_the_rvs5_plan_is_the_full_plans_servoed_picks_up_to_5cm_without_repeats():
    full = {s.key: s.spec for s in cs.pick_specs(5, seed=7)}
    rvs5 = cs.pick_specs(5, seed=7, plan="rvs5")
    # each a row of the full plan, unchanged: the same camera-error draw and target
    assert all(full[s.key] == s.spec for s in rvs5)
    assert {s.spec["mode"] for s in rvs5} == {"rvs"} and {s.spec["kind"] for s in rvs5} == {
        "camera_error"
    }
    assert max(s.spec["level"] for s in rvs5) == 5.0
    # 2.5 and 5 cm for every seed k; 0 cm (where the draw does not matter) only while its
    # target is new: three distinct picks
    zero = [s for s in rvs5 if s.spec["level"] == 0.0]
    assert sorted(s.spec["target"] for s in zero) == sorted(cs.PICK_TARGETS)
    assert len(rvs5) == 5 * 2 + 3
    with pytest.raises(ValueError, match="plan"):
        cs.pick_specs(1, seed=0, plan="some")


def _row(obj, pred, yaw=None, coarse=None):
    scores = {"predicted": pred}
    if yaw is not None:
        scores |= {"yaw_error_true_pose_deg": yaw, "yaw_error_coarse_deg": coarse}
    return {
        "success": obj == pred,
        "failure_reason": None,
        "scores": scores,
        "result": {"object": obj},
        "spec": {},
    }


def test_recognition_table_and_confusion():
    rows = [_row("banana", "banana", 0.5, 1.0) for _ in range(9)] + [
        _row("banana", "lemon", 3.0, 4)
    ]
    rows += [_row("lemon", "lemon") for _ in range(10)] + [_row("plate", None)]
    md = "\n".join(cs.recognition_md(rows))
    assert "| recognition | 19/21 (90.5 %) | 9/10 (90 %) | >= 98 %: not met |" in md
    assert "| banana | 9 | 1 |  |  |" in md  # columns: banana, lemon, plate, None
    assert "| plate |  |  |  | 1 |" in md
    assert "| the surveyed pose | 10 | 0.75 |" in md and "not met" in md


def test_pick_table_counts_modes_levels_and_verification():
    def pick(
        level,
        mode,
        ok,
        err_m,
        frames,
        target="egg",
        kind="camera_error",
        disturb=None,
        first="present",
    ):
        spec = {"kind": kind, "level": level, "mode": mode, "target": target, "disturb": disturb}
        scores = {
            "xy_error_m": err_m,
            "frames": frames,
            "peak_grip_force_n": 4.3,
            "hold_slip_m": 0.0004,
            "first_verification": first,
            "success": ok,
        }
        return {
            "success": ok,
            "failure_reason": None if ok else "nothing_held",
            "spec": spec,
            "scores": scores,
            "result": {},
        }

    rows = [
        pick(0.0, "rvs", True, 0.004, 9),
        pick(0.0, "open_loop", True, 0.003, 3),
        pick(10.0, "rvs", True, 0.005, 13),
        pick(10.0, "open_loop", False, 0.03, 5),
        pick(
            3.0,
            "rvs",
            True,
            None,
            12,
            kind="verification",
            disturb="removed",
            first="table touched: target not there",
        ),
    ]
    md = "\n".join(cs.pick_md(rows))
    assert "| 0 cm, 0° | 1/1 | 4.0 / 4.0 | 9 / 9 | 1/1 | 3.0 |" in md
    assert "| 10 cm, 10° | 1/1 | 5.0 / 5.0 | 13 / 13 | 0/1 | 30.0 |" in md
    assert "| removed | 1/1 | 0 | - |" in md
    assert "peak grip force max 4.30 N" in md and "slip over the 2 s hold max 0.4 mm" in md
    assert "RVS success 1/1 (100.0 %, Wilson 95 % interval 21-100 %" in md
    assert "every RVS pick that lifted (2): median 0.4 mm, max 0.4 mm" in md


def test_wilson_interval():
    lo, hi = cs.wilson_interval(19, 20)
    assert abs(lo - 0.764) < 1e-3 and abs(hi - 0.991) < 1e-3  # the textbook 19/20 case
    assert cs.wilson_interval(0, 0) == (0.0, 1.0)
    assert cs.wilson_interval(0, 5)[0] == 0.0 and cs.wilson_interval(5, 5)[1] == 1.0


def test_recognition_trial_is_registered_as_a_module_function():
    # the runner's workers import a trial by name: it must be module level
    study = cs.Study("x", [TrialSpec("k", 0, 0, {})], cs.view_trial, {})
    assert study.config()["trial"] == "camproj.trials.coersu_studies:view_trial"
