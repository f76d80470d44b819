"""Patterns on the simulated rig: where they land, no conflicts, and the choice."""

import json
import subprocess
import sys

import pytest

from camproj.cli import main
from camproj.sim.generator import generate_scene
from camproj.sim.rig import SimRig
from camproj.sim.scene import save_scene
from camproj.trials.pattern_study import pattern_scene_result


@pytest.mark.parametrize("seed, occlusion", [(5002, False), (5007, True), (5050, False)])
def test_patterns_land_where_designed_and_never_conflict(calibration, seed, occlusion):
    scene = generate_scene(seed, kind="multi", occlusion=occlusion)
    with SimRig(scene) as rig:
        result = pattern_scene_result(rig, rig.truth, calibration[0])
    assert result["overlapping_pairs"] == 0
    shown = [p for p in result["patterns"] if p["shown"]]
    assert shown
    for p in shown:
        assert not p["on_object"], p
        assert p["landing"] is not None, p
        assert p["landing"]["vertex_error_m"] <= 0.005
        assert p["landing"]["orientation_error_deg"] <= 2.0


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("s") / "scene.json"
    save_scene(generate_scene(5002, kind="multi", occlusion=False), path)
    return path


def test_select_writes_its_outputs(calibration, scene_file, tmp_path):
    out = tmp_path / "sel"
    args = ["select", "--scene", str(scene_file), "--out", str(out), "--calibration",
            str(calibration[1]), "--select", "2"]  # fmt: skip
    assert main(args) == 0
    for name in ("detections.json", "truth.json", "pattern.json", "projector.png",
                 "scene_with_patterns.png"):  # fmt: skip
        assert (out / name).is_file(), name
    pattern = json.loads((out / "pattern.json").read_text())
    assert pattern["selected"] == 2
    o = pattern["objects"][0]
    assert o["kind"] == "number" and o["shown"] and len(o["segments_table"]) >= 2
    assert len(o["segments_projector_px"]) == len(o["segments_table"])


def test_select_of_a_number_not_shown_exits_2(calibration, scene_file, tmp_path):
    args = ["select", "--scene", str(scene_file), "--out", str(tmp_path / "x"),
            "--calibration", str(calibration[1]), "--select", "42"]  # fmt: skip
    assert main(args) == 2


def _select_interactively(calibration, scene_file, tmp_path, answers):
    return subprocess.run(
        [sys.executable, "-m", "camproj.cli", "select", "--scene", str(scene_file), "--out",
         str(tmp_path / "i"), "--calibration", str(calibration[1]), "--redetect-s", "0.2"],
        input=answers, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def test_select_asks_again_on_bad_answers(calibration, scene_file, tmp_path):
    proc = _select_interactively(calibration, scene_file, tmp_path, "x\n42\n1\n")
    assert proc.returncode == 0, proc.stderr
    assert "'x' is not a number" in proc.stdout and "42 is not shown" in proc.stdout
    assert "selected 1" in proc.stdout
    assert json.loads((tmp_path / "i" / "pattern.json").read_text())["selected"] == 1


def test_select_quits_cleanly_on_end_of_input(calibration, scene_file, tmp_path):
    proc = _select_interactively(calibration, scene_file, tmp_path, "")
    assert proc.returncode == 0 and "nothing selected" in proc.stdout
