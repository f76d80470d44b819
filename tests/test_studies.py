"""The study runner, its SQLite store and lock, resume after SIGKILL, Dask, the report."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import pytest
from store_rows import rows_of

from camproj.cli import main
from camproj.errors import InputError
from camproj.trials.detection_study import SINGLE_OBJECTS, plan
from camproj.trials.report import write_report
from camproj.trials.runner import run
from camproj.trials.store import StudyLock, load_trials
from camproj.trials.studies import Options, build_study


def small_study(folder, calibration, limit=4, objects=("duck", "soda_can"), repeats=2):
    """The first ``limit`` trials of a few objects: different scenes on one rig."""
    folder.mkdir(parents=True, exist_ok=True)
    opts = Options(repeats=repeats, objects=list(objects), limit=limit)
    return build_study("single", folder, opts, str(calibration[1]))


def test_plan_default_single_is_20_objects_5_poses_3_repeats():
    specs = plan("single")
    assert len(SINGLE_OBJECTS) == 20 and len(specs) == 300
    assert len({s.key for s in specs}) == 300
    assert {s.spec["object"] for s in specs} == set(SINGLE_OBJECTS)
    # repeats differ in lighting (and, through the repeat number, sensor noise)
    gains = {s.spec["scene"]["lighting"]["room_gain"] for s in specs if s.spec["pose"] == 0}
    assert gains == {1.0, 0.85, 1.15}
    multi = plan("multi")
    assert len(multi) == 60
    assert sum(s.spec["occlusion"] for s in multi) == 30
    assert all(3 <= len(s.spec["scene"]["objects"]) <= 5 for s in multi)


def test_lock_refuses_a_second_writer_and_not_a_dead_one(tmp_path):
    with StudyLock(tmp_path):
        with pytest.raises(InputError, match=f"pid {os.getpid()}"):
            StudyLock(tmp_path).acquire()
    # a process that took the lock and was killed leaves a stale file, not a lock
    code = (
        "import sys, time; from camproj.trials.store import StudyLock; "
        f"StudyLock({str(tmp_path)!r}).acquire(); print('locked', flush=True); time.sleep(60)"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "locked"
    with pytest.raises(InputError, match="being written"):
        StudyLock(tmp_path).acquire()
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert (tmp_path / "trials.lock").read_text().startswith(f"pid {p.pid}")
    with StudyLock(tmp_path):
        pass


def test_run_writes_one_row_per_trial_and_resumes(tmp_path, calibration):
    study = small_study(tmp_path / "a", calibration, limit=3)
    first = run(study, tmp_path / "a", progress=False)
    assert (first.ran, first.skipped) == (3, 0)
    study = small_study(tmp_path / "a", calibration, limit=5)
    second = run(study, tmp_path / "a", progress=False)
    assert (second.ran, second.skipped) == (2, 3)
    rows = load_trials(tmp_path / "a")
    assert [r["key"] for r in rows] == sorted(s.key for s in study.specs)
    for r in rows:
        assert r["result"]["n_objects"] == 1 and len(r["scores"]) == 1
        assert r["scores"][0]["name"] in ("duck", "soda_can")
        assert (r["failure_reason"] is None) == r["success"]
        assert r["timings"]["trial_ms"] > 0
        assert r["spec"]["scene"]["objects"][0]["name"].startswith(r["spec"]["object"])
    # a resume with another calibration is refused, not mixed in
    other = dict(study.context, calibration={**study.context["calibration"], "rms_kinect_px": 9})
    study.context = other
    with pytest.raises(InputError, match="other settings"):
        run(study, tmp_path / "a", progress=False)


def test_dask_cluster_gives_the_local_rows(tmp_path, calibration):
    import distributed

    local = small_study(tmp_path / "local", calibration)
    run(local, tmp_path / "local", progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        argv = ["trials", "single", "--out", str(tmp_path / "dask"), "--objects", "duck,soda_can",
                "--repeats", "2", "--limit", "4", "--calibration", str(calibration[1]),
                "--scheduler", cluster.scheduler_address]  # fmt: skip
        assert main(argv) == 0
    a, b = rows_of(tmp_path / "local"), rows_of(tmp_path / "dask")
    assert len(a) == 4 and a == b
    workers = {r["worker"] for r in load_trials(tmp_path / "dask")}
    assert all(":" in w for w in workers)
    runs = sqlite3.connect(tmp_path / "dask" / "trials.db").execute("SELECT backend FROM runs")
    assert runs.fetchall() == [(f"dask {cluster.scheduler_address}",)]
    command = sqlite3.connect(tmp_path / "dask" / "trials.db").execute("SELECT command FROM runs")
    assert command.fetchone()[0].startswith("camproj trials single --calibration ")


def _db_count(path):
    if not path.is_file():
        return 0
    conn = sqlite3.connect(path, timeout=5)
    try:
        return conn.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
    except sqlite3.OperationalError:  # the table is not there yet
        return 0
    finally:
        conn.close()


def test_sigkill_mid_study_then_resume_loses_and_repeats_nothing(tmp_path, calibration):
    out = tmp_path / "study"
    cmd = [
        sys.executable, "-m", "camproj.cli", "trials", "single", "--out", str(out),
        "--objects", "duck,soda_can,mug", "--repeats", "2", "--workers", "2",
        "--calibration", str(calibration[1]),
    ]  # fmt: skip
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while _db_count(out / "trials.db") < 3 and time.monotonic() < deadline:
            assert p.poll() is None, "the study ended before it could be killed"
            time.sleep(0.1)
        # a second run on the folder while the first writes is refused
        second = subprocess.run(cmd, capture_output=True, text=True)
        assert second.returncode == 2
        assert "being written by a running study" in second.stderr
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    done = _db_count(out / "trials.db")
    assert 3 <= done < 30
    resumed = subprocess.run(cmd, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{30 - done} trials run, {done} already done" in resumed.stdout
    rows = load_trials(out)
    assert len(rows) == 30 and len({r["key"] for r in rows}) == 30
    runs = sqlite3.connect(out / "trials.db").execute("SELECT trials_done FROM runs").fetchall()
    assert sum(n for (n,) in runs) == 30  # each trial counted once, over both runs
    # the resumed rows are the rows an uninterrupted run gives
    ref = small_study(tmp_path / "ref", calibration, None, ("duck", "soda_can", "mug"), 2)
    run(ref, tmp_path / "ref", progress=False)
    assert rows_of(out) == rows_of(tmp_path / "ref")


def test_report_tables_plots_and_gallery(tmp_path, calibration):
    study = small_study(tmp_path, calibration, limit=4)
    run(study, tmp_path, progress=False)
    rows = load_trials(tmp_path)
    path = write_report(tmp_path)
    text = path.read_text()
    ok = sum(r["result"]["detected"] for r in rows)
    assert f"| 4 | 4 | {ok} | {100 * ok / 4:.1f} % | 93.6 % |" in text
    assert "trials/s" in text
    for name in ("single_by_object.png", "single_by_pose.png"):
        assert (tmp_path / "plots" / name).stat().st_size > 1000
        assert f"plots/{name}" in text
    for r in rows:
        pic = tmp_path / "gallery" / (r["key"].replace("/", "_") + ".png")
        assert pic.is_file() == (not r["success"])


def test_one_trial_of_each_arm_and_the_side_by_side_report(tmp_path, calibration):
    """A novel object's trial runs ours, the baselines and the depth-only path on one
    frame and scores each by both criteria; the report puts them side by side."""
    from camproj.perception.baselines import open3d_available
    from camproj.sim.novel import novel_numbers

    name = f"novel_{novel_numbers('tune')[0]}"
    study = small_study(tmp_path, calibration, limit=1, objects=(name,), repeats=1)
    run(study, tmp_path, progress=False)
    (row,) = load_trials(tmp_path)
    arms = row["result"]["arms"]
    want = {"ours", "trivial", "depth_only"} | ({"open3d"} if open3d_available() else set())
    assert set(arms) == want
    for a in arms.values():
        assert a["detected_strict"] in (0, 1) and "ms" not in a  # timings vary: not a result
        assert len(a["strict_reasons"]) == 1 - a["detected_strict"]
    assert row["result"]["detected_strict"] == arms["ours"]["detected_strict"]
    assert all(row["timings"][f"arm_{k}_ms"] > 0 for k in arms)
    text = write_report(tmp_path).read_text()
    assert "Detectors side by side" in text and "| trivial (blob centroid" in text


def test_object_sets_and_seeded_single_poses():
    novel = plan("single", repeats=1, objects=["novel"])
    assert novel and all(600 <= int(s.spec["object"][6:]) <= 699 for s in novel)
    a, b = plan("single", 1, ["duck"], seed=1), plan("single", 1, ["duck"], seed=2)
    xy = [tuple(s.spec["scene"]["objects"][0]["xy"]) for s in a + b]
    assert len(set(xy)) == 10  # seeds 1 and 2: ten different poses
    assert plan("single", 1, ["duck"])[0].key == "single-duck-p0/r0"  # seed 0 as before
    multi = plan("multi", repeats=1, objects=["novel-tune"])
    sep = [s for s in multi if not s.spec["occlusion"]]
    assert all(o["name"].startswith("novel_") for s in sep for o in s.spec["scene"]["objects"])


def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "x"
    for argv, field in [
        (["trials", "single", "--out", str(out), "--objects", "duck,unicorn"], "--objects"),
        (["trials", "single", "--out", str(out), "--limit", "-1"], "--limit"),
        (["trials", "multi", "--out", str(out), "--workers", "0"], "--workers"),
        (["trials", "patterns", "--out", str(out), "--objects", "duck"], "--objects"),
        (["trials", "single", "--out", str(out), "--objects", "novel_512"], "--objects"),
        (["trials", "multi", "--out", str(out), "--scheduler", "localhost:8786"], "--scheduler"),
        (["trials", "multi", "--out", str(out), "--calibration", str(tmp_path / "no.json")],
         "--calibration"),
        (["report", str(out)], "DIR"),
    ]:  # fmt: skip
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert field in err and len(err.strip().splitlines()) == 1
        assert not out.exists()


def test_cli_trials_and_report(tmp_path, calibration, capsys):
    out = tmp_path / "multi"
    argv = ["trials", "multi", "--out", str(out), "--limit", "2", "--workers", "1",
            "--calibration", str(calibration[1])]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| No occlusion |" in printed and "Trials with overlapping patterns" in printed
    rows = load_trials(out)
    assert len(rows) == 2
    assert all(r["result"]["n_objects"] == len(r["scores"]) for r in rows)
    # another study in the same folder: its own rows, the folder's calibration
    argv[1], argv[5] = "patterns", "1"
    assert main(argv) == 0
    assert "| scenes | 1 |" in capsys.readouterr().out
    assert [r["study"] for r in load_trials(out)] == ["multi", "multi", "patterns"]
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "90.5 %" in text and "## Patterns (1 trials)" in text
    saved = json.loads((out / "calibration.json").read_text())
    assert saved == json.loads(calibration[1].read_text())


def test_progress_bar_counts_what_the_trials_tally():
    import io

    from camproj.trials.runner import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    buf = Terminal()
    bar = Progress("multi", total=4, done=1, stream=buf)
    bar.update(2, 3)
    bar.update(3, 3)
    bar.close()
    last = buf.getvalue().strip().split("\r")[-1]
    assert "3/4" in last and "success  83.3 %" in last
    piped = io.StringIO()  # a log file or a pipe: no bar
    bar = Progress("multi", total=4, done=1, stream=piped)
    bar.update(2, 3)
    bar.close()
    assert piped.getvalue() == ""


def test_convergence_bands_plot_from_rows_with_error_curves(tmp_path):
    from camproj.trials.report import convergence_bands

    rows = [
        {"spec": {"controller": c}, "result": {"error_curve": [1.0 / (k + 1) ** (i + 1)
                                                               for k in range(n)]}}
        for c in ("sipvs", "ibvs") for i, n in enumerate((20, 30))
    ] + [{"spec": {}, "result": {}}]  # fmt: skip
    made = convergence_bands(tmp_path / "plots", "grasp", rows)
    assert made == ["plots/grasp_convergence.png"]
    assert (tmp_path / made[0]).stat().st_size > 1000
    assert convergence_bands(tmp_path / "p2", "grasp", [{"spec": {}, "result": {}}]) == []


def _flaky_trial(state, spec):
    if spec.repeat == 1:
        raise RuntimeError("scene fell over")
    return {"success": True, "scores": [], "result": {"seen": spec.key}}


def test_a_trial_that_raises_is_a_failed_row_and_the_study_goes_on(tmp_path):
    from camproj.trials.report import failure_reasons
    from camproj.trials.runner import Study, TrialSpec

    specs = [TrialSpec(f"t{r}", 7, r, {"n": r}) for r in range(3)]
    stats = run(Study("toy", specs, _flaky_trial), tmp_path, progress=False)
    assert stats.ran == 3
    rows = {r["key"]: r for r in load_trials(tmp_path)}
    assert rows["t1"]["failure_reason"] == "error: RuntimeError: scene fell over"
    assert not rows["t1"]["success"] and rows["t0"]["success"] and rows["t2"]["success"]
    assert rows["t2"]["result"] == {"seen": "t2"} and rows["t2"]["spec"] == {"n": 2}
    assert failure_reasons(list(rows.values())) == {"error RuntimeError": 1}
    assert "Successful trials: 2 of 3" in write_report(tmp_path).read_text()


def test_grasp_study_plan_and_bad_controllers():
    from camproj.trials.studies import plan_study

    opts = Options(scenes=2, starts=("ready", "random"), hard_starts=3,
                   controllers=("sipvs", "pbvs"))  # fmt: skip
    study = plan_study("grasp", opts)
    keys = [s.key for s in study.specs]
    assert len(keys) == 2 * (1 + 3) * 2 and len(set(keys)) == len(keys)
    assert {s.spec["controller"] for s in study.specs} == {"sipvs", "pbvs"}
    starts = {(s.spec["start"], s.spec["start_seed"]) for s in study.specs}
    assert starts == {("ready", 0), *(("random", 100 * i + k) for i in (0, 1) for k in (0, 1, 2))}
    with pytest.raises(InputError, match="--controllers"):
        plan_study("grasp", Options(controllers=("sipvs", "lqr")))
    with pytest.raises(InputError, match="--starts"):
        plan_study("grasp", Options(starts=("home",)))
    with pytest.raises(InputError, match="--hard-starts"):
        plan_study("grasp", Options(starts=("random",), hard_starts=0))


def test_grasp_study_one_trial_through_the_cli_and_its_report(tmp_path, calibration, capsys):
    """One real grasp trial on the runner: its row carries grasp.json's fields and the
    per-step error curve, and the report gets the per-controller table."""
    out = tmp_path / "g"
    argv = ["trials", "grasp", "--out", str(out), "--scenes", "1", "--starts", "ready",
            "--controllers", "sipvs", "--workers", "1"]  # fmt: skip
    argv += ["--calibration", str(calibration[1])]
    assert main(argv) == 0
    (row,) = load_trials(out, "grasp")
    res = row["result"]
    for k in ("final_image_error_px", "final_translation_error_m", "final_rotation_error_deg",
              "grasped", "delivered", "steps", "error_curve"):  # fmt: skip
        assert k in res, k
    assert res["failure"] is None, res["failure"]
    assert len(res["error_curve"]) == res["steps"] and res["steps"] > 10
    assert row["success"] == (res["converged"] and res["grasped"] and res["delivered"])
    text = write_report(out).read_text()
    assert "| ready | sipvs | 1 |" in text and "Goal: SIPVS" in text
