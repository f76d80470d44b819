"""The study runner: a study is a list of trial specs and a trial function.

A trial function ``fn(state, spec) -> outcome`` runs one trial on a worker. ``state`` is
the worker's :class:`WorkerState`: the study's shared context (the calibration, the
detection parameters) and one simulated rig kept between trials, each trial swapping its
objects in (:meth:`camproj.sim.rig.SimRig.replace_scene`) instead of reconnecting to
PyBullet. The outcome is a dict with ``success``, ``failure_reason``, ``scores``,
``result`` and ``timings`` (the columns of :mod:`camproj.trials.store`), and optionally
``artifacts`` ({file name: PNG bytes}) that the writer puts under ``DIR/gallery`` and
``tally`` ((successes, tested): what the progress bar's running success rate counts; by
default the trial itself).

Trials run in-process (``workers=1``), on local processes (``workers>1``, spawned, so no
PyBullet or EGL state is forked) or on a Dask distributed cluster (``scheduler``). Only
the runner's own process writes the store, one committed transaction per trial, as each
trial comes back. A trial is a pure function of its spec (scene seed, repeat) and the
study's context, so where it runs and in which order never changes its row.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sqlite3
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from camproj.trials.store import DB_NAME, Store, StoreFull, StudyLock, is_full


@dataclass(frozen=True)
class TrialSpec:
    """One trial's inputs: ``key`` is unique in its study; ``spec`` is JSON-able."""

    key: str
    scene_seed: int
    repeat: int
    spec: dict


@dataclass
class Study:
    """``trial`` must be a module-level function (workers import it by name)."""

    name: str
    specs: list[TrialSpec]
    trial: Callable[[WorkerState, TrialSpec], dict]
    context: dict = field(default_factory=dict)  # JSON-able, shared by every trial

    def config(self) -> dict:
        """What a resumed run must share with the first: the context's digest."""
        text = json.dumps(self.context, sort_keys=True)
        return {
            "trial": _fn_name(self.trial),
            "context_sha1": hashlib.sha1(text.encode()).hexdigest(),
        }


def _fn_name(fn: Callable) -> str:
    return f"{fn.__module__}:{fn.__qualname__}"


def study_context(calibration: object, **extra: object) -> dict:
    """What every trial of a rig study shares (JSON-able, shipped to every worker): the
    calibration (one per study, as in the seed's setup step) and ``extra``."""
    return {"calibration": calibration.to_dict(), **extra}


class WorkerState:
    """A worker's cache for one study context: the calibration and one rig."""

    def __init__(self, context: dict) -> None:
        self.context = context
        self._rig = None
        self._cal = None
        self._kept: dict = {}

    @property
    def calibration(self) -> object:
        if self._cal is None:
            from camproj.calib.calibration import Calibration

            self._cal = Calibration.from_dict(self.context["calibration"])
        return self._cal

    def rig_for(self, scene: object, sensor_seed: int) -> object:
        """The worker's rig with ``scene`` on it (built on first use, then reused), in the
        context's sensor mode (``context["sensors"]``)."""
        from camproj.app.rigs import open_sim_rig

        sensors = self.context.get("sensors")
        if self._rig is not None:
            try:
                self._rig.replace_scene(scene, sensor_seed=sensor_seed)
                return self._rig
            except ValueError:  # another rig geometry: a new world is needed
                self.close()
        self._rig = open_sim_rig(scene, sensor_seed=sensor_seed, sensors=sensors)
        return self._rig

    def keep(self, key: str, make: Callable[[], object]) -> object:
        """A study's own per-worker object (a world, a prototype store), made on first use
        by ``make`` and kept until :meth:`close` (which closes it if it can)."""
        if key not in self._kept:
            self._kept[key] = make()
        return self._kept[key]

    def close(self) -> None:
        if self._rig is not None:
            self._rig.close()
            self._rig = None
        kept, self._kept = self._kept, {}
        for obj in kept.values():
            if hasattr(obj, "close"):
                obj.close()


_STATE: dict[str, WorkerState] = {}
# one trial at a time per process: a Dask worker with several threads shares one rig
_RUN_LOCK = threading.Lock()


def _drop_state() -> None:
    for state in _STATE.values():
        try:
            state.close()
        except Exception:  # noqa: BLE001 - a broken rig may not close cleanly
            pass
    _STATE.clear()


def _state_for(context: dict) -> WorkerState:
    """This process's WorkerState for ``context`` (one kept: a new context closes the old)."""
    digest = hashlib.sha1(json.dumps(context, sort_keys=True).encode()).hexdigest()
    if digest not in _STATE:
        _drop_state()
        _STATE[digest] = WorkerState(context)
    return _STATE[digest]


def execute(trial: Callable, context: dict, spec: TrialSpec) -> tuple[str, dict, str]:
    """Run one trial in this process: (key, outcome, worker name).

    An exception in the trial makes a failed outcome whose reason starts with ``error:``
    (the report counts them), so one broken scene does not stop a study of hundreds."""
    with _RUN_LOCK:
        t0 = time.perf_counter()
        try:
            outcome = trial(_state_for(context), spec)
        except Exception as e:  # a broken trial is a failed row, not a stopped study
            outcome = {"success": False, "failure_reason": f"error: {type(e).__name__}: {e}"}
            _drop_state()  # its rig may be in any state: the next trial builds a new one
    outcome.setdefault("timings", {})["trial_ms"] = round(1000 * (time.perf_counter() - t0), 1)
    return spec.key, outcome, f"{socket.gethostname()}:{os.getpid()}"


def _watch_parent() -> None:
    """Local workers exit when the runner dies (kill -9 leaves no orphan simulators)."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _local(study: Study, pending: list[TrialSpec], workers: int) -> Iterator[tuple]:
    if workers <= 1:
        for spec in pending:
            yield execute(study.trial, study.context, spec)
        return
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    with ProcessPoolExecutor(
        max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_watch_parent
    ) as pool:
        # keep a few trials queued per worker, so that the order stays near the plan's
        queue = iter(pending)
        running = set()
        while True:
            while len(running) < 2 * workers:
                spec = next(queue, None)
                if spec is None:
                    break
                running.add(pool.submit(execute, study.trial, study.context, spec))
            if not running:
                return
            done, running = wait(running, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result()


def _dask(study: Study, pending: list[TrialSpec], scheduler: object) -> Iterator[tuple]:
    """On a Dask distributed cluster (``scheduler``: an address or a Client)."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        from camproj.errors import InputError

        raise InputError(
            "--scheduler", "needs dask[distributed] (pip install 'camproj[cluster]')"
        ) from None

    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = [
            client.submit(execute, study.trial, study.context, s, pure=False) for s in pending
        ]
        for f in as_completed(futures):
            yield f.result()
            f.release()
    finally:
        if client is not scheduler:
            client.close()


class Progress:
    """``[####......] 120/300  success 91.7 %  2.5 trials/s  ETA 0:01:12`` on stderr, drawn
    only when the stream is a terminal (a log file or a pipe gets no carriage returns)."""

    def __init__(self, study: str, total: int, done: int, stream: object = None) -> None:
        self.study, self.total, self.done = study, total, done
        self.ok = self.ran = self.tested = 0
        self.t0 = time.perf_counter()
        self.stream = stream or sys.stderr
        isatty = getattr(self.stream, "isatty", None)
        self.drawn = bool(isatty and isatty())

    def update(self, ok: int, tested: int = 1) -> None:
        self.done += 1
        self.ran += 1
        self.ok += ok
        self.tested += tested
        elapsed = time.perf_counter() - self.t0
        rate = self.ran / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else 0.0
        if not self.drawn:
            return
        bar = "#" * int(30 * self.done / max(self.total, 1))
        self.stream.write(
            f"\r{self.study} [{bar:<30}] {self.done}/{self.total}  "
            f"success {100 * self.ok / max(self.tested, 1):5.1f} %  {rate:4.2f} trials/s  "
            f"ETA {time.strftime('%H:%M:%S', time.gmtime(eta))}"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.ran and self.drawn:
            self.stream.write("\n")
            self.stream.flush()


@dataclass
class RunStats:
    planned: int
    skipped: int  # done by an earlier run
    ran: int
    elapsed_s: float


def run(
    study: Study,
    out: Path,
    *,
    workers: int = 1,
    scheduler: object = None,
    command: str = "",
    progress: bool = True,
    lock: bool = True,
) -> RunStats:
    """Run the trials of ``study`` that ``out/trials.db`` lacks, writing each as it ends.

    ``lock=False`` when the caller already holds the folder's :class:`StudyLock`."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if lock:
        with StudyLock(out):
            return run(study, out, workers=workers, scheduler=scheduler, command=command,
                       progress=progress, lock=False)  # fmt: skip
    t0 = time.perf_counter()
    store = Store(out)
    try:
        store.check_config(study.name, study.config())
        done = store.done_keys(study.name)
        pending = [s for s in study.specs if s.key not in done]
        by_key = {s.key: s for s in pending}
        backend = f"dask {scheduler}" if scheduler is not None else "local"
        run_id = store.start_run(study.name, command, backend, workers)
        bar = Progress(study.name, len(study.specs), len(study.specs) - len(pending))
        results = (
            _dask(study, pending, scheduler)
            if scheduler is not None
            else _local(study, pending, workers)
        )
        full = None  # the write that found the disk full, if one did
        try:
            for key, outcome, worker in results:
                try:
                    _write_artifacts(out / "gallery", outcome.pop("artifacts", {}))
                    tally = outcome.pop("tally", (int(bool(outcome["success"])), 1))
                    store.add_trial(study.name, by_key[key], outcome, worker, run_id)
                except (OSError, sqlite3.Error) as e:
                    if not is_full(e):
                        raise
                    full = e  # the trial's transaction was rolled back: stop here
                    break
                if progress:
                    bar.update(*tally)
        finally:
            results.close()  # a stop ends the workers' queue (local pool, Dask client)
            if progress:
                bar.close()
            try:
                store.finish_run(run_id)
            except sqlite3.Error as e:
                if not is_full(e):
                    raise
        if full is not None:
            raise StoreFull(
                f"no space left to write in {out} ({full}): the {study.name} study stopped "
                f"with {len(store.done_keys(study.name))} of {len(study.specs)} trials in "
                f"{out / DB_NAME}, all committed; free space and rerun the same command to "
                "resume"
            )
    finally:
        store.close()
    n = len(study.specs)
    return RunStats(n, n - len(pending), len(pending), time.perf_counter() - t0)


def _write_artifacts(folder: Path, artifacts: dict) -> None:
    if artifacts:
        folder.mkdir(parents=True, exist_ok=True)
        for name, data in artifacts.items():
            (folder / name).write_bytes(data)
