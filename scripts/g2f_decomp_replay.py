"""Replay the decomposition's choice (seed 003 §III-C) on the frames a g2f-stereo study
recorded (each frame's ``decomposition[i]["raw"]``: the ferns pairs on left and right, the
candidates, K and the nominal stereo extrinsics; the true index from the evaluator).

    .venv/bin/python scripts/g2f_decomp_replay.py DIR [DIR ...]

Prints, per scorer, the frames where it picks the true candidate. Used to choose
``fine.choose_by_stereo``'s score on ``--seed 0`` (docs/parameters.md); round 5 added the
scores with the template's plane distance d* known (``d_star_m``)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from camproj.g2f import fine
from camproj.trials.g2f_studies import STANDOFF_M  # the templates' d*, known to the system
from camproj.trials.store import load_trials


def frames(folder: Path) -> list[dict]:
    out = []
    for r in load_trials(folder, "g2f-stereo"):
        for j, f in enumerate((r.get("scores") or {}).get("decomposition", [])):
            if "raw" in f and f.get("n_solutions", 0) >= 2:
                out.append({**f, "key": r.get("key"), "frame": j})
    return out


def main(argv: list[str]) -> None:
    for d in argv:
        fr = frames(Path(d))
        scorers = {
            "transfer, median (round 3)": dict(score="transfer", loss="median"),
            "inverse depth, median": dict(score="inverse_depth", loss="median"),
            "inverse depth, squares": dict(score="inverse_depth", loss="sq"),
            "inverse depth, Huber (round 4)": dict(score="inverse_depth", loss="huber"),
            "inverse depth, median, d* known": dict(
                score="inverse_depth", loss="median", d_star_m=STANDOFF_M
            ),
            "inverse depth, squares, d* known": dict(
                score="inverse_depth", loss="sq", d_star_m=STANDOFF_M
            ),
            "inverse depth, Huber, d* known (round 5)": dict(
                score="inverse_depth", loss="huber", d_star_m=STANDOFF_M
            ),
            "cheirality": None,
        }
        print(f"{d}: {len(fr)} frames with two or more candidates")
        for name, fn in scorers.items():
            right, missed = 0, []
            for f in fr:
                raw = f["raw"]
                sols = [{k: np.array(v) for k, v in o.items()} for o in raw["sols"]]
                if fn is None:
                    i = fine.choose_by_cheirality(sols, _args(raw)[0], np.array(raw["K"]))
                else:
                    i = fine.choose_by_stereo(sols, *_args(raw), **fn)[0]
                right += int(i == f["true"])
                if i != f["true"]:
                    missed.append(f"{f['key']}:{f['frame']}")
            print(
                f"  {name}: {right} / {len(fr)} = {100 * right / max(len(fr), 1):.1f} %"
                + (f"  missed {' '.join(missed)}" if len(missed) <= 10 else "")
            )


def _args(raw: dict) -> tuple:
    K = np.array(raw["K"])
    uvt = np.array(raw["uv_template"]).reshape(-1, 2)
    return (uvt, np.array(raw["uv_right"]).reshape(-1, 2), K, K, np.array(raw["R_s"]),
            np.array(raw["T_s"]), np.array(raw["uv_left"]).reshape(-1, 2))  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:])
