"""COERSU's pick on the simulated arm (seed 002, Secs. 3.3-3.7): one end-to-end pick, the
verification when the target is taken away after recognition, the two-height geometry
against the simulator's true camera ray, the tactile reading, and the CLI's bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from camproj.app import coersu as ac
from camproj.cli import main
from camproj.coersu import geometry as geo
from camproj.coersu import recognition as rec
from camproj.coersu.pick import ArmTool, PickParams, touch_down
from camproj.coersu.segmentation import TUNED_PARAMS
from camproj.errors import InputError
from camproj.sim.coersu_rig import CoersuSimRig

FAST = [("cucumber", (0.02, 0.06), 35.0), ("egg", (-0.18, 0.10), 0.0)]


@pytest.fixture(scope="module")
def store():
    return ac.train_prototypes(TUNED_PARAMS, names=["cucumber", "egg"], poses=3)


def test_the_pick_trains_the_studies_default_features(store):
    assert store.feature_names == rec.FEATURE_SETS[rec.DEFAULT_FEATURE_SET] == rec.FEATURES_WIDTH


def test_cli_refuses_prototypes_of_another_feature_set(tmp_path, capsys):
    """A store of the seed's seven, given to classify and pick (default: the width set),
    exits 2 naming ``features``; the same file with ``--coersu-features seed`` loads."""
    rng = np.random.default_rng(0)
    path = tmp_path / "seed7.json"
    rec.train([(n, rng.random(7)) for n in ("egg", "kiwi", "egg")], features=rec.FEATURES).save(
        path
    )
    assert json.loads(path.read_text())["feature_set"] == "seed"
    for action in ("classify", "pick"):
        rc = main(["coersu", action, "--out", str(tmp_path / "o"), "--prototypes", str(path)])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and "features" in err and "'seed'" in err and len(err.splitlines()) == 1
    assert ac.load_store(str(path), TUNED_PARAMS, "seed").feature_names == rec.FEATURES
    # a file whose recorded set does not name its columns is refused naming that field
    d = json.loads(path.read_text())
    d["feature_set"] = "width"
    with pytest.raises(InputError, match="feature_set"):
        rec.PrototypeStore.from_dict(d)


def test_end_to_end_pick(tmp_path, store):
    res = ac.run_pick(None, "cucumber", tmp_path, store, TUNED_PARAMS, (0.03, 3.0), 1,
                      placements=FAST)  # fmt: skip
    assert res["label"] == "cucumber" and res["true_label"] == "cucumber"
    assert res["success"], res
    assert res["xy_error_m"] < 0.01 and res["yaw_error_deg"] < 5.0
    assert res["frames"] <= 25
    # the grip force limit holds on the realistic hand too (its own drive is 35 N); the
    # coupled fingers share the held object's load, so one finger's contact may exceed
    # its drive's limit by that load (16.1 N measured here with the coupling)
    assert res["peak_grip_force_n"] <= PickParams().firm_force_n + 2.0
    # the coupled fingers hold the object still in the 2 s hold (it slid 13.6 mm before)
    assert res["hold_slip_m"] is not None and res["hold_slip_m"] < 0.002
    assert (tmp_path / "rvs.csv").read_text().count("\n") >= 3
    assert (tmp_path / "strip.png").exists()
    assert json.loads((tmp_path / "pick.json").read_text())["alignments"]


def test_removed_target_is_detected_missing(tmp_path, store):
    res = ac.run_pick(None, "cucumber", tmp_path, store, TUNED_PARAMS, (0.03, 3.0), 1,
                      placements=FAST, remove_after_recognition=True, pictures=False)  # fmt: skip
    assert not res["success"]
    assert res["failure"] == "target_missing"
    assert res["verification"][0]["result"].startswith("table touched")


def test_two_height_geometry_on_the_true_ray():
    """Two tool points on the true camera's ray through a table point, found in the
    simulator by aligning the tooltip's projection through the true pose; the
    correction lands on the point even when the aligned points were found through a
    coarse model."""
    with CoersuSimRig([], seed=0) as rig:
        K = rig.kinect.intrinsics.K
        T_true = rig.kinect_pose_surveyed
        true_cam = geo.CoarseCamera(K, T_true)
        target = np.array([0.05, 0.05, 0.0])
        C = T_true[:3, 3]
        pts = []
        for h in (0.25, 0.12):
            lam = (h - C[2]) / (target[2] - C[2])
            P = C + lam * (target - C)
            tool = ArmTool(rig.arm, rig.gripper)
            assert tool.move(P, 0.0)
            got = tool.position()
            assert np.linalg.norm(got - P) < 0.005
            # the simulator's tool point projects onto the target's pixel
            assert np.linalg.norm(true_cam.project(got) - true_cam.project(target)) < 3.0
            pts.append(got)
        res = geo.two_height_target(pts[0], pts[1], 0.0)
        assert np.linalg.norm(res["target"][:2] - target[:2]) < 0.008


def test_tactile_touch_finds_the_table():
    with CoersuSimRig([], seed=0) as rig:
        tool = ArmTool(rig.arm, rig.gripper)
        rig.gripper.set_opening(0.0)
        assert tool.move(np.array([0.0, 0.3, 0.08]), 0.0)
        free = rig.gripper.finger_forces_n()
        assert free.shape == (2,) and np.all(free < 0.3)
        z, peak = touch_down(tool, 0.0, -0.05, PickParams())
        assert z is not None and -0.01 < z < 0.02 and peak > PickParams().touch_force_n


@pytest.mark.parametrize(
    "argv, field",
    [
        (["pick", "--camera-error", "3"], "--camera-error"),
        (["pick", "--target", "teapot"], "--target"),
        (["classify", "--scene", "missing.json"], "scene"),
        (["tune", "--pop", "1"], "--pop"),
    ],
)
def test_cli_bad_input_exits_2(tmp_path, capsys, argv, field):
    rc = main(["coersu", argv[0], "--out", str(tmp_path / "o"), *argv[1:]])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and field in err and len(err.splitlines()) == 1


def test_cli_tune_writes_its_outputs(tmp_path):
    out = tmp_path / "t"
    assert (
        main(["coersu", "tune", "--out", str(out), "--pop", "2", "--gens", "1", "--images", "1"])
        == 0
    )
    rep = json.loads((out / "params.json").read_text())
    assert rep["population"] == 2 and rep["generations"] == 1 and rep["views"] == 1
    assert (out / "ga_log.csv").read_text().count("\n") == 2  # header, the one generation
    for name in ("fitness.png", "fig5_view100.png"):
        assert (out / name).stat().st_size > 0
