"""The named studies of ``camproj trials`` and what they share: one calibration per folder.

A study plugs in here with a builder ``(calibration, options) -> Study`` and the scene
its rig is calibrated on (:data:`STUDIES`); the runner, the store and the report need no
change (the grasp study, with ``--controllers``, comes in this way).

The calibration is made once per study folder (the seed's setup step, Sec. 3.1, on the
empty table of the study's first scene) and kept in ``DIR/calibration.json``, so a resumed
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
from camproj.trials.detection_study import detection_study
from camproj.trials.grasp_study import CONTROLLERS, grasp_study
from camproj.trials.pattern_study import pattern_study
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
    starts: int = 3  # grasp


STUDIES: dict[str, Callable[[object, Options], Study]] = {
    "single": lambda cal, o: detection_study(
        "single", cal, repeats=o.repeats, objects=o.objects, seed=o.seed
    ),
    "multi": lambda cal, o: detection_study(
        "multi", cal, repeats=o.repeats, objects=o.objects, seed=o.seed
    ),
    "patterns": lambda cal, o: pattern_study(cal, seed=o.seed),
    "grasp": lambda cal, o: grasp_study(
        cal, scenes=o.scenes, starts=o.starts, controllers=o.controllers, seed=o.seed
    ),
}


def study_calibration(out: Path, first_scene: object, given: str | None = None) -> object:
    """The folder's calibration: kept, given (``--calibration``) or made now."""
    from camproj.app.setup import calibrate_rig_for
    from camproj.calib.calibration import Calibration

    kept = Path(out) / "calibration.json"
    cal = Calibration.load(given) if given else None
    if kept.is_file():
        old = Calibration.load(kept)
        if cal is not None and json.dumps(cal.to_dict()) != json.dumps(old.to_dict()):
            raise InputError("--calibration", f"differs from the one this folder used ({kept})")
        return old
    cal = cal or calibrate_rig_for(first_scene)
    Path(out).mkdir(parents=True, exist_ok=True)
    cal.save(kept)
    # the file's copy, which a resume will read: the first run and the resume must agree
    return Calibration.load(kept)


def plan_study(name: str, options: Options) -> Study:
    """The study's trials, checked, without a calibration yet (planning is cheap)."""
    if name not in STUDIES:
        raise InputError("study", f"unknown study {name!r} (known: {', '.join(STUDIES)})")
    if options.objects and name not in ("single", "multi"):
        raise InputError("--objects", f"only the detection studies take it, not {name}")
    bad = [c for c in options.controllers if c not in CONTROLLERS]
    if bad or not options.controllers:
        raise InputError("--controllers", f"unknown {bad} (known: {', '.join(CONTROLLERS)})")
    for flag, v in (("--scenes", options.scenes), ("--starts", options.starts)):
        if v < 1:
            raise InputError(flag, f"must be 1 or more, got {v}")
    if options.limit is not None and options.limit < 0:
        raise InputError("--limit", f"must be 0 or more, got {options.limit}")
    probe = STUDIES[name](_NoCalibration(), options)
    if not probe.specs:
        raise InputError("study", f"{name}: no trials to run")
    return probe


def build_study(name: str, out: Path, options: Options, calibration: str | None = None) -> Study:
    """The study ``name`` over the folder's calibration, cut to ``options.limit`` trials."""
    probe = plan_study(name, options)
    cal = study_calibration(out, parse_scene(probe.specs[0].spec["scene"]), calibration)
    study = STUDIES[name](cal, options)
    study.specs = study.specs[: options.limit]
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
