"""Save the first stereo pair of every g2f-stereo trial (the gross motion's view) with what
the system knows (K, the nominal extrinsics, the head's pose, the point of interest) and,
for grading only, the true face normal and depth map; then replay the normal vote on them.

    .venv/bin/python scripts/g2f_vote_views.py save --seed 0 --out DIR
    .venv/bin/python scripts/g2f_vote_views.py vote DIR

Used in issue #16's fifth round to choose the vote's matching (SIFT or dense block matching,
``g2f.stereo.dense_matches``) and its settings on the tuning seed 0 only (docs/parameters.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def save(seed: int, out: Path, repeats: int = 3) -> None:
    from camproj.trials.g2f_studies import gross_view, stereo_specs
    from camproj.trials.runner import WorkerState

    out.mkdir(parents=True, exist_ok=True)
    state = WorkerState({})
    for spec in stereo_specs(repeats, seed):
        f = out / f"{spec.key}.npz"
        if f.exists():
            continue
        v = gross_view(state, spec.spec)
        np.savez_compressed(
            f, **{k: v[k] for k in ("K", "R_s", "T_s", "T_w_l", "left", "right", "poi",
                                     "n_face", "depth")},
            distance_m=spec.spec["distance_m"], pose=spec.spec["pose"],
        )  # fmt: skip
        print(spec.key, flush=True)


def vote(folder: Path, variants: list[str]) -> None:
    from camproj.eval import g2f_studies as ev
    from camproj.g2f import normals, stereo
    from camproj.trials.g2f_studies import _stereo_matches

    files = sorted(folder.glob("*.npz"))
    table: dict = {}
    for f in files:
        z = np.load(f)
        K, R_s, T_s = z["K"], z["R_s"], z["T_s"]
        for name in variants:
            kind, *opts = name.split(":")
            kw = dict(o.split("=") for o in opts)
            if kind == "sift":
                m = _stereo_matches(z["left"], z["right"], K, R_s, T_s)
                uvL, uvR = m["uv_L"], m["uv_R"]
            else:
                uvL, uvR = stereo.dense_matches(z["left"], z["right"], K, K, R_s, T_s,
                                                block_px=int(kw.get("block", 5)))  # fmt: skip
            right, npts, err = False, 0, []
            if len(uvL) >= 5:
                cl = stereo.object_cloud(uvL, uvR, K, K, R_s, T_s, z["poi"])
                npts = len(cl["X_L_m"])
                if npts >= 5:
                    e = ev.depth_relative_errors(uvL[cl["keep"]], cl["X_L_m"][:, 2], z["depth"])
                    err = e[np.isfinite(e)].tolist()
                    vt = normals.vote_stereo_cloud(
                        cl["X_L_m"],
                        z["T_w_l"],
                        K[0, 0],
                        float(np.linalg.norm(T_s)),
                        float(kw.get("disp", stereo.DISPARITY_ERR_PX)),
                    )
                    ti, _ = ev.true_prototype(vt["prototypes"], z["n_face"])
                    right = int(vt["index"]) == ti
            key = (name, float(z["distance_m"]))
            t = table.setdefault(key, {"right": 0, "n": 0, "pts": [], "err": []})
            t["right"] += int(right)
            t["n"] += 1
            t["pts"].append(npts)
            t["err"] += err
    for name in variants:
        cells = []
        tot = [0, 0]
        for d in sorted({k[1] for k in table}):
            t = table[(name, d)]
            tot[0] += t["right"]
            tot[1] += t["n"]
            med = f"{100 * np.median(t['err']):.2f}%" if t["err"] else "-"
            cells.append(f"{d:.1f}m {t['right']}/{t['n']} pts {int(np.median(t['pts']))} err {med}")
        print(f"{name}: {tot[0]}/{tot[1]} | " + " | ".join(cells), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("save")
    a.add_argument("--seed", type=int, required=True)
    a.add_argument("--out", type=Path, required=True)
    b = sub.add_parser("vote")
    b.add_argument("folder", type=Path)
    b.add_argument("--variants", default="sift,dense")
    args = ap.parse_args()
    if args.cmd == "save":
        save(args.seed, args.out)
    else:
        vote(args.folder, args.variants.split(","))


if __name__ == "__main__":
    main()
