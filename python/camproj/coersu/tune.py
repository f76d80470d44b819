"""The off-line genetic tuning of COERSU's segmentation, end to end (seed 002, Sec. 3.1).

    python -m camproj.coersu.tune --views VIEWS --out DIR [--seed 0] [--test-views TEST]

reads the ground-truth views of ``VIEWS`` (``views.json`` with per view a colour image
and its ground-truth edge image, as :mod:`camproj.sim.coersu_views` writes them, or as
a person would label them by hand), runs the genetic tuner (:mod:`camproj.coersu.ga`:
population 20, 30 generations, fitness Eq. 1 over all the views) and writes
``DIR/params.json`` (the nine tuned parameters, with the training error and the
defaults'), ``DIR/ga_log.csv`` (best and mean fitness per generation) and
``DIR/fitness.png``. With ``--test-views``, the tuned and the default parameters' edge
errors on those held-out views go into ``params.json`` too. Nothing here touches the
simulator.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from camproj.coersu import ga
from camproj.coersu.segmentation import (
    DEFAULT_PARAMS,
    EDGE_TOL_PX,
    GENES,
    decode,
    segmentation_error,
)
from camproj.errors import InputError


def load_views(folder: Path) -> tuple[list, list]:
    """(colour images (H, W, 3) uint8 RGB, truth edge images (H, W) uint8 0/1) of a
    views folder; a missing or unreadable file raises InputError naming it."""
    index = folder / "views.json"
    try:
        rows = json.loads(index.read_text())["views"]
    except (OSError, ValueError, KeyError) as exc:
        raise InputError("views.json", f"cannot read the views index: {exc}", str(index)) from exc
    images, truths = [], []
    for i, row in enumerate(rows):
        bgr = cv2.imread(str(folder / row["rgb"]), cv2.IMREAD_COLOR)
        edges = cv2.imread(str(folder / row["edges"]), cv2.IMREAD_GRAYSCALE)
        if bgr is None or edges is None:
            raise InputError(f"views[{i}]", "image or edge file missing or unreadable", str(index))
        if edges.shape != bgr.shape[:2]:
            raise InputError(f"views[{i}].edges", "not the colour image's size", str(index))
        images.append(np.ascontiguousarray(bgr[:, :, ::-1]))
        truths.append((edges > 0).astype(np.uint8))
    return images, truths


def tune(
    images: list, truths: list, seed: int, population: int = ga.POPULATION,
    generations: int = ga.GENERATIONS,
) -> tuple[ga.GAResult, float, float]:  # fmt: skip
    """Run the tuner; returns (result, wall seconds, CPU seconds of this process)."""

    def error_of(c: np.ndarray) -> float:
        return float(segmentation_error(images, truths, decode(c)))

    def key(c: np.ndarray) -> tuple:
        return tuple(sorted(decode(c).items()))

    t0, c0 = time.perf_counter(), time.process_time()
    res = ga.run_ga(error_of, GENES, seed, key=key, population=population, generations=generations)
    return res, time.perf_counter() - t0, time.process_time() - c0


def plot_log(log: list, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = [r["generation"] for r in log]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(g, [r["best_fitness"] for r in log], label="best")
    ax.plot(g, [r["mean_fitness"] for r in log], label="mean")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness 1 / (error + 1)")
    ax.set_yscale("log")
    ax.legend()
    ax.set_title("COERSU genetic tuner (seed 002, Eq. 1)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", required=True, type=Path, help="training views folder")
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seed", type=int, default=0, help="the tuner's random seed")
    parser.add_argument("--test-views", type=Path, help="held-out views folder")
    args = parser.parse_args(argv)
    try:
        images, truths = load_views(args.views)
        test = load_views(args.test_views) if args.test_views else None
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    report = run(images, truths, args.out, args.seed, test)
    print(json.dumps(report, indent=1))
    return 0


def run(
    images: list, truths: list, out: Path, seed: int = 0, test: tuple | None = None,
    population: int = ga.POPULATION, generations: int = ga.GENERATIONS,
) -> dict:  # fmt: skip
    """Tune on (images, truths), write ``params.json``, ``ga_log.csv``, ``fitness.png``
    into ``out``; with ``test`` (images, truths) the held-out errors too. The report."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    res, seconds, cpu_seconds = tune(images, truths, seed, population, generations)
    params = decode(res.best)
    report = {
        "params": params,
        "defaults": DEFAULT_PARAMS,
        "edge_tol_px": EDGE_TOL_PX,
        "seed": seed,
        "population": population,
        "generations": generations,
        "views": len(images),
        "train_error": res.best_error,
        "train_error_defaults": segmentation_error(images, truths, DEFAULT_PARAMS),
        "ga_seconds": round(seconds, 2),
        "ga_cpu_seconds": round(cpu_seconds, 2),
        "evaluations": res.evaluations,
    }
    if test is not None:
        report["test_views"] = len(test[0])
        report["test_error"] = segmentation_error(*test, params)
        report["test_error_defaults"] = segmentation_error(*test, DEFAULT_PARAMS)
        report["test_error_reduction"] = round(
            1.0 - report["test_error"] / max(report["test_error_defaults"], 1), 4
        )
    (out / "params.json").write_text(json.dumps(report, indent=1) + "\n")
    with open(out / "ga_log.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(res.log[0]))
        w.writeheader()
        w.writerows(res.log)
    plot_log(res.log, out / "fitness.png")
    return report


if __name__ == "__main__":
    sys.exit(main())
