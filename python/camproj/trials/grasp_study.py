"""``camproj trials grasp``: the grasping experiment of the seed's Sec. 5.3 as a study.

Scenes from the generator (multi-object, objects kept apart: ``--scenes`` of them, seeds
``seed`` to ``seed + scenes - 1``); in each, the object the user would pick for a grasp:
the lowest-numbered detection the gripper can hold (narrower across the fingers than
``GRASPABLE_M``, from the detection, not the truth). Each scene is tried from
``--starts`` start poses (``approach_start``: 1 … starts, perturbations of the goal
backed off) with each controller. One trial is a deterministic function of (scene
seed, start, controller): a fresh rig, the same calibrations (made once per study).

Writes ``results.jsonl`` (one row per trial, appended as each finishes), ``summary.md``
(per controller: success, convergence, final errors median / 90th percentile, steps,
failure reasons) and ``calibration.json``.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

GRASPABLE_M = 0.07  # across the fingers; the gripper opens 0.08 m
CONTROLLERS = ("sipvs", "ibvs", "pbvs")


@dataclass(frozen=True)
class GraspTrial:
    scene_seed: int
    start: int
    controller: str

    @property
    def key(self) -> str:
        return f"grasp-s{self.scene_seed}-p{self.start}-{self.controller}"

    def scene(self) -> object:
        from camproj.sim.generator import generate_scene

        return generate_scene(self.scene_seed, kind="multi", occlusion=False)


def grasp_trials(scenes: int, starts: int, controllers: tuple, seed: int = 0) -> list[GraspTrial]:
    return [GraspTrial(seed + s, p, c) for s in range(scenes) for p in range(1, starts + 1)
            for c in controllers]  # fmt: skip


def pick_target(objects: list) -> int | None:
    """The lowest-numbered detected object narrow enough for the gripper, or None."""
    for o in sorted(objects, key=lambda o: o.number):
        if float(o.extent_m[1]) <= GRASPABLE_M:
            return int(o.number)
    return None


def run_grasp_trial(trial: GraspTrial, cal: object, he: object) -> dict:
    """One trial: a row of inputs, outcome and timings (the errors from the truth)."""
    from camproj.feedback.session import feedback_round
    from camproj.feedback.tracking import NumberKeeper
    from camproj.servo.session import GraspOptions, grasp_selected
    from camproj.sim.rig import SimRig

    t0 = time.perf_counter()
    scene = trial.scene()
    row = {"key": trial.key, "study": "grasp", "scene_seed": trial.scene_seed,
           "start": trial.start, "controller": trial.controller, "scene": scene.name}  # fmt: skip
    with SimRig(scene) as rig:
        shown = feedback_round(rig, cal, NumberKeeper())
        target = pick_target(shown.detection.objects)
        row["detected"] = len(shown.detection.objects)
        if target is None:
            row.update(success=False, failure="no graspable object detected", selected=None)
        else:
            res = grasp_selected(rig, cal, he, shown, target,
                                 GraspOptions(trial.controller, trial.start, record=False), None)  # fmt: skip
            row.update(res)
    row["wall_s"] = round(time.perf_counter() - t0, 2)
    return row


def _pct(values: list[float], q: float) -> float | None:
    return None if not values else float(np.percentile(values, q))


def summarise(rows: list[dict]) -> str:
    """The per-controller table of ``summary.md``."""
    lines = [
        "| controller | trials | success | converged | grasped | delivered | image px (median / p90) "
        "| translation mm (median / p90) | rotation deg (median / p90) | steps (median) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    reasons = {}
    for c in CONTROLLERS:
        rs = [r for r in rows if r["controller"] == c]
        if not rs:
            continue
        n = len(rs)

        def rate(k: str, rs: list = rs, n: int = n) -> str:
            m = sum(bool(r.get(k)) for r in rs)
            return f"{m}/{n} ({100 * m / n:.0f} %)"

        ran = [r for r in rs if r.get("final_image_error_px") is not None]
        img = [r["final_image_error_px"] for r in ran]
        tr = [1e3 * r["final_translation_error_m"] for r in ran]
        rot = [r["final_rotation_error_deg"] for r in ran]
        steps = [r["steps"] for r in ran]

        def mp(v: list) -> str:
            return "–" if not v else f"{_pct(v, 50):.2f} / {_pct(v, 90):.2f}"

        lines.append(
            f"| {c} | {n} | {rate('success')} | {rate('converged')} | {rate('grasped')} "
            f"| {rate('delivered')} | {mp(img)} | {mp(tr)} | {mp(rot)} "
            f"| {'–' if not steps else int(np.median(steps))} |"
        )
        reasons[c] = Counter(
            (r["failure"] or "").split(":")[0] for r in rs if r.get("failure")
        ).most_common()
    lines.append("")
    lines.append("Failure reasons: " + "; ".join(
        f"{c}: " + (", ".join(f"{k} ×{v}" for k, v in rs) or "none") for c, rs in reasons.items()
    ))  # fmt: skip
    return "\n".join(lines) + "\n"


def run_grasp_study(out: Path, scenes: int = 10, starts: int = 3,
                    controllers: tuple = CONTROLLERS, seed: int = 0, limit: int | None = None,
                    calibration: str | None = None) -> str:  # fmt: skip
    """Run the study sequentially, appending to ``results.jsonl``; trials whose key is
    already there are skipped (a rerun finishes what is left)."""
    from camproj.calib.calibration import Calibration
    from camproj.perception.pipeline import calibrate_rig_for
    from camproj.servo.session import hand_eye_for

    out.mkdir(parents=True, exist_ok=True)
    trials = grasp_trials(scenes, starts, tuple(controllers), seed)[:limit]
    first = trials[0].scene()
    cal = Calibration.load(calibration) if calibration else calibrate_rig_for(first)
    cal.save(out / "calibration.json")
    he = hand_eye_for(first, cal)
    path = out / "results.jsonl"
    rows = [json.loads(x) for x in path.read_text().splitlines()] if path.exists() else []
    done = {r["key"] for r in rows}
    t0 = time.perf_counter()
    for k, trial in enumerate(trials):
        if trial.key in done:
            continue
        row = run_grasp_trial(trial, cal, he)
        rows.append(row)
        with open(path, "a") as f:
            f.write(json.dumps(row) + "\n")
        ok = sum(bool(r.get("success")) for r in rows)
        print(f"[{k + 1}/{len(trials)}] {trial.key}: "
              f"{'ok' if row.get('success') else row.get('failure') or 'not converged'} "
              f"(running success {ok}/{len(rows)}, {time.perf_counter() - t0:.0f} s)", flush=True)  # fmt: skip
    summary = f"# Grasp study\n\n{len(rows)} trials.\n\n" + summarise(rows)
    (out / "summary.md").write_text(summary)
    return summary
