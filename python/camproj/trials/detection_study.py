"""Detection studies of the seed's Sec. 5.2 (single objects; multiple objects, Table I).

``single``: every library object at 5 poses × ``repeats`` (the seed: 20 objects × 5 poses
× 3 repeats = 300 trials); ``multi``: 20 generated scenes of 3–5 objects, 10 with an
occluding pair and 10 without, × ``repeats``. Repeats differ in the sensor-noise seed and
the room lighting (room gain 1.0, 0.85, 1.15, ...). A trial is a pure function of its
scene seed and repeat number.

One calibration (made first, on the empty table, unless given) and one simulated rig
serve the whole study; each trial swaps the objects in. Each trial's row is appended to
``results.jsonl`` as it finishes; ``summary.md`` and ``summary.json`` are written at the
end, with a gallery of failures (the Kinect view with the regions and frames drawn, and
the thresholded saliency).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from camproj.perception.detect import DetectionParams
from camproj.perception.figures import detections_dict, overlay
from camproj.perception.pipeline import calibrate_rig_for, detect_on_rig
from camproj.sim.generator import generate_scene, single_object_scene
from camproj.sim.library import library_names
from camproj.sim.rig import SimRig
from camproj.sim.scene import Scene
from camproj.sim.truth import truth_dict
from camproj.trials.evaluate import score_scene

ROOM_GAINS = (1.0, 0.85, 1.15)
N_POSES = 5
GALLERY_MAX = 40


@dataclass(frozen=True)
class Trial:
    study: str
    scene: Scene
    repeat: int
    occlusion: bool | None

    @property
    def key(self) -> str:
        return f"{self.scene.name}/r{self.repeat}"

    def staged_scene(self) -> Scene:
        """The scene with this repeat's lighting."""
        gain = ROOM_GAINS[self.repeat % len(ROOM_GAINS)]
        rig = dict(self.scene.rig)
        rig["lighting"] = {**rig.get("lighting", {}), "room_gain": gain}
        return Scene(self.scene.name, self.scene.seed, self.scene.objects, rig)

    @property
    def sensor_seed(self) -> int:
        return int(self.scene.seed) * 1000 + self.repeat


def plan(
    study: str, repeats: int = 3, objects: list[str] | None = None, seed: int = 0
) -> list[Trial]:
    """The trials of a study, in a fixed order."""
    trials = []
    if study == "single":
        names = objects or library_names()
        unknown = sorted(set(names) - set(library_names()))
        if unknown:
            from camproj.errors import InputError

            raise InputError("--objects", f"not in the library: {', '.join(unknown)}")
        for name in names:
            for pose in range(N_POSES):
                scene = single_object_scene(name, pose, n_poses=N_POSES)
                trials += [Trial(study, scene, r, None) for r in range(repeats)]
    elif study == "multi":
        for i in range(20):
            occ = i % 2 == 1
            scene = generate_scene(seed * 100 + 1000 + i, kind="multi", occlusion=occ)
            trials += [Trial(study, scene, r, occ) for r in range(repeats)]
    else:
        raise ValueError(f"unknown study {study!r}")
    return trials


def run_study(
    study: str,
    out: Path,
    *,
    limit: int | None = None,
    repeats: int = 3,
    objects: list[str] | None = None,
    seed: int = 0,
    calibration: str | None = None,
    params: DetectionParams | None = None,
) -> str:
    """Run a detection study into ``out``; returns the summary as Markdown."""
    from camproj.calib.calibration import Calibration

    trials = plan(study, repeats, objects, seed)[:limit]
    out.mkdir(parents=True, exist_ok=True)
    (out / "gallery").mkdir(exist_ok=True)
    if trials:
        cal = (
            Calibration.load(calibration)
            if calibration
            else calibrate_rig_for(trials[0].staged_scene())
        )
        cal.save(out / "calibration.json")
    rows = []
    t_start = time.perf_counter()
    results = (out / "results.jsonl").open("w")
    rig: SimRig | None = None
    try:
        for k, trial in enumerate(trials):
            scene = trial.staged_scene()
            if rig is None:
                rig = SimRig(scene, sensor_seed=trial.sensor_seed)
            else:
                rig.replace_scene(scene, sensor_seed=trial.sensor_seed)
            frame, det = detect_on_rig(rig, cal, params)
            dets = detections_dict(det, scene.name, T_table_w=rig.world.rig.kinect.T_table_view)
            truth = truth_dict(rig.truth)
            score = score_scene(dets, truth)
            row = {
                "study": study,
                "trial": trial.key,
                "scene": scene.name,
                "scene_seed": scene.seed,
                "repeat": trial.repeat,
                "occlusion": trial.occlusion,
                "objects": [o.name for o in scene.objects],
                "n_objects": len(scene.objects),
                "n_detections": len(det.objects),
                "detected": score.detected,
                "false_positives": len(score.false_positives),
                "success": score.success,
                "scores": score.to_dict()["objects"],
                "timing_ms": det.timing_ms,
            }
            rows.append(row)
            results.write(json.dumps(row) + "\n")
            results.flush()
            if not score.success and sum(not r["success"] for r in rows) <= GALLERY_MAX:
                _gallery(out / "gallery", trial, frame, det)
            rate = np.mean([r["detected"] / max(r["n_objects"], 1) for r in rows])
            print(
                f"\r[{k + 1}/{len(trials)}] {trial.key:<28} objects detected {100 * rate:5.1f} %",
                end="",
                flush=True,
            )
        print()
    finally:
        results.close()
        if rig is not None:
            rig.close()
    elapsed = time.perf_counter() - t_start
    summary = summarise(study, rows, elapsed)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    md = summary_markdown(summary)
    (out / "summary.md").write_text(md)
    return md


def _gallery(folder: Path, trial: Trial, frame: object, det: object) -> None:
    name = trial.key.replace("/", "_")
    pic = overlay(det, frame.rgb, frame.intrinsics)
    H, W = pic.shape[:2]
    thr = cv2.resize(
        det.saliency_thresholded.astype(np.uint8) * 255, (W, H), interpolation=cv2.INTER_NEAREST
    )
    both = np.concatenate([pic, np.repeat(thr[:, :, None], 3, axis=2)], axis=1)
    cv2.imwrite(str(folder / f"{name}.png"), cv2.cvtColor(both, cv2.COLOR_RGB2BGR))


def summarise(study: str, rows: list[dict], elapsed_s: float) -> dict:
    def block(sel: list[dict]) -> dict:
        tested = sum(r["n_objects"] for r in sel)
        ok = sum(r["detected"] for r in sel)
        return {
            "trials": len(sel),
            "objects_tested": tested,
            "objects_detected": ok,
            "rate": ok / tested if tested else None,
            "false_positives": sum(r["false_positives"] for r in sel),
            "scenes_fully_right": sum(r["success"] for r in sel),
        }

    s = {"study": study, "all": block(rows), "elapsed_s": round(elapsed_s, 1)}
    s["trials_per_s"] = round(len(rows) / elapsed_s, 3) if elapsed_s > 0 else None
    if study == "multi":
        s["no_occlusion"] = block([r for r in rows if r["occlusion"] is False])
        s["with_occlusion"] = block([r for r in rows if r["occlusion"] is True])
    if study == "single":
        per = {}
        for r in rows:
            per.setdefault(r["objects"][0], []).append(r)
        s["by_object"] = {k: block(v) for k, v in per.items()}
    reasons: dict[str, int] = {}
    for r in rows:
        for o in r["scores"]:
            if not o["detected"]:
                key = (o["reason"] or "?").split(" by ")[0]
                reasons[key] = reasons.get(key, 0) + 1
    s["failure_reasons"] = reasons
    timings = [r["timing_ms"]["total"] for r in rows]
    s["detection_ms_median"] = round(float(np.median(timings)), 2) if timings else None
    return s


def summary_markdown(s: dict) -> str:
    def pct(b: dict) -> str:
        return "-" if b["rate"] is None else f"{100 * b['rate']:.1f} %"

    lines = [f"# Detection study: {s['study']}", ""]
    if s["study"] == "multi":
        lines += [
            "| | objects tested | successful | success rate | seed (Table I) |",
            "|---|---|---|---|---|",
        ]
        seed = {"no_occlusion": "90.5 %", "with_occlusion": "82.4 %", "all": "86.5 %"}
        for key, label in [
            ("no_occlusion", "No occlusion"),
            ("with_occlusion", "With occlusion"),
            ("all", "All cases"),
        ]:
            b = s[key]
            n, ok = b["objects_tested"], b["objects_detected"]
            lines.append(f"| {label} | {n} | {ok} | {pct(b)} | {seed[key]} |")
    else:
        b = s["all"]
        lines += [
            "| trials | objects detected | success rate | seed | false positives |",
            "|---|---|---|---|---|",
            f"| {b['trials']} | {b['objects_detected']} | {pct(b)} | 93.6 % "
            f"| {b['false_positives']} |",
            "",
            "| object | trials | detected | rate |",
            "|---|---|---|---|",
        ]
        for name, ob in s["by_object"].items():
            lines.append(f"| {name} | {ob['trials']} | {ob['objects_detected']} | {pct(ob)} |")
    lines += [
        "",
        f"Failure reasons: {s['failure_reasons'] or 'none'}.",
        f"Detection time per frame (median): {s['detection_ms_median']} ms. "
        f"Elapsed {s['elapsed_s']} s ({s['trials_per_s']} trials/s).",
        "",
    ]
    return "\n".join(lines)
