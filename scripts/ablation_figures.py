"""Pictures of the saliency model for one scene per family (issue #20, report.md).

    python scripts/ablation_figures.py DIR [--out FOLDER] [--seed N] [--saliency-threshold T]

For each family of :mod:`camproj.sim.families`, the scene of seed N (default the first test
seed) on the rig calibrated in ``DIR/calibration.json`` (an ablation study's folder): one
PNG ``<family>.png`` in FOLDER (default ``DIR/figures``) with the blanked Kinect view, the
four conspicuity maps of intensity, colour, orientation and disparity (each titled with its
weight W = −ln p(M), seed Sec. 2.2), the saliency map S and the thresholded map (seed
Fig. 3 e, f), and the detections drawn on the view.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from camproj import _core
from camproj.calib.calibration import Calibration
from camproj.perception.detect import FEATURES, DetectionParams, detect
from camproj.perception.figures import overlay
from camproj.perception.live import capture_blanked
from camproj.sim.families import FAMILIES, family_scene
from camproj.sim.rig import SimRig
from camproj.trials.ablation_study import TEST_SEED0, THRESHOLD


def _tile(img: np.ndarray, title: str, size: tuple[int, int]) -> np.ndarray:
    if img.ndim == 2:
        img = np.repeat(np.clip(img * 255, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)
    img = cv2.resize(img, size, interpolation=cv2.INTER_NEAREST)
    bar = np.full((22, size[0], 3), 255, np.uint8)
    cv2.putText(bar, title, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([bar, img], axis=0)


def figure(rig: SimRig, cal: Calibration, params: DetectionParams) -> tuple[np.ndarray, list]:
    frame = cal.undistort_frame(capture_blanked(rig))
    det = detect(frame, cal, params)
    _, cons, _ = _core.saliency(
        np.ascontiguousarray(frame.rgb),
        det.disparity_background_removed,
        weight_tau=params.weight_tau,
    )
    size = (240, 180)
    tiles = [_tile(frame.rgb, "Kinect view (blanked)", size)]
    tiles += [_tile(cons[i], f"{f}: W {det.weights[i]:.2f}", size) for i, f in enumerate(FEATURES)]
    tiles += [_tile(det.saliency, "saliency S", size)]
    above = det.saliency_thresholded.astype(np.float32)
    tiles += [_tile(above, f"S > {params.saliency_threshold:g}: {100 * above.mean():.0f} %", size)]
    tiles += [_tile(overlay(det, frame.rgb, frame.intrinsics), f"{len(det.objects)} found", size)]
    top, bottom = np.concatenate(tiles[:4], axis=1), np.concatenate(tiles[4:], axis=1)
    return np.concatenate([top, bottom], axis=0), [float(w) for w in det.weights]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--out", help="where the pictures go [DIR/figures]")
    ap.add_argument("--seed", type=int, default=TEST_SEED0)
    ap.add_argument("--saliency-threshold", type=float, default=THRESHOLD)
    a = ap.parse_args()
    out = Path(a.out) if a.out else Path(a.dir) / "figures"
    out.mkdir(parents=True, exist_ok=True)
    cal = Calibration.load(Path(a.dir) / "calibration.json")
    params = DetectionParams(saliency_threshold=a.saliency_threshold)
    for fam in FAMILIES:
        with SimRig(family_scene(fam, a.seed)) as rig:
            pic, w = figure(rig, cal, params)
        cv2.imwrite(str(out / f"{fam}.png"), cv2.cvtColor(pic, cv2.COLOR_RGB2BGR))
        print(fam, " ".join(f"{f} {v:.2f}" for f, v in zip(FEATURES, w)), out / f"{fam}.png")


if __name__ == "__main__":
    main()
