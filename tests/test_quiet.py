"""What reaches the terminal: a simulated command prints its summary and nothing of
PyBullet's (no build banner, no "Destroy EGL OpenGL window."); ``-v`` adds camproj's
log lines on stderr, ``-q`` leaves errors only; progress bars need a terminal
(tests/test_studies.py)."""

import os
import subprocess
import sys

import pytest

NOISE = ("Destroy EGL", "pybullet build time", "EGL device choice", "Loaded EGL", "argv[0]",
         "GL_VENDOR", "startThreads")  # fmt: skip


def camproj(*args, cwd=None):
    env = {k: v for k, v in os.environ.items() if k != "CAMPROJ_PYBULLET_VERBOSE"}
    return subprocess.run([sys.executable, "-m", "camproj", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=300)  # fmt: skip


def test_a_simulated_command_prints_its_summary_and_nothing_of_pybullet(tmp_path):
    r = camproj("-v", "detect", "--depth-only", "--out", str(tmp_path / "d"))
    assert r.returncode == 0, r.stderr
    for text in NOISE:
        assert text not in r.stdout and text not in r.stderr, (text, r.stdout, r.stderr)
    assert r.stdout.splitlines()[0].startswith("default: 4 objects detected")
    logs = r.stderr.splitlines()
    assert logs and all(line.startswith("camproj.") for line in logs), logs  # -v: ours only
    assert any(line.startswith("camproj.render: renderer:") for line in logs)


def test_quiet_prints_errors_only(recorded_default, tmp_path):
    rec, _ = recorded_default
    r = camproj("-q", "detect", "--frames", str(rec), "--out", str(tmp_path / "q"))
    assert (r.returncode, r.stdout, r.stderr) == (0, "", "")
    assert (tmp_path / "q" / "0000" / "detections.json").is_file()
    r = camproj("-v", "detect", "--frames", str(rec), "--out", str(tmp_path / "v"))
    assert r.returncode == 0 and "0000: 4 objects" in r.stdout
    assert r.stderr.startswith("camproj.detect: 0000: plane from"), r.stderr
    r = camproj("-q", "detect", "--frames", str(tmp_path / "none"), "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.splitlines()) == 1 and "error" in r.stderr
    r = camproj("-q", "scene", "--seed", "1")  # data on stdout is not chatter
    assert r.returncode == 0 and r.stdout.lstrip().startswith("{")


@pytest.mark.parametrize("flags", [["-q", "-v"]])
def test_quiet_and_verbose_together_are_refused(flags):
    r = camproj(*flags, "check-scene", "x.json")
    assert r.returncode == 2 and "--quiet and --verbose" in r.stderr


LEFT_OPEN = """
import atexit, sys
import camproj.sim.world as w
from camproj.scenes import default_scene_path
from camproj.sim.rig import SimRig
from camproj.sim.scene import load_scene
if sys.argv[1] == "control":  # without the exit handler under test
    atexit.unregister(w._close_open_worlds)
rig = SimRig(load_scene(default_scene_path())).__enter__()  # never closed
rig.kinect.capture()
print("renderer", rig.world.renderer.name)
"""


def test_a_rig_left_open_at_exit_says_nothing(tmp_path):
    """A rig nobody closes (a study's cached one, a library user's) is closed at exit
    under the fd silencer; the control, without that handler, shows what it stops."""
    script = tmp_path / "left_open.py"
    script.write_text(LEFT_OPEN)
    env = {k: v for k, v in os.environ.items() if k != "CAMPROJ_PYBULLET_VERBOSE"}

    def run(mode):
        return subprocess.run([sys.executable, str(script), mode], capture_output=True,
                              text=True, env=env, timeout=300)  # fmt: skip

    r = run("fixed")
    assert r.returncode == 0 and r.stdout.startswith("renderer ") and r.stderr == "", r
    assert "Destroy EGL" not in r.stdout
    if r.stdout.split()[1] == "egl":  # the message comes from the EGL plugin only
        c = run("control")
        assert "Destroy EGL OpenGL window." in c.stdout, c
