"""The results store under faults (issue #17, item 5): kill -9, corrupt files, a full disk.

The study is tests/fault_study.py: real runner and store, trials that are cheap pure
functions of their specs (a seeded draw), so an interrupted and resumed study must end with
exactly the rows of an uninterrupted one. The kill moments are seeded; a third of them are
aimed inside a trial's transaction (the store's test hook sleeps there, after the INSERT,
before the commit, and says so on stderr). ``CAMPROJ_FAULT_KILLS`` kills (3 in make test,
20 in make faults).
"""

import errno
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import fault_study
import pytest
from store_rows import rows_of

from camproj.cli import main
from camproj.errors import InputError
from camproj.trials import runner, store
from camproj.trials.runner import run
from camproj.trials.store import COMMIT_DELAY_ENV, StoreFull, load_trials

HERE = Path(__file__).resolve().parent
KILLS = int(os.environ.get("CAMPROJ_FAULT_KILLS", "3"))
N = 400  # trials: more than the kills can get through, so every kill hits a live study


def integrity(folder):
    conn = sqlite3.connect(folder / "trials.db")
    try:
        return conn.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        conn.close()


def counted(folder):
    """Trials counted by the runs table, over every run."""
    conn = sqlite3.connect(folder / "trials.db")
    try:
        return conn.execute("SELECT COALESCE(SUM(trials_done), 0) FROM runs").fetchone()[0]
    finally:
        conn.close()


def len_rows(folder):
    if not (folder / "trials.db").is_file():
        return 0
    conn = sqlite3.connect(folder / "trials.db", timeout=5)
    try:
        return conn.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
    except sqlite3.OperationalError:  # no table yet
        return 0
    finally:
        conn.close()


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """Folders on tmpfs where there is one: commits skip the disk's fsync, so the tests run
    faster (kill -9 keeps the page cache: what they check does not depend on it)."""
    shm = Path("/dev/shm")
    if not (shm.is_dir() and os.access(shm, os.W_OK)):
        yield tmp_path_factory.mktemp("faults")
        return
    d = Path(tempfile.mkdtemp(prefix="camproj-faults-", dir=shm))
    yield d
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture
def scratch(root):
    return Path(tempfile.mkdtemp(dir=root))


def command(out, workers, n=N):
    return [sys.executable, str(HERE / "fault_study.py"), str(out), str(n), str(workers)]


@pytest.fixture(scope="module")
def reference(root):
    """The rows of an uninterrupted run, in this process, one worker."""
    out = root / "reference"
    run(fault_study.study(N), out, progress=False)
    return rows_of(out)


def test_kill9_at_seeded_moments_then_resume_loses_and_doubles_nothing(scratch, reference):
    rng = random.Random(20261217)
    out = scratch / "study"
    in_commit = 0
    kinds = {}  # where the kills landed, printed for docs/reliability.md (pytest -s)
    for k in range(KILLS):
        env = dict(os.environ, FAULT_TRIAL_S="0.005")
        aimed = k % 3 == 0
        if aimed:
            env[COMMIT_DELAY_ENV] = "1.0"
        p = subprocess.Popen(
            command(out, 1 + k % 2),
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE if aimed else subprocess.DEVNULL,
            text=True,
        )
        try:
            if aimed:  # the n-th transaction, at a seeded point of its open window
                target, seen = rng.randint(1, 4), 0
                for line in p.stderr:
                    seen += "in transaction" in line
                    if seen == target:
                        break
                time.sleep(rng.uniform(0.0, 0.5))
                kind = "in a commit"
            elif rng.random() < 0.25:  # a seeded moment of the start-up
                time.sleep(rng.uniform(0.0, 0.8))
                kind = "start-up"
            else:  # a seeded number of new rows on, then a seeded fraction of a trial
                start, more = len_rows(out), rng.randint(1, 12)
                while len_rows(out) < start + more and p.poll() is None:
                    time.sleep(0.002)
                time.sleep(rng.uniform(0.0, 0.01))
                kind = "between or in trials"
            assert p.poll() is None, f"kill {k}: the study ended before the kill"
        finally:
            p.send_signal(signal.SIGKILL)
            p.wait()
        journal = out / "trials.db-journal"  # a kill inside a transaction leaves it hot
        hot = journal.is_file() and journal.stat().st_size > 0
        if aimed:
            assert hot, f"kill {k}: no transaction open at the aimed kill"
            in_commit += 1
        rows_now = len_rows(out)
        kinds[kind] = kinds.get(kind, 0) + 1
        if not (out / "trials.db").is_file():
            kinds["before trials.db existed"] = kinds.get("before trials.db existed", 0) + 1
            continue
        # what survives a kill: a sound database, every row an uninterrupted run's,
        # each counted once
        assert integrity(out) == "ok"
        got = rows_of(out)
        assert len(got) < N and set(got) <= set(reference)
        assert counted(out) == len(got)
        print(f"kill {k}: {kind}, {rows_now} rows")
    print(f"{KILLS} kills: {kinds}")
    done = subprocess.run(command(out, 2), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert rows_of(out) == reference
    assert counted(out) == N
    assert in_commit == (KILLS + 2) // 3


def test_same_rows_with_one_and_two_workers_and_on_dask(scratch, reference):
    import distributed

    n = 24
    want = reference[:n]
    for workers in (1, 2):
        run(fault_study.study(n), scratch / f"w{workers}", workers=workers, progress=False)
        assert rows_of(scratch / f"w{workers}") == want
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:  # fmt: skip
        run(fault_study.study(n), scratch / "dask", scheduler=client, progress=False)
    assert rows_of(scratch / "dask") == want


def _damage(path, how):
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "truncated to one page":
        path.write_bytes(data[:4096])
    elif how == "overwritten":  # the b-tree pages of the first table, over the header
        path.write_bytes(data[:100] + os.urandom(len(data) - 100))
    elif how == "not a database":
        path.write_bytes(b"trial,success\n" * 200)


@pytest.mark.parametrize(
    "how", ["truncated", "truncated to one page", "overwritten", "not a database"]
)
def test_a_damaged_trials_db_is_refused_and_left_untouched(scratch, how):
    out = scratch / "study"
    run(fault_study.study(60), out, progress=False)
    db = out / "trials.db"
    _damage(db, how)
    before = db.read_bytes()
    p = subprocess.run(command(out, 1, 80), capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert f"{db} is not a sound results database" in lines[0]
    assert "left untouched" in lines[0]
    assert db.read_bytes() == before
    assert not (out / "trials.db-journal").exists()
    with pytest.raises(InputError, match="not a sound results database"):
        load_trials(out)  # the report's way in refuses it too
    # and through the CLI's own path: one line, exit 2
    assert main(["report", str(out)]) == 2
    assert db.read_bytes() == before


def test_an_empty_trials_db_left_by_a_kill_before_the_schema_is_a_new_one(scratch):
    out = scratch / "study"
    out.mkdir()
    (out / "trials.db").write_bytes(b"")
    run(fault_study.study(5), out, progress=False)
    assert len(load_trials(out)) == 5


def _full_after(monkeypatch, extra_pages):
    """Every store connection from now on may grow its file by ``extra_pages`` pages only:
    SQLite then fails a write with SQLITE_FULL, as on a full disk."""
    real = store.connect

    def connect(folder, readonly=False):
        conn = real(folder, readonly)
        if not readonly:
            pages = conn.execute("PRAGMA page_count").fetchone()[0]
            conn.execute(f"PRAGMA max_page_count = {pages + extra_pages}")
        return conn

    monkeypatch.setattr(store, "connect", connect)


def test_a_full_disk_ends_the_study_with_a_message_and_the_database_intact(
    scratch, monkeypatch, reference
):
    out = scratch / "study"
    run(fault_study.study(10), out, progress=False)
    _full_after(monkeypatch, 2)
    with pytest.raises(StoreFull) as e:
        run(fault_study.study(N), out, progress=False)
    msg = str(e.value)
    assert "no space left to write" in msg and "database or disk is full" in msg
    assert "rerun the same command to resume" in msg
    assert integrity(out) == "ok"
    got = rows_of(out)
    assert 10 < len(got) < N and set(got) <= set(reference)
    assert f"with {len(got)} of {N} trials" in msg
    assert counted(out) == len(got)
    monkeypatch.undo()  # room again: the same study resumes to the uninterrupted rows
    run(fault_study.study(N), out, progress=False)
    assert rows_of(out) == reference and counted(out) == N


def test_enospc_from_a_gallery_write_ends_the_study_the_same_way(scratch, monkeypatch):
    out = scratch / "study"
    calls = {"n": 0}

    def write_artifacts(folder, artifacts):
        calls["n"] += 1
        if calls["n"] > 7:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(folder / "x.png"))

    monkeypatch.setattr(runner, "_write_artifacts", write_artifacts)
    with pytest.raises(StoreFull, match="No space left on device"):
        run(fault_study.study(20), out, progress=False)
    assert integrity(out) == "ok" and len(rows_of(out)) == 7 and counted(out) == 7


def test_another_database_error_is_not_taken_for_a_full_disk(scratch, monkeypatch):
    out = scratch / "study"

    def add_trial(self, *a, **k):
        raise sqlite3.OperationalError("disk I/O error")

    monkeypatch.setattr(store.Store, "add_trial", add_trial)
    with pytest.raises(sqlite3.OperationalError, match="disk I/O error"):
        run(fault_study.study(3), out, progress=False)
