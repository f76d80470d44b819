"""COERSU's recognition and yaw study on the simulated table (seed 002, Secs. 3.2, 3.6).

    python -m camproj.trials.coersu_recognition --out DIR [--params params.json]

Training: each of the twelve objects at 5 seeded poses under one lighting (the seed's
50 object-pose cases of its 10 prototypes, plus the egg and the lemon of its figures,
which need prototypes too to be recognised). Test: each object at 10 other seeded
poses under 3 seeded lightings (360 views). Per view: one object on the table, the
colour camera's image segmented with the given parameters (the tuner's params.json, or
the defaults), the largest object kept, its features classified by 5-NN with the
feature weights fitted on the training prototypes alone (leave-one-out,
:func:`camproj.coersu.recognition.fit_weights`); for the
elongated objects the principal-axis yaw (Eq. 7) mapped through the coarse camera
model (the believed pose 3 cm and 2 degrees off the truth, the table height touched) and
through the true pose, against the settled body's yaw. Writes ``DIR/summary.json``,
``DIR/confusion.csv`` and ``DIR/views.jsonl``. The robot frame is the table frame here.

This is an evaluator: it reads the simulator's truth (object identity, settled yaw, the
camera's true pose) to score the domain code, which never sees it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from camproj import _core
from camproj.coersu import geometry as geo
from camproj.coersu import orientation as ori
from camproj.coersu import recognition as rec
from camproj.coersu.segmentation import DEFAULT_PARAMS
from camproj.sim import coersu_objects as co
from camproj.sim.world import SimWorld

ELONGATED = ("banana", "cucumber", "eggplant", "spoon", "fork", "knife")
POSE_ERROR_M, POSE_ERROR_DEG = 0.03, 2.0


def _view(world: SimWorld, name: str, xy: tuple, yaw: float, light_seed: int, params: dict) -> dict:
    co.remove_objects(world)
    co.spawn_object(world, name, xy, yaw)
    world.settle()
    cam = world.rig.kinect
    rgb, _ = co.render_colour(world, cam.T_table_view, cam.intrinsics, co.lighting(light_seed))
    labels, n, _ = _core.coersu_segment(rgb, **params)
    out = {"name": name, "light": light_seed, "n_regions": n}
    if n == 0:
        return out
    m = _core.coersu_region_moments(labels, n, rgb)
    best = int(np.argmax(m[:, 13]))
    out["features"] = m[best, [12, 13, 9, 10, 14, 15, 16]].tolist()
    out["moments"] = m[best].tolist()
    out["truth_yaw_deg"] = co.object_truth(world)[0]["yaw_deg"]
    return out


def run(out: Path, params: dict, seed: int = 0) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, 21])

    def pose() -> tuple:
        return (
            (float(rng.uniform(-0.35, 0.35)), float(rng.uniform(-0.25, 0.2))),
            float(rng.uniform(-180, 180)),
        )

    world = co.make_coersu_world([], seed=seed)
    try:
        train, test = [], []
        for name in co.COERSU_OBJECTS:
            for _ in range(5):
                xy, yaw = pose()
                train.append(_view(world, name, xy, yaw, 1000 + seed, params))
        for name in co.COERSU_OBJECTS:
            for _ in range(10):
                xy, yaw = pose()
                for light in range(3):
                    test.append(_view(world, name, xy, yaw, 2000 + 10 * seed + light, params))
        cam = world.rig.kinect
        T_true, K = cam.T_table_view, cam.intrinsics.K
    finally:
        world.close()
    store = rec.train([(v["name"], np.array(v["features"])) for v in train if "features" in v])
    loo_equal = rec.loo_accuracy(store, store.weights)
    store.weights = rec.fit_weights(store)  # on the training prototypes alone
    store.save(out / "prototypes.json")
    true_cam = geo.CoarseCamera(K, T_true)
    belief = geo.CoarseCamera(K, geo.rough_pose(T_true, POSE_ERROR_M, POSE_ERROR_DEG, seed))
    names = list(co.COERSU_OBJECTS)
    confusion = np.zeros((len(names), len(names) + 1), int)  # last column: nothing found
    yaw_err = {"coarse": [], "true_pose": []}
    rows = []
    for v in test:
        i = names.index(v["name"])
        if "features" not in v:
            confusion[i, -1] += 1
            rows.append({"name": v["name"], "light": v["light"], "predicted": None})
            continue
        pred, _ = store.classify(np.array(v["features"]))
        confusion[i, names.index(pred)] += 1
        row = {"name": v["name"], "light": v["light"], "predicted": pred}
        if v["name"] in ELONGATED:
            c, theta = ori.principal_axis(np.array(v["moments"]))
            h = co.OBJECTS[v["name"]].height_m / 2
            for key, cam_model in (("coarse", belief), ("true_pose", true_cam)):
                yaw = ori.table_yaw_deg(cam_model, c, theta, h)
                e = abs(ori.fold_axis_deg(yaw - v["truth_yaw_deg"]))
                yaw_err[key].append(e)
                row[f"yaw_error_{key}_deg"] = round(e, 3)
        rows.append(row)
    correct = int(np.trace(confusion[:, : len(names)]))
    summary = {
        "params": params,
        "train_views": len(train),
        "test_views": len(test),
        "weights": dict(zip(rec.FEATURES, store.weights.tolist())),
        "train_loo_accuracy_equal_weights": round(loo_equal, 4),
        "train_loo_accuracy": round(rec.loo_accuracy(store, store.weights), 4),
        "correct": correct,
        "accuracy": round(correct / len(test), 4),
        "per_object_accuracy": {
            n: round(confusion[i, i] / confusion[i].sum(), 3) for i, n in enumerate(names)
        },
        "seconds": round(time.perf_counter() - t0, 1),
    }
    for key, errs in yaw_err.items():
        e = np.array(errs)
        summary[f"yaw_{key}"] = {
            "n": int(e.size),
            "mean_deg": round(float(e.mean()), 3),
            "p95_deg": round(float(np.percentile(e, 95)), 3),
            "max_deg": round(float(e.max()), 3),
        }
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    with open(out / "confusion.csv", "w") as f:
        f.write("truth," + ",".join(names) + ",none\n")
        for i, n in enumerate(names):
            f.write(n + "," + ",".join(str(x) for x in confusion[i]) + "\n")
    with open(out / "views.jsonl", "w") as f:
        for r in rows:
            f.write(json.dumps(r) + "\n")
    return summary


def main(argv: list | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--params", type=Path, help="the tuner's params.json (default: defaults)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    params = dict(DEFAULT_PARAMS)
    if args.params:
        params = json.loads(args.params.read_text())["params"]
    summary = run(args.out, params, args.seed)
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
