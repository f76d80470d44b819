"""camproj benchmark harness: C++ core vs numpy reference (vs an OpenCV peer where one exists).

    python bench/run.py [--json FILE] [--repeat N] [--only SUBSTRING]

Every entry builds its inputs once; then, in this one process and on one thread, each
implementation is warmed up and timed ``--repeat`` times, and the median is reported.
``ratio`` = reference_ms / cpp_ms. ``peer_ms`` is an OpenCV-Python equivalent, or null
where OpenCV has none. Entries live in ``bench/entries_*.py``.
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
from harness import ENTRIES, cv2, time_ms  # noqa: E402  (sets one thread before numpy)

from camproj import _core  # noqa: E402

for _module in sorted(Path(__file__).resolve().parent.glob("entries_*.py")):
    importlib.import_module(_module.stem)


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
