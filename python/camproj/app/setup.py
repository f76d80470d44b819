"""The rig's set-up steps, done once with nothing on the table (seed Sec. 3.1, 4.2), and
the per-rig cache every later command reads them from.

A person clears the table and holds the checkerboard for the system calibration; an
operator jogs the arm to a few poses over the projected board for the hand–eye
calibration. On the simulated rig both are done on an empty copy of the scene's rig
(:func:`empty_like`: the same device and lighting overrides, no objects), so a scene's
objects never hide the board.

The results are kept in a folder per rig (:func:`rig_folder`):
``$CAMPROJ_CACHE/<key>/`` (default ``~/.cache/camproj/<key>/``), ``key`` a hash of the
rig's resolved configuration (:func:`rig_key`), holding ``calibration.json`` and
``hand_eye_<c>.json`` (``c``: a hash of the calibration it was made with). ``camproj
calibrate`` fills it; ``detect``, ``select``, ``grasp``, ``demo`` and the studies read
it (:func:`rig_setup`), calibrating first when it is empty.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from camproj.calib.calibration import Calibration
from camproj.calib.procedure import calibrate
from camproj.errors import InputError
from camproj.eval.calibration import calibration_errors, hand_eye_errors
from camproj.servo.handeye import HandEye, calibrate_hand_eye
from camproj.sim.rig import SimRig
from camproj.sim.scene import Scene
from camproj.sim.targets import SimBoardPresenter, hand_eye_candidate_poses

CACHE_ENV = "CAMPROJ_CACHE"
SETUP_VERSION = 1  # bump when the set-up procedure changes what it stores
CAL_VIEWS, CAL_SEED, HAND_EYE_VIEWS = 12, 0, 16


def empty_like(scene: Scene) -> Scene:
    """The same rig (device and lighting overrides) with nothing on the table."""
    return Scene(name=f"{scene.name}-empty", seed=scene.seed, objects=(), rig=dict(scene.rig))


def calibrate_sim(rig: SimRig, *, views: int = CAL_VIEWS, seed: int = CAL_SEED) -> Calibration:
    """The system calibration of a simulated rig, the board held by a simulated person
    (:class:`camproj.sim.targets.SimBoardPresenter`, poses drawn from ``seed``)."""
    presenter = SimBoardPresenter(rig, seed=seed)
    try:
        return calibrate(rig, presenter, views=views, seed=seed)
    finally:
        presenter.close()


def calibrate_rig_for(
    scene: Scene, *, views: int = CAL_VIEWS, seed: int = CAL_SEED, sensors: str | None = None
) -> Calibration:
    """Calibrate the scene's rig on an empty table (no cache: :func:`rig_setup` keeps one),
    in sensor mode ``sensors`` (None: the scene's)."""
    with SimRig(empty_like(scene), sensors=sensors) as rig:
        return calibrate_sim(rig, views=views, seed=seed)


def hand_eye_for(
    scene: Scene, cal: Calibration, views: int = HAND_EYE_VIEWS, sensors: str | None = None
) -> HandEye:
    """The hand–eye calibration of the scene's rig on an empty table (no cache; on the arm
    as ``sensors`` models it: in realistic mode with its encoder noise and model error)."""
    with SimRig(empty_like(scene), sensors=sensors) as rig:
        return calibrate_hand_eye(rig, cal, hand_eye_candidate_poses(rig, 80), views=views)


def cache_root() -> Path:
    """``$CAMPROJ_CACHE``, or ``~/.cache/camproj``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "camproj"


def rig_key(scene: Scene, sensors: str | None = None) -> str:
    """A hash of the scene's resolved rig configuration (devices, their poses, lighting,
    arm mounting, the sensor mode ``sensors`` overrides; not the objects): rigs that
    calibrate alike share a key."""
    text = f"setup v{SETUP_VERSION}: {scene.rig_config().with_sensors(sensors)!r}"
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def rig_folder(scene: Scene, sensors: str | None = None) -> Path:
    """The cache folder of the scene's rig (in sensor mode ``sensors``)."""
    return cache_root() / rig_key(scene, sensors)


def _cal_key(cal: Calibration) -> str:
    return hashlib.sha1(json.dumps(cal.to_dict(), sort_keys=True).encode()).hexdigest()[:12]


def _write_atomic(path: Path, text: str) -> None:
    """Write by rename, so a reader (another worker) never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


@dataclass
class RigSetup:
    """A rig's set-up: the system calibration, the hand–eye calibration (None if not
    asked for) and the folder they were read from or written to."""

    calibration: Calibration
    hand_eye: HandEye | None
    folder: Path


def _calibration_in(folder: Path, scene: Scene, sensors: str | None = None) -> Calibration:
    path = folder / "calibration.json"
    if path.is_file():
        return Calibration.load(path)
    cal = calibrate_rig_for(scene, sensors=sensors)
    _write_atomic(path, json.dumps(cal.to_dict(), indent=1) + "\n")
    return Calibration.load(path)  # the file's copy: a later read gives the same numbers


def hand_eye_cached(
    scene: Scene, cal: Calibration, folder: Path | None = None, sensors: str | None = None
) -> HandEye:
    """The hand–eye calibration made with ``cal`` on the scene's rig: read from the rig's
    folder (or ``folder``), or made now on an empty table and kept there."""
    path = (folder or rig_folder(scene, sensors)) / f"hand_eye_{_cal_key(cal)}.json"
    if path.is_file():
        return HandEye.from_dict(json.loads(path.read_text()))
    he = hand_eye_for(scene, cal, sensors=sensors)
    _write_atomic(path, json.dumps(he.to_dict(), indent=1) + "\n")
    return HandEye.from_dict(json.loads(path.read_text()))


def rig_setup(
    scene: Scene, path: str | Path | None = None, *, hand_eye: bool = True,
    sensors: str | None = None,
) -> RigSetup:  # fmt: skip
    """The scene's rig set-up, calibrating on the empty table first if there is none.

    ``path``: None (the rig's cache folder, :func:`rig_folder`), a folder holding
    ``calibration.json`` (filled if empty), or a ``calibration.json`` file (its hand–eye
    calibration then kept in the rig's cache folder).
    """
    if path is None:
        folder = rig_folder(scene, sensors)
        cal = _calibration_in(folder, scene, sensors)
    else:
        p = Path(path)
        if p.is_file():
            cal, folder = Calibration.load(p), rig_folder(scene, sensors)
        elif p.suffix == ".json":
            raise InputError("--calibration", f"no such file: {p}")
        else:
            folder = p
            cal = _calibration_in(folder, scene, sensors)
    he = hand_eye_cached(scene, cal, folder, sensors) if hand_eye else None
    return RigSetup(cal, he, folder)


def calibrate_command(
    scene: Scene, out: Path | None = None, *, views: int = CAL_VIEWS, seed: int = CAL_SEED,
    keep_objects: bool = False, sensors: str | None = None,
) -> tuple[Path, dict]:  # fmt: skip
    """``camproj calibrate``: calibrate the scene's rig on an empty table (system and
    hand–eye) and store both in ``out`` or, without it, in the rig's cache folder, where
    every later command finds them; with ``keep_objects`` (a study of what objects do
    to the calibration) the objects stay and only ``out`` gets the result. Also writes
    ``calibration_errors.json`` (against the simulator's truth,
    :mod:`camproj.eval.calibration`), which says the sensor mode. Returns (folder,
    errors)."""
    if keep_objects and out is None:
        raise InputError(
            "--out", "required with --keep-objects (the cache holds empty-table calibrations)"
        )
    folder = Path(out) if out is not None else rig_folder(scene, sensors)
    with SimRig(scene if keep_objects else empty_like(scene), sensors=sensors) as rig:
        cal = calibrate_sim(rig, views=views, seed=seed)
        errors = {**calibration_errors(cal, rig.truth), "sensors": rig.sensors}
    _write_atomic(folder / "calibration.json", json.dumps(cal.to_dict(), indent=1) + "\n")
    cal = Calibration.load(folder / "calibration.json")
    if not keep_objects:
        he = hand_eye_cached(scene, cal, folder, sensors)
        with SimRig(empty_like(scene), sensors=sensors) as rig:
            he_err = hand_eye_errors(he, rig.truth)
        errors = {**errors, **{f"hand_eye_{k}": v for k, v in he_err.items()},
                  "hand_eye_rms_px": he.rms_px}  # fmt: skip
    _write_atomic(folder / "calibration_errors.json", json.dumps(errors, indent=2) + "\n")
    return folder, errors
