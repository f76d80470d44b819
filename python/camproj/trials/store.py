"""The results store of a study folder: ``trials.db`` (SQLite) and its run lock.

One row per finished trial, written by the one process that runs the study (the parent
of the local workers, or the Dask client) in its own transaction as soon as the trial
comes back; ``(study, key)`` is the primary key, so a resumed study skips what is in
the table and nothing is counted twice. A study killed at any moment (``kill -9``) loses
at most the trials in flight: SQLite's journal rolls an unfinished transaction back when
the database is next opened.

A ``trials.db`` that is not a sound SQLite database (truncated, overwritten, another
file) is refused before anything is written to it (:func:`connect`): the study stops with
one line naming the file, and the file is left as it was for whoever wants to recover it.
A full disk (SQLite's ``SQLITE_FULL``, or ``ENOSPC`` from a write) rolls the trial's
transaction back and ends the run with :class:`StoreFull`; the rows committed before it
stay, and the same command resumes once there is room.

The run lock is an exclusive ``flock`` on ``trials.lock`` held for the run's duration.
The kernel drops it when the process dies however it dies, so a stale lock of a killed
run never blocks the resume, while a second live run pointed at the same folder is
refused with the holder's pid.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import sqlite3
import sys
import time
from pathlib import Path

from camproj.errors import CamprojError, InputError

DB_NAME = "trials.db"
LOCK_NAME = "trials.lock"

SCHEMA = """
CREATE TABLE IF NOT EXISTS trials (
    study TEXT NOT NULL,
    key TEXT NOT NULL,
    scene_seed INTEGER NOT NULL,
    repeat INTEGER NOT NULL,
    spec TEXT NOT NULL,            -- JSON: the trial's inputs (object or scene spec)
    success INTEGER NOT NULL,      -- 1 when the trial's criterion held
    failure_reason TEXT,           -- NULL on success
    scores TEXT NOT NULL,          -- JSON: per-object scores
    result TEXT NOT NULL,          -- JSON: the study's other outcome fields
    timings TEXT NOT NULL,         -- JSON: milliseconds by stage (not deterministic)
    worker TEXT,                   -- who ran it (not deterministic)
    finished_at REAL,              -- Unix time (not deterministic)
    PRIMARY KEY (study, key)
);
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    study TEXT NOT NULL,
    command TEXT NOT NULL,
    backend TEXT NOT NULL,
    workers INTEGER NOT NULL,
    started_at REAL NOT NULL,
    finished_at REAL,
    trials_done INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE IF NOT EXISTS studies (
    study TEXT PRIMARY KEY,
    config TEXT NOT NULL           -- JSON: what every trial of the study shares
);
"""

# columns that differ between two runs of the same trials
TIMING_COLUMNS = ("timings", "worker", "finished_at")
JSON_COLUMNS = ("spec", "scores", "result", "timings")


class StudyLock:
    """An exclusive lock on a study folder for as long as the run lasts."""

    def __init__(self, folder: Path) -> None:
        self.path = Path(folder) / LOCK_NAME
        self.fd: int | None = None

    def acquire(self) -> None:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise InputError(
                "--out", f"{self.path.parent} is being written by a running study ({holder})"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.ftruncate(self.fd, 0)
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> StudyLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


SQLITE_MAGIC = b"SQLite format 3\x00"
# test hook: seconds to sleep inside each trial's transaction, before its commit, so that a
# kill -9 can be aimed at that window (tests/test_store_faults.py); unset in normal runs
COMMIT_DELAY_ENV = "CAMPROJ_STORE_COMMIT_DELAY_S"


class StoreFull(CamprojError):
    """The disk (or the database's size limit) is full: the run stops, its rows stay."""


def is_full(e: BaseException) -> bool:
    """Whether ``e`` is a write that failed for want of space."""
    if isinstance(e, OSError):
        return e.errno == errno.ENOSPC
    if isinstance(e, sqlite3.Error):
        return getattr(e, "sqlite_errorcode", None) == sqlite3.SQLITE_FULL or (
            "database or disk is full" in str(e)
        )
    return False


def _refuse(path: Path, why: str, field: str = "--out") -> InputError:
    return InputError(
        field,
        f"{path} is not a sound results database ({why}); it was left untouched: "
        "move it away to start afresh, or restore it from a copy",
    )


def _check_sound(path: Path, conn: sqlite3.Connection, field: str) -> None:
    """Raise :func:`_refuse` unless ``conn`` (over ``path``) passes SQLite's integrity
    check: a truncated or overwritten file fails here, before anything is written."""
    try:
        rows = conn.execute("PRAGMA integrity_check").fetchall()
    except sqlite3.DatabaseError as e:
        conn.close()
        raise _refuse(path, str(e), field) from None
    if [tuple(r) for r in rows] != [("ok",)]:
        conn.close()
        first = str(tuple(rows[0])[0]).replace("\n", " ")[:120]
        raise _refuse(path, f"integrity check: {first}", field)


def connect(folder: Path, readonly: bool = False) -> sqlite3.Connection:
    """The folder's database, checked sound first (a missing or empty file is a new one)."""
    path = Path(folder) / DB_NAME
    if readonly and not path.is_file():
        raise InputError("DIR", f"no {DB_NAME} in {folder}")
    field = "DIR" if readonly else "--out"
    exists = path.is_file() and path.stat().st_size > 0
    if exists:
        with open(path, "rb") as f:
            head = f.read(len(SQLITE_MAGIC))
        if head != SQLITE_MAGIC:
            raise _refuse(path, "no SQLite header", field)
    if readonly:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    else:
        conn = sqlite3.connect(path)
    if exists:
        _check_sound(path, conn, field)
    if not readonly:
        conn.executescript(SCHEMA)
    conn.row_factory = sqlite3.Row
    return conn


class Store:
    """Writes trials and runs into ``folder/trials.db`` (one writer: hold a StudyLock)."""

    def __init__(self, folder: Path) -> None:
        self.conn = connect(folder)

    def check_config(self, study: str, config: dict) -> None:
        """Record what the study's trials share, or refuse a resume that changes it."""
        text = json.dumps(config, sort_keys=True)
        row = self.conn.execute("SELECT config FROM studies WHERE study = ?", (study,)).fetchone()
        if row is None:
            with self.conn:
                self.conn.execute("INSERT INTO studies VALUES (?, ?)", (study, text))
        elif row["config"] != text:
            old = json.loads(row["config"])
            diff = sorted(k for k in set(old) | set(config) if old.get(k) != config.get(k))
            raise InputError(
                "--out",
                f"the {study} study in this folder was run with other settings "
                f"({', '.join(diff)}); use another folder",
            )

    def done_keys(self, study: str) -> set[str]:
        rows = self.conn.execute("SELECT key FROM trials WHERE study = ?", (study,))
        return {r["key"] for r in rows}

    def add_trial(
        self, study: str, spec: object, outcome: dict, worker: str, run_id: int | None = None
    ) -> None:
        """One finished trial (``spec`` is a TrialSpec) and its run's tally, committed at
        once in one transaction."""
        delay = float(os.environ.get(COMMIT_DELAY_ENV) or 0)
        with self.conn:
            if run_id is not None:
                self.conn.execute(
                    "UPDATE runs SET finished_at = ?, trials_done = trials_done + 1 WHERE id = ?",
                    (time.time(), run_id),
                )
            self.conn.execute(
                "INSERT INTO trials VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    study,
                    spec.key,
                    spec.scene_seed,
                    spec.repeat,
                    json.dumps(spec.spec, sort_keys=True),
                    int(bool(outcome["success"])),
                    outcome.get("failure_reason"),
                    json.dumps(outcome.get("scores", []), sort_keys=True),
                    json.dumps(outcome.get("result", {}), sort_keys=True),
                    json.dumps(outcome.get("timings", {}), sort_keys=True),
                    worker,
                    time.time(),
                ),
            )
            if delay > 0:  # the test hook: the transaction is open, nothing committed
                print(f"camproj store: in transaction {spec.key}", file=sys.stderr, flush=True)
                time.sleep(delay)

    def start_run(self, study: str, command: str, backend: str, workers: int) -> int:
        with self.conn:
            cur = self.conn.execute(
                "INSERT INTO runs (study, command, backend, workers, started_at) "
                "VALUES (?, ?, ?, ?, ?)",
                (study, command, backend, workers, time.time()),
            )
        return int(cur.lastrowid)

    def finish_run(self, run_id: int) -> None:
        with self.conn:
            self.conn.execute("UPDATE runs SET finished_at = ? WHERE id = ?", (time.time(), run_id))

    def close(self) -> None:
        self.conn.close()


def load_trials(folder: Path, study: str | None = None) -> list[dict]:
    """The trials of ``folder`` (of one study, or all), JSON columns decoded, by key."""
    conn = connect(folder, readonly=True)
    try:
        q = "SELECT * FROM trials" + (" WHERE study = ?" if study else "")
        rows = conn.execute(q + " ORDER BY study, key", (study,) if study else ()).fetchall()
    finally:
        conn.close()
    out = []
    for r in rows:
        d = dict(r)
        for c in JSON_COLUMNS:
            d[c] = json.loads(d[c])
        d["success"] = bool(d["success"])
        out.append(d)
    return out


def load_runs(folder: Path) -> list[dict]:
    conn = connect(folder, readonly=True)
    try:
        return [dict(r) for r in conn.execute("SELECT * FROM runs ORDER BY id")]
    finally:
        conn.close()
