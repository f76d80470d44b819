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
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Callable, Dict  # noqa: E402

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
