"""The named studies of ``camproj trials`` and what they share: one calibration per folder.

A study plugs in here with a builder ``(calibration, options) -> Study`` and the scene
its rig is calibrated on (:data:`STUDIES`); the runner, the store and the report need no
change (the grasp study, with ``--controllers``, comes in this way).

The calibration is the rig's (the seed's setup step, Sec. 3.1, made once per rig on the
empty table and kept in the rig's cache, :func:`camproj.app.setup.rig_setup`), copied
into ``DIR/calibration.json`` at a study's start, so a resumed
study scores against the very calibration its first trials used; ``--calibration FILE``
gives one instead (refused when the folder already holds a different one).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from camproj.errors import InputError
from camproj.sim.scene import parse_scene
from camproj.trials.ablation_study import ablation_study
from camproj.trials.detection_study import detection_study
from camproj.trials.grasp_study import CONTROLLERS, START_MODES, grasp_study
from camproj.trials.pattern_study import pattern_study
from camproj.trials.residual_study import NOISE_LEVELS, residual_study
from camproj.trials.runner import RunStats, Study, run
from camproj.trials.store import StudyLock


@dataclass
class Options:
    repeats: int = 3
    objects: list[str] | None = None
    seed: int = 0
    limit: int | None = None
    controllers: tuple = CONTROLLERS  # grasp
    scenes: int = 10  # grasp
    starts: tuple = ("ready",)  # grasp: start modes
    hard_starts: int = 3  # grasp: hard starts per scene (start mode random)
    clutter: bool = False  # grasp: scenes with an occluding pair
    sensors: str = "realistic"  # the rig's sensor mode (camproj.sim.sensors)
    families: list[str] | None = None  # ablation: scene families (camproj.sim.families)
    thresholds: list[float] | None = None  # ablation-tune: saliency thresholds compared
    saliency_threshold: float | None = None  # ablation: the detector's threshold
    gate: dict | None = None  # ablation: DetectionParams' saliency_gate overrides
    fractions: list[float] | None = None  # ablation-tune: region-gate fractions compared
    noise_levels: tuple = NOISE_LEVELS  # residual: colour noise x the default
    ideal_components: tuple = ()  # residual: models made ideal one at a time (issue 13)


STUDIES: dict[str, Callable[[object, Options], Study]] = {
    "single": lambda cal, o: detection_study(
        "single", cal, repeats=o.repeats, objects=o.objects, seed=o.seed
    ),
    "multi": lambda cal, o: detection_study(
        "multi", cal, repeats=o.repeats, objects=o.objects, seed=o.seed
    ),
    "patterns": lambda cal, o: pattern_study(cal, seed=o.seed),
    "grasp": lambda cal, o: grasp_study(
        cal,
        scenes=o.scenes,
        starts=o.starts,
        controllers=o.controllers,
        seed=o.seed,
        hard_starts=o.hard_starts,
        clutter=o.clutter,
        objects=o.objects,
    ),
    "ablation": lambda cal, o: ablation_study(
        cal,
        families=o.families,
        scenes=o.scenes,
        threshold=o.saliency_threshold,
        seed=o.seed,
        gate=o.gate,
    ),
    "ablation-tune": lambda cal, o: ablation_study(
        cal,
        families=o.families,
        scenes=o.scenes,
        thresholds=o.thresholds or [0.15],
        seed=o.seed,
        fractions=o.fractions,
    ),
    "residual": lambda cal, o: residual_study(
        cal,
        scenes=o.scenes,
        levels=o.noise_levels,
        controllers=o.controllers,
        seed=o.seed,
        starts=o.starts,
        hard_starts=o.hard_starts,
        sensors=o.sensors,
        components=o.ideal_components,
    ),
}


def study_calibration(
    out: Path, first_scene: object, given: str | None = None, sensors: str | None = None
) -> object:
    """The folder's calibration: kept, given (``--calibration``) or the rig's set-up
    (its cache, made on the empty table in sensor mode ``sensors`` if there is none)."""
    from camproj.app.setup import rig_setup
    from camproj.calib.calibration import Calibration

    kept = Path(out) / "calibration.json"
    cal = Calibration.load(given) if given else None
    if kept.is_file():
        old = Calibration.load(kept)
        if cal is not None and json.dumps(cal.to_dict()) != json.dumps(old.to_dict()):
            raise InputError("--calibration", f"differs from the one this folder used ({kept})")
        return old
    cal = cal or rig_setup(first_scene, hand_eye=False, sensors=sensors).calibration
    Path(out).mkdir(parents=True, exist_ok=True)
    cal.save(kept)
    # the file's copy, which a resume will read: the first run and the resume must agree
    return Calibration.load(kept)


def plan_study(name: str, options: Options) -> Study:
    """The study's trials, checked, without a calibration yet (planning is cheap)."""
    if name not in STUDIES:
        raise InputError("study", f"unknown study {name!r} (known: {', '.join(STUDIES)})")
    if options.objects and name not in ("single", "multi", "grasp"):
        raise InputError("--objects", f"only the detection and grasp studies take it, not {name}")
    bad = [c for c in options.controllers if c not in CONTROLLERS]
    if bad or not options.controllers:
        raise InputError("--controllers", f"unknown {bad} (known: {', '.join(CONTROLLERS)})")
    bad = [m for m in options.starts if m not in START_MODES]
    if bad or not options.starts:
        raise InputError("--starts", f"unknown {bad} (known: {', '.join(START_MODES)})")
    for flag, v in (("--scenes", options.scenes), ("--hard-starts", options.hard_starts)):
        if v < 1:
            raise InputError(flag, f"must be 1 or more, got {v}")
    if options.sensors not in ("realistic", "ideal"):
        raise InputError("--sensors", f"expected realistic or ideal, got {options.sensors!r}")
    if options.limit is not None and options.limit < 0:
        raise InputError("--limit", f"must be 0 or more, got {options.limit}")
    probe = STUDIES[name](_NoCalibration(), options)
    if not probe.specs:
        raise InputError("study", f"{name}: no trials to run")
    return probe


def build_study(name: str, out: Path, options: Options, calibration: str | None = None) -> Study:
    """The study ``name`` over the folder's calibration, cut to ``options.limit`` trials."""
    probe = plan_study(name, options)
    first = parse_scene(probe.specs[0].spec["scene"])
    cal = study_calibration(out, first, calibration, sensors=options.sensors)
    study = STUDIES[name](cal, options)
    study.specs = study.specs[: options.limit]
    # the sensor mode is part of the study's context (a resume must share it) and of
    # every trial's recorded inputs
    study.context = {**study.context, "sensors": options.sensors}
    for s in study.specs:
        s.spec["sensors"] = options.sensors
    return study


class _NoCalibration:
    def to_dict(self) -> dict:
        return {}


def run_named(
    name: str,
    out: Path,
    options: Options,
    *,
    calibration: str | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    command: str = "",
) -> RunStats:
    """Build and run a named study in ``out``, holding the folder's lock from the start
    (the calibration is part of what a second run must not race on)."""
    out = Path(out)
    plan_study(name, options)  # bad input fails here, before anything is written
    if calibration and not Path(calibration).is_file():
        raise InputError("--calibration", f"no such file: {calibration}")
    out.mkdir(parents=True, exist_ok=True)
    with StudyLock(out):
        study = build_study(name, out, options, calibration)
        return run(study, out, workers=workers, scheduler=scheduler, command=command, lock=False)
