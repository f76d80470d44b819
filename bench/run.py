"""camproj benchmark harness: C++ core vs numpy reference (vs an OpenCV peer where one exists).

    python bench/run.py [--json FILE] [--repeat N] [--only SUBSTRING]

Every entry builds its inputs once; then, in this one process and on one thread, each
implementation is warmed up and timed ``--repeat`` times, in turn (one run of each per
round, so that the load of a shared machine falls on all alike), and the median is
reported.
``ratio`` = reference_ms / cpp_ms. ``peer_ms`` is an OpenCV-Python equivalent, or null
where OpenCV has none; ``peers_ms`` holds every peer timed in the run (OpenCV, Open3D,
OpenCV-contrib), ``vs_peer`` = the fastest peer's ms / cpp_ms (> 1: ours is faster).
The floor: the run first measures the copy rate of a frame-sized buffer
(``harness.copy_rate_bytes_per_ms``); an entry that states its ``input_bytes`` gets
``floor_ms`` = input_bytes / that rate (streaming its input once) and ``x_floor`` =
cpp_ms / floor_ms. Entries live in ``bench/entries_*.py``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from typing import List

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
from harness import (  # noqa: E402  (sets one thread before numpy)
    ENTRIES,
    copy_rate_bytes_per_ms,
    cv2,
    time_interleaved_ms,
)

from camproj import _core  # noqa: E402

for _module in sorted(Path(__file__).resolve().parent.glob("entries_*.py")):
    importlib.import_module(_module.stem)


def run(names: List[str], repeat: int, rate: float) -> List[dict]:
    """One row per entry; ``rate``: the copy rate of this run, bytes per ms."""
    rows = []
    for name in names:
        case = ENTRIES[name]()
        fns = {"cpp": case.cpp, "reference": case.reference}
        if case.peer is not None:
            fns["opencv"] = case.peer
        fns.update(case.peers)
        ms = time_interleaved_ms(fns, repeat)
        cpp_ms, ref_ms = ms.pop("cpp"), ms.pop("reference")
        peer_ms = ms.get("opencv")
        peers = {k: round(v, 4) for k, v in ms.items()}
        floor_ms = None if case.input_bytes is None else case.input_bytes / rate
        rows.append(
            {
                "name": name,
                "cpp_ms": round(cpp_ms, 4),
                "reference_ms": round(ref_ms, 4),
                "peer_ms": None if peer_ms is None else round(peer_ms, 4),
                "ratio": round(ref_ms / cpp_ms, 2),
                "peers_ms": peers,
                "vs_peer": round(min(peers.values()) / cpp_ms, 2) if peers else None,
                "input_bytes": case.input_bytes,
                "floor_ms": None if floor_ms is None else round(floor_ms, 4),
                "x_floor": None if floor_ms is None else round(cpp_ms / floor_ms, 1),
                "_note": case.note,
            }
        )
    return rows


def print_table(rows: List[dict]) -> None:
    head = (
        f"{'name':<34} {'cpp_ms':>9} {'reference_ms':>13} {'ratio':>7} "
        f"{'peers_ms':<32} {'vs_peer':>7} {'floor_ms':>8} {'x_floor':>7}  note"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        peers = ", ".join(f"{k} {v:.3f}" for k, v in r["peers_ms"].items()) or "-"
        vs = "-" if r["vs_peer"] is None else f"{r['vs_peer']:.2f}"
        floor = "-" if r["floor_ms"] is None else f"{r['floor_ms']:.3f}"
        xf = "-" if r["x_floor"] is None else f"{r['x_floor']:.1f}"
        print(
            f"{r['name']:<34} {r['cpp_ms']:>9.3f} {r['reference_ms']:>13.3f} "
            f"{r['ratio']:>7.1f} {peers:<32} {vs:>7} {floor:>8} {xf:>7}  {r['_note']}"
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
    rate = copy_rate_bytes_per_ms()
    print(
        f"floor: a copy of a 640x480 float32 frame (1.2 MB) streams at {rate / 1e6:.2f} GB/s "
        "in this run; floor_ms = input_bytes / that rate, x_floor = cpp_ms / floor_ms"
    )
    rows = run(names, args.repeat, rate)
    print_table(rows)
    if args.json:
        payload = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
        payload.append({"name": "_floor", "copy_rate_gb_per_s": round(rate / 1e6, 3)})
        Path(args.json).write_text(json.dumps(payload, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
