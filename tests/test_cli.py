"""The camproj command: render writes its images; bad scenes exit 2 naming the field."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from camproj.cli import main
from camproj.scenes import scene_path


def test_render_checkerboard_writes_the_four_images(tmp_path):
    out = tmp_path / "r"
    assert main(["render", "--scene", str(scene_path("two-things")), "--out", str(out)]) == 0
    rgb = cv2.imread(str(out / "rgb.png"), cv2.IMREAD_UNCHANGED)
    depth = cv2.imread(str(out / "depth.png"), cv2.IMREAD_UNCHANGED)
    proj = cv2.imread(str(out / "projector.png"), cv2.IMREAD_UNCHANGED)
    wrist = cv2.imread(str(out / "wrist_rgb.png"), cv2.IMREAD_UNCHANGED)
    assert rgb.shape == (480, 640, 3) and rgb.dtype == np.uint8
    assert wrist.shape == (480, 640, 3)
    assert depth.dtype == np.uint16 and depth.shape == (480, 640)
    valid = depth[depth > 0]
    assert 0.9 < valid.size / depth.size and 500 <= valid.min() and np.median(valid) < 2000
    assert proj.shape == (800, 1280) and set(np.unique(proj)) == {0, 255}
    meta = json.loads((out / "render.json").read_text())
    assert meta["renderer"] in ("egl", "tiny")


def test_projected_checkerboard_is_found_in_the_kinect_view(tmp_path):
    scene = tmp_path / "empty.json"
    scene.write_text(json.dumps({"name": "empty", "objects": []}))
    out = tmp_path / "r"
    assert main(["render", "--scene", str(scene), "--out", str(out)]) == 0
    grey = cv2.cvtColor(cv2.imread(str(out / "rgb.png")), cv2.COLOR_BGR2GRAY)
    found, corners = cv2.findChessboardCorners(grey, (9, 6))
    assert found and corners.shape[0] == 54


@pytest.mark.parametrize(
    "bad, field",
    [
        ({"name": "x", "objects": [{"shape": "box", "xy": [0, 0]}]}, "objects[0].size"),
        ({"name": "x", "colour": 1, "objects": []}, "colour"),
        (
            {"name": "x", "objects": [{"shape": "sphere", "radius": 0.03, "xy": [2.0, 0]}]},
            "objects[0]",
        ),
    ],
)
def test_bad_scene_exits_2_naming_the_field_and_renders_nothing(tmp_path, bad, field):
    scene = tmp_path / "bad.json"
    scene.write_text(json.dumps(bad))
    out = tmp_path / "never"
    proc = subprocess.run(
        [sys.executable, "-m", "camproj.cli", "render", "--scene", str(scene), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0]
    assert not out.exists()


def test_malformed_json_exits_2(tmp_path):
    scene = tmp_path / "bad.json"
    scene.write_text('{"name": "x", "objects": [}')
    assert main(["check-scene", str(scene)]) == 2


def test_every_subcommand_has_help():
    for cmd in ("render", "demo", "scene", "check-scene"):
        proc = subprocess.run(
            [sys.executable, "-m", "camproj.cli", cmd, "--help"], capture_output=True, text=True
        )
        assert proc.returncode == 0 and "usage" in proc.stdout


def test_demo_runs_the_whole_system(tmp_path):
    """calibrate, detect, number, select object 1, grasp it by SIPVS, hand it over."""
    out = tmp_path / "demo"
    # ideal sensors: this test holds the pipeline to its goals; in realistic mode the demo
    # grasps and delivers but SIPVS ends above the 2 px / 5 mm goals (docs/rig.md)
    assert main(["demo", "--out", str(out), "--sensors", "ideal"]) == 0
    for rel in ("demo.png", "checkerboard/rgb.png", "calibration.json", "detect/overlay.png",
                "detect/detections.json", "grasp/select/pattern.json",
                "grasp/select/projector.png", "grasp/select/scene_with_patterns.png",
                "grasp/grasp.json", "grasp/servo.csv", "grasp/tool.csv", "grasp/convergence.png",
                "grasp/wrist_initial.png", "grasp/wrist_final.png", "grasp/grasp.gif"):  # fmt: skip
        assert (out / rel).is_file(), rel
    assert json.loads((out / "grasp" / "select" / "pattern.json").read_text())["selected"] == 4
    res = json.loads((out / "grasp" / "grasp.json").read_text())
    assert res["selected"] == 4 and res["controller"] == "sipvs"
    assert res["success"] and res["grasped"] and res["delivered"]
