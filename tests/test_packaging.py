"""camproj as a package: the extras README lists are named in pyproject.toml and
installed by make (pinned in constraints.txt); ``python -m camproj`` runs; README's
"Use it from Python" example runs on a recorded frame. (The wheel itself, built and
installed into a fresh venv: ``make wheel-check``, too slow for make test.)"""

import contextlib
import io
import re
import shutil
import subprocess
import sys
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]
EXTRAS = ("rerun", "realsense", "baselines", "dask")


def test_the_extras_are_named_installed_by_make_and_pinned():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = meta["optional-dependencies"]
    readme = (ROOT / "README.md").read_text()
    make = re.search(r'-e "\.\[([a-z,]+)\]"', (ROOT / "Makefile").read_text()).group(1)
    for name in EXTRAS:
        assert extras[name], name
        assert f"`[{name}]`" in readme, name
        assert name in make.split(","), (name, make)
    pins = dict(
        line.split("==") for line in (ROOT / "constraints.txt").read_text().splitlines()
        if "==" in line and not line.startswith("#")
    )  # fmt: skip
    assert pins["rerun-sdk"].startswith("0.46.") and pins["pyrealsense2"].startswith("2.59.")
    assert meta["scripts"]["camproj"] == "camproj.cli:main"


def test_python_dash_m_camproj_runs():
    r = subprocess.run([sys.executable, "-m", "camproj", "--help"], capture_output=True,
                       text=True, timeout=120)  # fmt: skip
    assert r.returncode == 0 and r.stdout.startswith("usage: camproj")


def readme_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Use it from Python", 1)[1].split("\n## ", 1)[0]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_runs_on_a_recorded_frame(recorded_default, tmp_path, monkeypatch):
    rec, dets = recorded_default
    shutil.copytree(rec, tmp_path / "rec")
    monkeypatch.chdir(tmp_path)
    code = readme_example()
    assert len(code.strip().splitlines()) <= 12
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("frame 0: 4 objects"), lines
    assert len(lines) == 1 + len(dets["objects"])
    for o, line in zip(dets["objects"], lines[1:]):
        assert line.startswith(f"  {o['number']}: origin ["), line
