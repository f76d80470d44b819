"""The tuner end to end on small synthetic views (seed 002, Sec. 3.1)."""

import csv
import json

import cv2
import numpy as np

from camproj import _core
from camproj.coersu import tune


def _write_views(folder, seeds):
    folder.mkdir()
    rows = []
    for s in seeds:
        rng = np.random.default_rng(s)
        img = np.full((90, 120, 3), (184, 168, 143), np.uint8)
        for _ in range(3):
            c = (int(rng.integers(20, 100)), int(rng.integers(20, 70)))
            ax = (int(rng.integers(6, 16)), int(rng.integers(4, 9)))
            colour = tuple(int(v) for v in rng.integers(20, 240, 3))
            cv2.ellipse(img, c, ax, float(rng.uniform(0, 180)), 0, 360, colour, -1)
        # the truth: the colour image's own object mask
        labels = (np.abs(img.astype(int) - (184, 168, 143)).sum(axis=2) > 0).astype(np.int32)
        img = np.clip(img + rng.normal(0, 1.5, img.shape), 0, 255).astype(np.uint8)
        cv2.imwrite(str(folder / f"v{s}.png"), img[:, :, ::-1])
        cv2.imwrite(str(folder / f"e{s}.png"), _core.coersu_label_edges(labels) * 255)
        rows.append({"seed": s, "rgb": f"v{s}.png", "edges": f"e{s}.png"})
    (folder / "views.json").write_text(json.dumps({"views": rows}))


def test_tune_end_to_end(tmp_path):
    _write_views(tmp_path / "train", [0, 1])
    _write_views(tmp_path / "test", [5])
    out = tmp_path / "out"
    argv = ["--views", str(tmp_path / "train"), "--test-views", str(tmp_path / "test")]
    assert tune.main(argv + ["--out", str(out), "--seed", "3"]) == 0
    report = json.loads((out / "params.json").read_text())
    assert set(report["params"]) == set(report["defaults"])
    with open(out / "ga_log.csv") as f:
        log = list(csv.DictReader(f))
    assert len(log) == 30
    assert report["train_error"] == min(float(r["best_error"]) for r in log)
    assert (out / "fitness.png").stat().st_size > 1000
    assert report["test_error"] >= 0 and "test_error_reduction" in report
    # deterministic for a seed
    assert tune.main(argv + ["--out", str(tmp_path / "again"), "--seed", "3"]) == 0
    again = json.loads((tmp_path / "again" / "params.json").read_text())
    assert again["params"] == report["params"]


def test_missing_views_is_an_input_error(tmp_path, capsys):
    assert tune.main(["--views", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert "views.json" in capsys.readouterr().err


def test_domain_package_does_not_import_the_simulator():
    import subprocess
    import sys

    code = (
        "import sys, camproj.coersu.ga, camproj.coersu.geometry, camproj.coersu.orientation, "
        "camproj.coersu.recognition, camproj.coersu.segmentation, camproj.coersu.tune; "
        "bad = [m for m in sys.modules if m.startswith('camproj.sim') or m == 'pybullet']; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
