"""``--rerun FILE.rrd`` (camproj.app.recording): the recordings are read back with
Rerun's own reader (``rerun.chunk.RrdReader``) and their entities and row counts checked.
The grasp's recording is checked in tests/test_ready.py, on the grasp that test runs."""

import collections
import json
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from camproj.cli import main

pytest.importorskip("rerun")  # camproj[rerun]; make installs it


def rows(path):
    """{entity path: rows} of a recording, from its chunks (static ones included)."""
    from rerun.chunk import RrdReader

    n = collections.Counter()
    for chunk in RrdReader(str(path)).stream():
        n[str(chunk.entity_path)] += chunk.num_rows
    return n


def test_detect_on_a_recorded_frame_records_frame_cloud_table_and_objects(
    recorded_default, tmp_path
):
    rec, _ = recorded_default
    out, rrd = tmp_path / "d", tmp_path / "d.rrd"
    assert main(["detect", "--frames", str(rec), "--out", str(out), "--rerun", str(rrd)]) == 0
    n = rows(rrd)
    dets = json.loads((out / "0000" / "detections.json").read_text())["objects"]
    assert len(dets) == 4
    for e in ("kinect/image", "kinect/image/rgb", "kinect/image/depth", "cloud", "table"):
        assert n[f"/world/{e}"] == 1, (e, n)
    for o in dets:  # one frame (axes, box, pose) and one footprint per object
        assert n[f"/world/objects/{o['number']}"] == 1, n
        assert n[f"/world/footprints/{o['number']}"] == 1, n
    assert not any(k.startswith("/world/objects/5") for k in n)
    from rerun.chunk import RrdReader

    chunks = [c for c in RrdReader(str(rrd)).stream() if str(c.entity_path) == "/world/cloud"]
    assert "frame" in chunks[0].timeline_names


def test_sessions_record_stereo_rvs_and_servo_rows(tmp_path):
    """The COERSU and g2f picks' recorders (what they log from a pick's record)."""
    from camproj.app.coersu import record_pick as coersu_pick
    from camproj.app.g2f import record_pick as g2f_pick
    from camproj.app.recording import Recording

    img = np.zeros((48, 64, 3), np.uint8)
    rvs = [{"e_px": 3.0, "frame": 1}, {"e_px": 1.0, "frame": 2}]
    R = SimpleNamespace(images=[("start", img), ("aligned", img)], target_px=(10.0, 20.0),
                        label="egg", rvs=rvs)  # fmt: skip
    with Recording(tmp_path / "c.rrd", "coersu_pick") as rec:
        coersu_pick(rec, R, {"xy_error_m": 0.004, "yaw_error_deg": 2.0})
    n = rows(tmp_path / "c.rrd")
    assert n["/camera/image"] == 2 and n["/camera/image/target"] == 2 and n["/events"] == 2
    assert n["/errors/rvs/e_px"] == 2 and n["/errors/xy_error_m"] == 1
    gray = np.zeros((48, 64), np.uint8)
    frames = {"start": (gray, gray), "fine_last": (gray, gray), "gif": [img, img, img]}
    log = [{"phase": "fine", "err_m": 0.01, "error_px": 4.0}, {"phase": "fine", "err_m": 0.005}]
    with Recording(tmp_path / "g.rrd", "g2f_pick") as rec:
        g2f_pick(rec, frames, log, {"poi_px": [30, 20]})
    n = rows(tmp_path / "g.rrd")
    assert n["/stereo/left"] == 5 and n["/stereo/right"] == 2 and n["/stereo/left/poi"] == 1
    assert n["/errors/fine/err_m"] == 2 and n["/errors/fine/error_px"] == 1


def test_one_trial_of_a_study_on_request(calibration, tmp_path, capsys):
    """``trials single --rerun F --rerun-trial 2``: the plan's third trial, recorded, not
    stored; a study without a recorder and a trial beyond the plan exit 2."""
    out, rrd = tmp_path / "study", tmp_path / "t.rrd"
    args = ["trials", "single", "--out", str(out), "--calibration", str(calibration[1])]
    assert main([*args, "--rerun", str(rrd), "--rerun-trial", "2"]) == 0
    said = json.loads(capsys.readouterr().out.splitlines()[0])
    assert said["index"] == 2 and said["key"].endswith("/r2") and said["success"] is not None
    assert not (out / "trials.db").exists()
    n = rows(rrd)
    for e in ("kinect/image/rgb", "cloud", "table", "projector/image/bitmap", "objects/1"):
        assert n[f"/world/{e}"] == 1, (e, n)
    assert main([*args, "--rerun", str(rrd), "--rerun-trial", "100000"]) == 2
    assert "--rerun-trial" in capsys.readouterr().err
    for study in ("patterns", "g2f-pick", "coersu-pick"):
        assert main(["trials", study, "--out", str(out), "--rerun", str(rrd)]) == 2
        assert "--rerun" in capsys.readouterr().err


def test_rerun_refuses_a_bad_name_and_names_the_missing_extra(tmp_path, capsys, monkeypatch):
    out = tmp_path / "o"
    assert main(["detect", "--frames", str(tmp_path), "--out", str(out),
                 "--rerun", str(tmp_path / "x.txt")]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--rerun" in err[0] and ".rrd" in err[0], err
    monkeypatch.setitem(sys.modules, "rerun", None)  # as if camproj[rerun] were not there
    assert main(["grasp", "--select", "4", "--out", str(out), "--rerun", "x.rrd"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "camproj[rerun]" in err[0], err
    assert not out.exists()
