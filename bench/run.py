"""camproj benchmark harness: C++ core vs numpy reference (vs an OpenCV peer where one exists).

    python bench/run.py [--json FILE] [--repeat N] [--only SUBSTRING]

Every entry builds its inputs once; then, in this one process and on one thread, each
implementation is warmed up and timed ``--repeat`` times, and the median is reported.
``ratio`` = reference_ms / cpp_ms. ``peer_ms`` is an OpenCV-Python equivalent, or null
where OpenCV has none.

Adding an entry: write a function that builds the inputs and returns a :class:`Case`, and
decorate it with ``@entry("name")``.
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

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Callable, Dict, List  # noqa: E402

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

from camproj import _core  # noqa: E402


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


# ---------------------------------------------------------------------------------------
# entries


@entry("composite_projector_640x480")
def _composite_projector() -> Case:
    """Projector light on a 640x480 camera frame: the synthetic table + box scene, an
    800x600 RGB bitmap, a 400x300 shadow map; outputs preallocated (the per-frame use)."""
    from camproj.reference import light as ref
    from camproj.reference import synthetic as syn

    sc = syn.make_scene(shadow_size=(400, 300))
    bitmap = syn.pattern_bitmap(sc.proj.width, sc.proj.height, rgb=True, seed=0)
    args = sc.args(bitmap)
    out = np.empty_like(sc.room)
    irr = np.empty(sc.room.shape, np.float32)
    return Case(
        cpp=lambda: _core.composite_projector(*args, out=out, irradiance_out=irr),
        reference=lambda: ref.composite_projector(*args, out=out, irradiance_out=irr),
        peer=None,  # OpenCV has no projector-light / shadow-map compositing
        note="no OpenCV equivalent (peer null)",
    )


# ---------------------------------------------------------------------------------------


def run(names: List[str], repeat: int) -> List[dict]:
    rows = []
    for name in names:
        case = ENTRIES[name]()
        cpp_ms = time_ms(case.cpp, repeat)
        ref_ms = time_ms(case.reference, repeat)
        peer_ms = time_ms(case.peer, repeat) if case.peer is not None else None
        rows.append(
            {
                "name": name,
                "cpp_ms": round(cpp_ms, 4),
                "reference_ms": round(ref_ms, 4),
                "peer_ms": None if peer_ms is None else round(peer_ms, 4),
                "ratio": round(ref_ms / cpp_ms, 2),
                "_note": case.note,
            }
        )
    return rows


def print_table(rows: List[dict]) -> None:
    head = f"{'name':<34} {'cpp_ms':>9} {'reference_ms':>13} {'peer_ms':>9} {'ratio':>8}  note"
    print(head)
    print("-" * len(head))
    for r in rows:
        peer = "-" if r["peer_ms"] is None else f"{r['peer_ms']:.3f}"
        print(
            f"{r['name']:<34} {r['cpp_ms']:>9.3f} {r['reference_ms']:>13.3f} {peer:>9} "
            f"{r['ratio']:>8.1f}  {r['_note']}"
        )


def main(argv: List[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="FILE", help="write the results as a JSON list")
    parser.add_argument("--repeat", type=int, default=15, help="timed runs per implementation")
    parser.add_argument("--only", metavar="SUBSTRING", help="run only entries whose name has it")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    names = [n for n in ENTRIES if args.only is None or args.only in n]
    if not names:
        parser.error(f"no entry matches {args.only!r}; entries: {', '.join(ENTRIES)}")
    build = _core.build_info
    print(
        f"camproj bench: one thread, median of {args.repeat} runs after 2 warm-up runs; "
        f"build {build['build_type']}, numpy {np.__version__}, "
        f"opencv-python {cv2.__version__ if cv2 else 'absent'}"
    )
    rows = run(names, args.repeat)
    print_table(rows)
    if args.json:
        payload = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
        Path(args.json).write_text(json.dumps(payload, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
