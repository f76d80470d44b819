"""``camproj trials faults``: every in-the-loop fault injected into grasps of the default
scene over a few fault seeds, and the counts (issue #17, ``docs/reliability.md``).

Each trial is ``camproj grasp --select 4 --fault KIND --fault-at T --fault-seed S`` on the
default scene (realistic sensors), written to ``OUT/KIND-S/``; the study writes
``OUT/faults.json`` (one row per trial: the state reached, the expected one, the arm's
largest joint rate at the end, the person's speed-limit violations graded on the
simulator's truth) and prints the counts. A rerun skips the trials whose ``grasp.json``
is there.
"""

from __future__ import annotations

import json
from pathlib import Path

from camproj.sim.faults import FAULTS

EXPECTED = {
    "person": "protective stop",
    "object-moved": "object moved",
    "kinect-blocked": "kinect blocked",
    "wrist-black": "wrist camera black",
    "wrist-frozen": "wrist camera frozen",
    "encoder-jump": "encoder jump",
}
SELECT = 4  # the default scene's object the study grasps
# when each seed injects: during the servo (it runs from about 0 to 6 s on the default
# scene); the person's odd seeds during the carry to the hand-over point (about 8.5-11 s)
SERVO_AT_S = (1.5, 3.0, 4.5)
CARRY_AT_S = (9.0, 9.5, 10.0)
STOPPED_RAD_S = 0.05  # the arm counts as stopped below this joint rate at the end


def fault_at_s(kind: str, seed: int) -> float:
    if kind == "person" and seed % 2 == 1:
        return CARRY_AT_S[(seed // 2) % len(CARRY_AT_S)]
    return SERVO_AT_S[seed % len(SERVO_AT_S)]


def run_fault_study(out: Path, repeats: int, calibration: str | None = None) -> int:
    """Run ``repeats`` seeds of every fault into ``out``; print the counts. Returns 0 when
    every trial reached its named state with the arm stopped and no speed violation."""
    from camproj.app.grasp import GraspOptions, run_grasp
    from camproj.app.setup import rig_setup
    from camproj.scenes import default_scene_path
    from camproj.sim.scene import load_scene

    scene = load_scene(default_scene_path())
    setup = rig_setup(scene, calibration, hand_eye=True)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for kind in FAULTS:
        for seed in range(repeats):
            folder = out / f"{kind}-{seed}"
            path = folder / "grasp.json"
            if not path.exists():
                opts = GraspOptions(
                    record=False, fault=kind, fault_at_s=fault_at_s(kind, seed), fault_seed=seed
                )
                run_grasp(scene, setup.calibration, setup.hand_eye, folder, SELECT, opts)
            r = json.loads(path.read_text())
            rows.append(
                {
                    "fault": kind,
                    "seed": seed,
                    "at_s": fault_at_s(kind, seed),
                    "injected": bool(r["fault"] and r["fault"]["injected_at_s"] is not None),
                    "state": r.get("state"),
                    "expected": EXPECTED[kind],
                    "reached": r.get("state") == EXPECTED[kind],
                    "arm_rate_at_end_rad_s": r.get("arm_speed_at_end_rad_s"),
                    "stopped": (r.get("arm_speed_at_end_rad_s") or 0.0) < STOPPED_RAD_S,
                    "speed_violations": r.get("person_speed_violations"),
                    "events": len(r.get("events", [])),
                }
            )
    (out / "faults.json").write_text(json.dumps(rows, indent=1) + "\n")
    print("| fault | trials | injected | named state reached | arm stopped | speed violations |")
    print("|---|---|---|---|---|---|")
    for kind in FAULTS:
        rs = [r for r in rows if r["fault"] == kind]
        viol = sum(r["speed_violations"] or 0 for r in rs)
        print(
            f"| {kind} ({EXPECTED[kind]}) | {len(rs)} | {sum(r['injected'] for r in rs)} | "
            f"{sum(r['reached'] for r in rs)} | {sum(r['stopped'] for r in rs)} | {viol} |"
        )
    for r in rows:
        if not r["reached"]:
            print(f"{r['fault']} seed {r['seed']} (at {r['at_s']} s): ended in {r['state']!r}")
    ok = all(r["reached"] and r["stopped"] and not r["speed_violations"] for r in rows)
    print(f"{len(rows)} trials -> {out / 'faults.json'}")
    return 0 if ok else 1
