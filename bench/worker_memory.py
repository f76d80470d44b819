"""Peak resident memory of one study worker (issue #18, item 6).

    python bench/worker_memory.py [--trials N] [--study single|multi]

Runs, in a fresh child process as the study runner's worker would (one ``WorkerState``:
one calibration, one rig reused from trial to trial), ``N`` trials of the detection study
(``camproj.trials.detection_study.detection_trial``: the feedback round, our detection,
the baselines' arms, the grading) and prints the child's peak resident set
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``, KiB on Linux) after the imports, after the
first trial and after the last: the peak of a worker, and whether it grows with the trials
(a leak, or buffers that are reallocated bigger each call). One thread, as in bench.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, os, resource, sys
for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[v] = "1"
def peak_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
def rss_mib():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
from camproj.app.setup import calibrate_sim
from camproj.sim.rig import SimRig
from camproj.sim.scene import parse_scene
from camproj.trials.detection_study import detection_trial, plan
from camproj.trials.runner import WorkerState, study_context
study, n = sys.argv[1], int(sys.argv[2])
out = {"after_imports_peak_mib": peak_mib()}
with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
    cal = calibrate_sim(rig, views=8)
out["after_calibration_peak_mib"] = peak_mib()
state = WorkerState(study_context(cal))
specs = plan(study, repeats=1)[:n]
rss = []
for spec in specs:
    detection_trial(state, spec)
    rss.append(rss_mib())
    if len(rss) == 1:
        out["after_first_trial_peak_mib"] = peak_mib()
out["trials"] = len(specs)
out["peak_mib"] = peak_mib()
out["rss_after_each_trial_mib"] = [round(r, 1) for r in rss]
print("WORKER_MEMORY " + json.dumps(out), flush=True)
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=6)
    parser.add_argument("--study", default="multi", choices=["single", "multi"])
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error("--trials must be >= 1")
    res = subprocess.run(
        [sys.executable, "-c", CHILD, args.study, str(args.trials)],
        check=True,
        capture_output=True,
        text=True,
    )
    line = [x for x in res.stdout.splitlines() if x.startswith("WORKER_MEMORY ")][-1]
    out = json.loads(line.split(" ", 1)[1])  # pybullet prints to stdout too
    for k, v in out.items():
        print(f"{k}: {v if not isinstance(v, float) else round(v, 1)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
