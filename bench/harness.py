"""The bench harness: one thread, entries registered by ``@entry``, median timings.

Adding an entry: in a ``bench/entries_<family>.py`` module (imported by ``run.py``),
write a function that builds the inputs and returns a :class:`Case`, and decorate it
with ``@entry("name")``.
"""

from __future__ import annotations

import os

# One thread everywhere, before numpy (and its BLAS) is imported.
for _var in (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
):
    os.environ[_var] = "1"

import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Callable, Dict  # noqa: E402

import numpy as np  # noqa: E402

try:
    import cv2  # noqa: E402

    cv2.setNumThreads(1)
except ImportError:  # the harness runs without OpenCV; peers are then null
    cv2 = None

try:
    import camproj  # noqa: F401, E402
except ImportError:  # run from a checkout without an install of the Python sources
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))


@dataclass
class Case:
    """The callables of one entry, all on the same prebuilt inputs."""

    cpp: Callable[[], object]
    reference: Callable[[], object]
    peer: Callable[[], object] | None = None
    note: str = ""
    #: more peers a user would pick, by library ("open3d", "opencv-contrib"): timed in the
    #: same run on the same inputs; ``peer`` is the OpenCV-Python one
    peers: Dict[str, Callable[[], object]] = field(default_factory=dict)
    #: bytes of input one call reads (a per-frame kernel's frame buffers): the floor is the
    #: time to stream them once at the copy rate measured in the same run; None: no floor
    input_bytes: int | None = None


ENTRIES: Dict[str, Callable[[], Case]] = {}


def entry(name: str) -> Callable[[Callable[[], Case]], Callable[[], Case]]:
    """Register a benchmark entry under ``name``."""

    def register(build: Callable[[], Case]) -> Callable[[], Case]:
        if name in ENTRIES:
            raise ValueError(f"duplicate benchmark entry {name!r}")
        ENTRIES[name] = build
        return build

    return register


def time_ms(fn: Callable[[], object], repeat: int, warmup: int = 2) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs after ``warmup`` runs, in ms."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def time_interleaved_ms(
    fns: Dict[str, Callable[[], object]], repeat: int, warmup: int = 2
) -> Dict[str, float]:
    """Median wall time in ms of each of ``fns``, timed in turn: round r times every
    callable once before round r + 1 starts, so that a change of the machine's load (a
    shared machine) falls on all of them alike and their ratios stay comparable."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    times: Dict[str, list] = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append((time.perf_counter() - t0) * 1e3)
    return {k: statistics.median(v) for k, v in times.items()}


FRAME_BYTES = 640 * 480 * 4  # one 640x480 float32 frame (a depth map), 1.2 MB


def copy_rate_bytes_per_ms(repeat: int = 201, nbytes: int = FRAME_BYTES) -> float:
    """The machine's streaming rate in this run: bytes per ms of a copy of a frame-sized
    buffer (``np.copyto``, a memcpy: it reads each byte once and writes it once), the
    median of ``repeat`` copies after warm-up. A kernel that reads ``input_bytes`` cannot
    take less than ``input_bytes`` / this rate (it has to read its input at least once);
    the copy's own writes make the floor slightly generous (a kernel writes outputs too)."""
    src = np.ones(nbytes, np.uint8)
    dst = np.empty_like(src)
    return nbytes / time_ms(lambda: np.copyto(dst, src), repeat, warmup=20)
