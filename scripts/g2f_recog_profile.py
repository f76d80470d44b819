"""Profile the g2f-recognition query (issue #16: recognition <= 50 ms per query).

``save DIR --seed S [--unknown N]``: render the study's views (``recognition_specs(50, 2,
N, S)``, the same views as ``camproj trials g2f-recognition --seed S --g2f-unknown N``) and
store each query's stereo segment (``uv``, ``des``) and truth in ``DIR/queries.npz``.

``time DIR DB [--repeats R]``: on the stored queries against the database ``DB`` (a study's
``DIR/db``), one process: the time of each piece
of one query's pieces (retrieval; per verified candidate the ratio-test matches and the
RANSAC homography), then ``recognise`` as in round 5
(every candidate with enough matches verified, numpy's BLAS threads as set: ``before``),
with numpy's BLAS on one thread (``one_thread``) and with the RANSAC pruned too (``after``,
the default), each variant over all queries in turn, wall (perf_counter) and CPU (process_time,
and thread_time: this thread alone) medians by kind, the load average before and after,
and whether every decision (label, template, inliers) is the same.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

# round 5's recognise; numpy's BLAS on one thread; and the candidates' RANSAC pruned
VARIANTS = {
    "before": {"prune": False, "blas_threads": None},
    "one_thread": {"prune": False, "blas_threads": 1},
    "after": {"prune": True, "blas_threads": 1},
}


def save(out: Path, seed: int, unknown: int) -> None:
    from camproj.trials import g2f_studies as gs
    from camproj.trials.runner import WorkerState

    state = WorkerState({})
    keys, uvs, dess, labels = [], [], [], []
    for spec in gs.recognition_specs(50, 2, unknown, seed):
        q = gs.recognition_query(state, spec)
        keys.append(spec.key)
        uvs.append(np.asarray(q["uv"], np.float32).reshape(-1, 2))
        dess.append(np.asarray(q["des"], np.float32).reshape(-1, 128))
        labels.append(q["true_label"])
        print(spec.key, len(q["des"]), flush=True)
    out.mkdir(parents=True, exist_ok=True)
    n = np.array([len(d) for d in dess])
    np.savez_compressed(out / "queries.npz", keys=np.array(keys), n=n, labels=np.array(labels),
                        uv=np.concatenate(uvs), des=np.concatenate(dess))  # fmt: skip


def load_queries(path: Path) -> list[tuple]:
    z = np.load(path)
    cut = np.concatenate([[0], np.cumsum(z["n"])])
    return [(str(k), z["uv"][a:b], z["des"][a:b], int(t))
            for k, a, b, t in zip(z["keys"], cut[:-1], cut[1:], z["labels"])]  # fmt: skip


class Clock:
    """Wall, process CPU and thread CPU of a block, in ms."""

    def __enter__(self) -> Clock:
        self.w, self.p, self.t = time.perf_counter(), time.process_time(), time.thread_time()
        return self

    def __exit__(self, *a: object) -> None:
        self.ms = 1e3 * (time.perf_counter() - self.w)
        self.cpu = 1e3 * (time.process_time() - self.p)
        self.thr = 1e3 * (time.thread_time() - self.t)


def pieces(db: object, uv: np.ndarray, des: np.ndarray) -> dict:
    """One query's pieces, as recognise (prune=False, blas_threads=None) runs them, timed
    in CPU ms (process_time: all threads)."""
    import cv2

    from camproj.g2f.recognition import ratio_matches

    out = {"retrieval": 0.0, "matches": 0.0, "ransac": 0.0, "n_verified": 0, "n_ransac": 0}
    with Clock() as c:
        docs, _ = db.retrieve(des, 5)
    out["retrieval"] = c.cpu
    for d in docs:
        t = db.templates[int(d)]
        with Clock() as c:
            qi, ti = ratio_matches(des, t.descriptors, 0.8)
        out["matches"] += c.cpu
        out["n_verified"] += 1
        n_in = 0
        if len(qi) >= 15:
            with Clock() as c:
                _, mask = cv2.findHomography(t.uv[ti], uv[qi], cv2.RANSAC, 4.0, maxIters=500,
                                             confidence=0.995)  # fmt: skip
            out["ransac"] += c.cpu
            out["n_ransac"] += 1
            n_in = 0 if mask is None else int(mask.sum())
        if n_in >= 40:
            break
    return out


def time_queries(qdir: Path, db_dir: Path, repeats: int) -> dict:
    from camproj.app.g2f import load_db

    db, _ = load_db(db_dir)
    queries = [q for q in load_queries(qdir / "queries.npz") if len(q[2]) >= 2]
    load0 = os.getloadavg()
    rows = [{"key": k, "known": t >= 0, "truth": t} for k, _, _, t in queries]
    # each variant over all queries in turn, the new ones first: after a call on two BLAS
    # threads, OpenBLAS's second thread spins on for a while and its CPU would be counted
    # against whatever runs next
    for name in ("after", "one_thread", "before"):
        for _ in range(repeats):
            for row, (_, uv, des, _) in zip(rows, queries):
                with Clock() as c:
                    r = db.recognise(uv, des, **VARIANTS[name])
                row.setdefault(name, []).append((c.ms, c.cpu, c.thr))
                row[name + "_decision"] = (int(r["label"]), int(r["template"]), int(r["inliers"]))
    for row, (_, uv, des, _) in zip(rows, queries):
        row["pieces"] = pieces(db, uv, des)
        row["same"] = all(row[n + "_decision"] == row["before_decision"] for n in VARIANTS)
        row["right"] = row["after_decision"][0] == row["truth"]
    load1 = os.getloadavg()
    summary = {"queries": len(rows), "repeats": repeats, "loadavg_before": load0,
               "loadavg_after": load1, "all_same": all(r["same"] for r in rows),
               "right": sum(r["right"] for r in rows)}  # fmt: skip
    for kind, sel in (("all", lambda r: True), ("known", lambda r: r["known"]),
                      ("unknown", lambda r: not r["known"])):  # fmt: skip
        rs = [r for r in rows if sel(r)]
        if not rs:
            continue
        k = {}
        for name in VARIANTS:
            a = np.array([np.median(np.array(r[name]), axis=0) for r in rs])
            k[name] = dict(zip(("wall_ms", "cpu_ms", "thread_ms"), np.median(a, axis=0).round(2)))
        for piece in ("retrieval", "matches", "ransac", "n_verified", "n_ransac"):
            k[piece] = round(float(np.median([r["pieces"][piece] for r in rs])), 2)
        summary[kind] = {"n": len(rs)} | k
    return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("save")
    s.add_argument("out", type=Path)
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--unknown", type=int, default=25)
    t = sub.add_parser("time")
    t.add_argument("queries", type=Path)
    t.add_argument("db", type=Path)
    t.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    if a.cmd == "save":
        save(a.out, a.seed, a.unknown)
    else:
        print(json.dumps(time_queries(a.queries, a.db, a.repeats), indent=1, default=str))


if __name__ == "__main__":
    main()
