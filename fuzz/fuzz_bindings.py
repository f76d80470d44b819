"""Atheris (libFuzzer) target over every ``camproj._core`` binding (issue #17, item 2).

The first byte of an input picks the binding (``sorted(core_cases.BUILDERS)``, modulo
their number; ``FUZZ_BINDING=name`` pins one), the rest is consumed as the choices of
tests/core_cases.py: valid arguments, then up to three of them broken. A call that returns
a wrongly shaped result or raises anything but ValueError / TypeError naming an argument
is a finding (the AssertionError is re-raised, libFuzzer keeps the input as crash-*);
a segfault or abort is one too (libFuzzer's deadly signal), and so is a call longer than
``-timeout`` seconds.

Coverage feedback is of the Python side (the case builders' branches, instrumented by
Atheris); the extension is GCC-built without libFuzzer instrumentation, so inside the
kernels the search is blind: that is what ``make sanitize`` and the Hypothesis suite's
directed cases are for.

Run: ``make fuzz`` (FUZZ_RUNS inputs), or
``.venv/bin/python fuzz/fuzz_bindings.py -runs=100000 -timeout=60``. Every 100 calls
(and at the end of the run) the tally by binding and outcome goes to
``out/fuzz/stats.json``; a replay of one input: ``fuzz/fuzz_bindings.py crash-FILE``.
"""

import json
import os
import sys
import time
from pathlib import Path

import atheris
import numpy  # noqa: F401 - imported uninstrumented: the coverage that guides is the builders'

from camproj import _core  # noqa: F401
from camproj.reference import raster  # noqa: F401

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

with atheris.instrument_imports():
    import core_cases as cc

NAMES = sorted(cc.BUILDERS)
PINNED = os.environ.get("FUZZ_BINDING")
if PINNED is not None and PINNED not in cc.BUILDERS:
    sys.exit(f"FUZZ_BINDING: unknown binding {PINNED!r} (known: {', '.join(NAMES)})")
STATS = Path(os.environ.get("FUZZ_STATS", ROOT / "out" / "fuzz" / "stats.json"))
TALLY: dict = {"calls": 0, "started": time.time(), "by_binding": {}}


class FuzzSource(cc.Source):
    def __init__(self, fdp: atheris.FuzzedDataProvider) -> None:
        self.fdp = fdp

    def int(self, lo: int, hi: int) -> int:
        return self.fdp.ConsumeIntInRange(lo, hi)


def _write_stats() -> None:
    STATS.parent.mkdir(parents=True, exist_ok=True)
    TALLY["elapsed_s"] = round(time.time() - TALLY["started"], 1)
    STATS.write_text(json.dumps(TALLY, indent=1, sort_keys=True))


def one_input(data: bytes) -> None:
    if not data:
        return
    name = PINNED or NAMES[data[0] % len(NAMES)]
    source = FuzzSource(atheris.FuzzedDataProvider(data[1:]))
    call = cc.make_call(source, name, max_mutations=3)
    outcome = cc.check_call(call)  # AssertionError: a finding
    by = TALLY["by_binding"].setdefault(name, {})
    by[outcome] = by.get(outcome, 0) + 1
    TALLY["calls"] += 1
    if TALLY["calls"] % 100 == 0:
        _write_stats()


def main() -> None:
    atheris.Setup(sys.argv, one_input)
    try:
        atheris.Fuzz()
    finally:
        _write_stats()


if __name__ == "__main__":
    main()
