"""The rig's set-up steps, done with nothing on the table (seed Sec. 3.1, 4.2).

A person clears the table and holds the checkerboard for the system calibration; an
operator jogs the arm to a few poses over the projected board for the hand–eye
calibration. On the simulated rig both are done on an empty copy of the scene's rig
(:func:`empty_like`: the same device and lighting overrides, no objects).
"""

from __future__ import annotations

import json
from pathlib import Path

from camproj.calib.calibration import Calibration
from camproj.calib.procedure import calibrate
from camproj.eval.calibration import calibration_errors
from camproj.servo.handeye import HandEye, calibrate_hand_eye
from camproj.sim.rig import SimRig
from camproj.sim.scene import Scene
from camproj.sim.targets import SimBoardPresenter, hand_eye_candidate_poses


def empty_like(scene: Scene) -> Scene:
    """The same rig (device and lighting overrides) with nothing on the table."""
    return Scene(name=f"{scene.name}-empty", seed=scene.seed, objects=(), rig=dict(scene.rig))


def calibrate_sim(rig: SimRig, *, views: int = 12, seed: int = 0) -> Calibration:
    """The system calibration of a simulated rig, the board held by a simulated person
    (:class:`camproj.sim.targets.SimBoardPresenter`, poses drawn from ``seed``)."""
    presenter = SimBoardPresenter(rig, seed=seed)
    try:
        return calibrate(rig, presenter, views=views, seed=seed)
    finally:
        presenter.close()


def calibrate_rig_for(scene: Scene, sensors: str | None = None) -> Calibration:
    """Calibrate the scene's rig on an empty table (sensor mode ``sensors``, None: the
    scene's)."""
    with SimRig(empty_like(scene), sensors=sensors) as rig:
        return calibrate_sim(rig, seed=scene.seed)


def hand_eye_for(
    scene: Scene, cal: Calibration, views: int = 16, sensors: str | None = None
) -> HandEye:
    """The hand–eye calibration of the scene's rig on an empty table (on the arm as
    ``sensors`` models it: in realistic mode with its encoder noise and model error)."""
    with SimRig(empty_like(scene), sensors=sensors) as rig:
        return calibrate_hand_eye(rig, cal, hand_eye_candidate_poses(rig, 80), views=views)


def calibrate_command(
    scene: Scene,
    out: Path,
    *,
    views: int = 12,
    seed: int = 0,
    keep_objects: bool = False,
    sensors: str | None = None,
) -> dict:
    """``camproj calibrate``: calibrate the scene's rig (on an empty table unless
    ``keep_objects``), write ``calibration.json`` and ``calibration_errors.json`` (against
    the simulator's truth, :mod:`camproj.eval.calibration`); returns the errors."""
    with SimRig(scene if keep_objects else empty_like(scene), sensors=sensors) as rig:
        cal = calibrate_sim(rig, views=views, seed=seed)
        errors = {**calibration_errors(cal, rig.truth), "sensors": rig.sensors}
    out.mkdir(parents=True, exist_ok=True)
    cal.save(out / "calibration.json")
    (out / "calibration_errors.json").write_text(json.dumps(errors, indent=2) + "\n")
    return errors
