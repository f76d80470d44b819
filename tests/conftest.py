"""Shared fixtures: one calibration of the default rig for the whole test session."""

import os
import tempfile

import pytest

from camproj.app.setup import calibrate_sim
from camproj.sim.rig import SimRig
from camproj.sim.scene import parse_scene


def pytest_configure(config):
    # the rig set-up cache (camproj.app.setup) of this session only, never the user's
    os.environ["CAMPROJ_CACHE"] = tempfile.mkdtemp(prefix="camproj-cache-")


@pytest.fixture(scope="session")
def calibration(tmp_path_factory):
    """(Calibration, path to its calibration.json) of the default rig, 8 board views."""
    with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
        cal = calibrate_sim(rig, views=8)
    path = tmp_path_factory.mktemp("cal") / "calibration.json"
    cal.save(path)
    return cal, path


@pytest.fixture(scope="session")
def recorded_default(tmp_path_factory):
    """The default scene detected from depth alone and recorded as a frame directory:
    (frame directory, detections.json of the direct detection)."""
    import json

    from camproj.cli import main

    root = tmp_path_factory.mktemp("recorded-default")
    rec, direct = root / "rec", root / "direct"
    assert main(["detect", "--depth-only", "--out", str(direct), "--record", str(rec)]) == 0
    return rec, json.loads((direct / "detections.json").read_text())
