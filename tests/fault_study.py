"""A small deterministic study for tests/test_store_faults.py, runnable as a process to kill.

``python tests/fault_study.py OUT N WORKERS`` runs :func:`study` (N trials) into OUT through
the real runner and store (camproj.trials.runner.run), as ``camproj trials`` does, and
exits 2 with one line for a refused folder or a full disk (the CLI's contract). Each trial
is a pure function of its spec (a seeded draw, then a sleep of ``FAULT_TRIAL_S`` seconds so
that a kill lands mid-study), so its row is the same wherever and whenever it runs.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from camproj.errors import CamprojError
from camproj.trials.runner import Study, TrialSpec, run


def trial(state: object, spec: TrialSpec) -> dict:
    x = np.random.default_rng([spec.scene_seed, spec.repeat]).normal(size=256)
    time.sleep(float(os.environ.get("FAULT_TRIAL_S", "0")))
    ok = bool(x.mean() > 0)
    return {
        "success": ok,
        "failure_reason": None if ok else "mean <= 0",
        "scores": [{"name": spec.key, "std": float(x.std())}],
        "result": {"sum": float(x.sum()), "max": float(x.max())},
    }


def study(n: int) -> Study:
    specs = [TrialSpec(f"t{i:04d}", 100 + i, i % 3, {"i": i}) for i in range(n)]
    return Study("faults", specs, trial, context={"kind": "fault-study"})


def main(argv: list[str]) -> int:
    out, n, workers = argv[0], int(argv[1]), int(argv[2])
    try:
        stats = run(study(n), out, workers=workers, progress=False)
    except CamprojError as e:
        print(f"fault_study: {e}", file=sys.stderr)
        return 2
    print(f"{stats.ran} trials run, {stats.skipped} already done")
    return 0


if __name__ == "__main__":
    import fault_study  # the trial by its module name, as the spawned workers import it

    sys.exit(fault_study.main(sys.argv[1:]))
