"""COERSU's pick against the camera-pose error, relative servoing beside an open-loop
grasp on the same coarse model (seed 002, Secs. 3.3-3.4; issue 15's robustness goal).

    python -m camproj.trials.coersu_pick_study --out DIR [--levels 0,5,10] [--seeds 3]

For each error level L (the believed camera pose L cm and L degrees off the surveyed
one, in a seeded random direction) and each seed (camera-error draw and target), the
default COERSU scene's target (cucumber, egg, kiwi in turn) is picked twice: with the
two-height relative visual servoing, and open loop (the coarse model's position,
touched and grasped without visual feedback). Writes ``DIR/picks.jsonl`` (one line per
pick: level, seed, mode and the pick.json fields) and ``DIR/summary.json`` (success
rate, median finger error and frames per level and mode). The prototypes are trained
once (``DIR/prototypes.json``, reused on a rerun).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from camproj.app import coersu as ac
from camproj.coersu.pick import PickParams
from camproj.coersu.recognition import PrototypeStore
from camproj.coersu.segmentation import TUNED_PARAMS

TARGETS = ("cucumber", "egg", "kiwi")


def run(out: Path, levels: list, seeds: int, first_seed: int = 100) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    pp = out / "prototypes.json"
    if pp.is_file():
        store = PrototypeStore.load(pp)
    else:
        store = ac.train_prototypes(TUNED_PARAMS)
        store.save(pp)
    rows = []
    with open(out / "picks.jsonl", "a") as f:
        for lv in levels:
            for k in range(seeds):
                seed = first_seed + k
                for mode in ("rvs", "open_loop"):
                    params = PickParams(open_loop=mode == "open_loop")
                    res = ac.run_pick(
                        ac.DEFAULT_SCENE, TARGETS[k % len(TARGETS)], out / "last", store,
                        TUNED_PARAMS, (lv / 100.0, float(lv)), seed, params, pictures=False,
                    )  # fmt: skip
                    row = {"level": lv, "seed": seed, "mode": mode, **res}
                    rows.append(row)
                    f.write(json.dumps(row, default=float) + "\n")
                    f.flush()
    summary = {}
    for lv in levels:
        for mode in ("rvs", "open_loop"):
            rs = [r for r in rows if r["level"] == lv and r["mode"] == mode]
            err = [r["xy_error_m"] for r in rs if r["xy_error_m"] is not None]
            summary[f"{lv}cm_{lv}deg_{mode}"] = {
                "n": len(rs),
                "success": sum(r["success"] for r in rs),
                "median_xy_error_mm": round(1000 * float(np.median(err)), 1) if err else None,
                "max_frames": max(r["frames"] for r in rs) if rs else None,
                "failures": [r["failure"] for r in rs if not r["success"]],
            }
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def main(argv: list | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--levels", default="0,5,10", help="camera errors, cm and deg")
    parser.add_argument("--seeds", type=int, default=3)
    a = parser.parse_args(argv)
    print(json.dumps(run(a.out, [float(v) for v in a.levels.split(",")], a.seeds), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
