"""``camproj trials STUDY --rerun FILE.rrd [--rerun-trial N]``: one trial of a study,
run in this process with a 3-D recording (:mod:`camproj.app.recording`).

The trial is the study's own (the same plan, calibration, scene and start as the N-th
trial of ``camproj trials STUDY`` with the same options), so a row of ``trials.db`` can
be looked at in 3-D; its outcome is returned and not written to the study's store.
"""

from __future__ import annotations

import inspect
from pathlib import Path

from camproj.errors import InputError
from camproj.trials.runner import _drop_state, _state_for
from camproj.trials.store import StudyLock
from camproj.trials.studies import Options, build_study, plan_study


def record_trial(name: str, out: Path, options: Options, calibration: str | None,
                 index: int, path: str) -> dict:  # fmt: skip
    """Run trial ``index`` of study ``name`` (folder ``out``, for its calibration) and
    record it into ``path``; returns ``{"key", "index", **outcome}``."""
    from camproj.app.recording import Recording, check_path

    check_path(path)
    plan = plan_study(name, options)  # bad input fails here, before anything is written
    n = len(plan.specs[: options.limit])
    if not 0 <= index < n:
        raise InputError("--rerun-trial", f"the plan has trials 0-{n - 1}, "
                         f"got {index}")  # fmt: skip
    if "rec" not in inspect.signature(plan.trial).parameters:
        raise InputError("--rerun", f"records a trial of the single, multi or grasp study, "
                         f"not {name}")  # fmt: skip
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with StudyLock(out):
        study = build_study(name, out, options, calibration)
        spec = study.specs[index]
        with Recording(path, f"trial_{name}") as rec:
            try:
                outcome = study.trial(_state_for(study.context), spec, rec=rec)
            finally:
                _drop_state()
    return {"key": spec.key, "index": index, **outcome}
