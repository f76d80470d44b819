"""``camproj coersu``: seed 002's system on the simulated COERSU rig — train the
prototypes, classify a scene, pick a target (seed 002, Secs. 3.2-3.7).

The sessions open the rig (:class:`camproj.sim.coersu_rig.CoersuSimRig`), make the
rough measurement of the camera's pose (Sec. 3.3 step 1: the rig's surveyed pose
perturbed by a seeded ``--camera-error CM,DEG``), run the domain code of
:mod:`camproj.coersu` on the rig's protocols, and let :mod:`camproj.eval.coersu` grade
against the truth. Outputs are described with each function.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import cv2
import numpy as np

from camproj.app.recording import Recording
from camproj.coersu import geometry as geo
from camproj.coersu import orientation as ori
from camproj.coersu import recognition as rec
from camproj.coersu.pick import PickParams, analyse_scene, largest_object_features, pick
from camproj.coersu.segmentation import TUNED_PARAMS, segment_objects
from camproj.errors import InputError
from camproj.eval.coersu import PickGrader
from camproj.sim import coersu_objects as co
from camproj.sim.coersu_rig import CoersuSimRig, load_coersu_scene

DEFAULT_SCENE = Path(__file__).resolve().parents[1] / "scenes" / "coersu.json"


def parse_camera_error(text: str) -> tuple[float, float]:
    """``"CM,DEG"`` -> (metres, degrees); InputError naming ``--camera-error``."""
    try:
        cm, deg = (float(v) for v in str(text).split(","))
    except ValueError:
        raise InputError("--camera-error", f"expected CM,DEG, got {text!r}") from None
    if not (np.isfinite(cm) and np.isfinite(deg) and cm >= 0 and deg >= 0):
        raise InputError("--camera-error", f"expected two numbers >= 0, got {text!r}")
    return cm / 100.0, deg


def coarse_camera(
    rig: CoersuSimRig, error_m: float, error_deg: float, seed: int
) -> geo.CoarseCamera:
    """The system's rough camera model: the surveyed pose off by the seeded error."""
    T = geo.rough_pose(rig.kinect_pose_surveyed, error_m, error_deg, seed)
    return geo.CoarseCamera(rig.kinect.intrinsics.K, T, 0.0)


def train_prototypes(
    seg_params: dict,
    seed: int = 0,
    poses: int = 5,
    names: list | None = None,
    features: str = rec.DEFAULT_FEATURE_SET,
) -> rec.PrototypeStore:
    """The 5-NN prototypes (Sec. 3.2): each object alone on the table at ``poses``
    seeded poses, seen by the rig's own camera, its largest region's ``features`` (a
    :data:`camproj.coersu.recognition.FEATURE_SETS` key; ``"seed"`` for seed 002's
    seven); the feature weights fitted on them by leave-one-out."""
    cols = rec.feature_columns(features)
    rng = np.random.default_rng([seed, 31])
    samples = []
    with CoersuSimRig([], seed=seed) as rig:
        for name in names or co.COERSU_OBJECTS:
            for _ in range(poses):
                xy = (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.2, 0.2)))
                rig.set_objects([(name, xy, float(rng.uniform(-180, 180)))])
                f = largest_object_features(rig.kinect.capture().rgb, seg_params, cols)
                if f is not None:
                    samples.append((name, f))
    store = rec.train(samples, features=cols)
    store.weights = rec.fit_weights(store)
    return store


def _finite(v: int | float) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond the float range
        return False


def load_params(path: str | None) -> dict:
    if path is None:
        return dict(TUNED_PARAMS)
    """A segmentation params file: ``{"params": {...}}`` (as ``tune`` writes it) or the
    params object itself, every key of ``TUNED_PARAMS`` with a value of its type (an
    integer where the tuned value is one, else a finite number)."""
    src = str(path)
    try:
        d = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError("--params", f"cannot read: {exc.strerror or exc}", src) from None
    except UnicodeDecodeError as exc:
        raise InputError("--params", f"not UTF-8 text: {exc.reason}", src) from None
    except json.JSONDecodeError as exc:
        raise InputError("--params", f"not valid JSON: {exc.msg}, line {exc.lineno}", src) from None
    p = d.get("params", d) if isinstance(d, dict) else d
    if not isinstance(p, dict):
        raise InputError("params", f"expected an object, got {type(p).__name__}", src)
    for k, tuned in TUNED_PARAMS.items():
        if k not in p:
            raise InputError(f"params.{k}", "missing key", src)
        v = p[k]
        kind = int if isinstance(tuned, int) else (int, float)
        if isinstance(v, bool) or not isinstance(v, kind) or not _finite(v):
            want = "an integer" if kind is int else "a finite number"
            raise InputError(f"params.{k}", f"expected {want}, got {v!r}", src)
    return {k: p[k] for k in TUNED_PARAMS}


def load_store(
    path: str | None, seg_params: dict, features: str = rec.DEFAULT_FEATURE_SET
) -> rec.PrototypeStore:
    """The prototypes of ``train`` at ``path`` (InputError naming ``features`` when they
    hold another set than ``features``), or, without a path, trained now with it."""
    if path is None:
        return train_prototypes(seg_params, features=features)
    store = rec.PrototypeStore.load(path)
    rec.check_feature_set(store, features, str(path))
    return store


def classify_scene(
    scene_file: str | Path,
    out: Path,
    store: rec.PrototypeStore,
    seg_params: dict,
    camera_error: tuple = (0.03, 3.0),
    seed: int = 0,
    rerun: str | None = None,
) -> dict:
    """``classify.json`` (per object: label, 5 neighbours with distances, centroid,
    image angle and table yaw) and ``classify.png`` (Fig. 6: image, edges, segmentation,
    classification); ``rerun``: a recording of the view and the labelled centroids."""
    sc = load_coersu_scene(scene_file)
    out.mkdir(parents=True, exist_ok=True)
    with CoersuSimRig(sc["placements"], seed=sc["seed"]) as rig:
        cam = coarse_camera(rig, *camera_error, seed)
        frame = rig.kinect.capture()
        rgb = frame.rgb
    objs = analyse_scene(rgb, seg_params, store)
    for o in objs:
        cl = o.pop("centre_line_px")
        yaw = ori.table_yaw_deg(
            cam, np.array(o["centroid_px"]), o["theta_rad"], 0.02, centre_line_px=cl
        )
        o["image_angle_deg"] = float(np.degrees(o.pop("theta_rad")))
        o["table_yaw_deg"] = yaw
    res = {"scene": str(scene_file), "objects": objs}
    with Recording(rerun, "coersu_classify") as log:
        log.tick()
        log.kinect(frame)
        if objs:
            log.points2d("world/kinect/image/objects", [o["centroid_px"] for o in objs],
                         [o["label"] for o in objs])  # fmt: skip
    (out / "classify.json").write_text(json.dumps(res, indent=1) + "\n")
    labels, n, edges = segment_objects(rgb, seg_params)
    seg = (
        np.random.default_rng(0).integers(60, 255, (n + 1, 3)) * (np.arange(n + 1) > 0)[:, None]
    ).astype(np.uint8)[labels]
    cls = rgb.copy()
    for o in objs:
        c = tuple(int(v) for v in o["centroid_px"])
        cv2.drawMarker(cls, c, (255, 0, 0), cv2.MARKER_CROSS, 14, 2)
        cv2.putText(
            cls, o["label"], (c[0] + 6, c[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 0, 0), 1
        )
    e3 = np.repeat((edges > 0).astype(np.uint8)[..., None] * 255, 3, axis=2)
    strip = np.concatenate([np.concatenate([rgb, e3], 1), np.concatenate([seg, cls], 1)], 0)
    cv2.imwrite(str(out / "classify.png"), cv2.cvtColor(strip, cv2.COLOR_RGB2BGR))
    return res


def parse_target(text: str) -> str | int:
    t = str(text)
    if t.isdigit():
        return int(t)
    if t not in co.COERSU_OBJECTS:
        raise InputError("--target", f"expected an index or one of {', '.join(co.COERSU_OBJECTS)}")
    return t


def run_pick(
    scene_file: str | Path, target: str | int, out: Path, store: rec.PrototypeStore,
    seg_params: dict, camera_error=(0.03, 3.0), seed: int = 0, params: PickParams | None = None,  # noqa: ANN001
    remove_after_recognition: bool = False, pictures: bool = True, placements=None,  # noqa: ANN001
    disturb: str | None = None, disturb_m: float = 0.08, rerun: str | None = None,
) -> dict:  # fmt: skip
    """Pick ``target`` on the scene; writes ``pick.json``, ``rvs.csv`` and (with
    ``pictures``) ``strip.png`` (Fig. 11) and ``pick.gif``. ``remove_after_recognition``
    takes the target off the table once it is recognised (the verification's test);
    ``disturb`` "removed" does the same, "moved" slides it ``disturb_m`` away.
    ``rerun``: a recording of the pick's views and its servo rows (:func:`record_pick`)."""
    if remove_after_recognition:
        disturb = "removed"
    if disturb not in (None, "removed", "moved"):
        raise InputError("disturb", f"expected removed or moved, got {disturb!r}")
    if placements is None:
        sc = load_coersu_scene(scene_file)
        placements, scene_seed = sc["placements"], sc["seed"]
    else:
        scene_seed = seed
    out.mkdir(parents=True, exist_ok=True)
    with CoersuSimRig(placements, seed=scene_seed) as rig:
        cam = coarse_camera(rig, *camera_error, seed)
        grader = PickGrader(rig.truth)

        def on_event(name: str, R: object) -> None:
            if name == "recognised" and disturb:
                same = [o for o in rig.truth.objects() if o["name"] == R.label]
                if same and disturb == "removed":
                    rig.remove_object(same[0]["index"])
                elif same:
                    rig.move_object(same[0]["index"], disturb_m, seed)
            grader.on_event(name, R)

        R = pick(rig, cam, store, seg_params, target, params, on_event)
        grade = grader.grade(R)
    res = {
        "success": bool(R.success and grade["lifted"]),
        "pick_says_held": R.success,
        "label": R.label,
        **grade,
        "frames": R.frames,
        "alignments": R.alignments,
        "verification": R.verification,
        "peak_grip_force_n": R.peak_grip_force_n,
        "failure": R.failure if R.failure else (None if grade["lifted"] else "not_lifted"),
        "table_z_m": R.table_z_m,
        "coarse_xy_m": R.coarse_xy_m,
        "finger_yaw_deg": R.finger_yaw_deg,
        "disturb": disturb,
        "camera_error": {"m": camera_error[0], "deg": camera_error[1], "seed": seed},
    }
    (out / "pick.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    keys = sorted({k for r in R.rvs for k in r})
    with open(out / "rvs.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(R.rvs)
    if pictures and R.images:
        _write_pictures(out, R.images, R.target_px)
    if rerun:
        with Recording(rerun, "coersu_pick") as log:
            record_pick(log, R, res)
    return res


def record_pick(log: Recording, R: object, res: dict) -> None:
    """The pick's captured views (one moment each, the target marked), then its servo
    rows (``rvs.csv``'s numeric columns as time series) and the graded errors."""
    for cap, rgb in R.images:
        log.tick()
        log.image("camera/image", rgb)
        log.text("events", cap)
        if R.target_px is not None:
            log.points2d("camera/image/target", [R.target_px], [R.label or "target"])
    for row in R.rvs:
        log.tick()
        for k, v in row.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                log.scalar(f"rvs/{k}", v)
    log.tick()
    for k in ("xy_error_m", "yaw_error_deg"):
        if isinstance(res.get(k), (int, float)):
            log.scalar(k, res[k])


def _write_pictures(out: Path, images: list, target_px) -> None:  # noqa: ANN001
    tiles = []
    for cap, rgb in images:
        im = np.ascontiguousarray(rgb.copy())
        if target_px is not None:
            cv2.drawMarker(
                im, tuple(int(v) for v in target_px), (0, 255, 0), cv2.MARKER_CROSS, 16, 2
            )
        cv2.putText(im, cap, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2)
        tiles.append(cv2.resize(im, (320, 240)))
    sel = (
        tiles
        if len(tiles) <= 8
        else [tiles[i] for i in np.linspace(0, len(tiles) - 1, 8).astype(int)]
    )
    while len(sel) % 4:
        sel.append(np.zeros_like(sel[0]))
    rows = [np.concatenate(sel[i : i + 4], 1) for i in range(0, len(sel), 4)]
    cv2.imwrite(str(out / "strip.png"), cv2.cvtColor(np.concatenate(rows, 0), cv2.COLOR_RGB2BGR))
    try:
        from PIL import Image

        frames = [Image.fromarray(t) for t in tiles]
        frames[0].save(
            out / "pick.gif", save_all=True, append_images=frames[1:], duration=400, loop=0
        )
    except ImportError:
        pass


def run_tune(out: Path, pop: int = 20, gens: int = 30, images: int = 10, seed: int = 0) -> dict:
    """``camproj coersu tune``: render ``images`` ground-truth views (view seeds
    0..images-1, :mod:`camproj.sim.coersu_views`) and 5 held-out ones (seeds 100-104),
    run the genetic tuner (:func:`camproj.coersu.tune.run`) and draw the Fig. 5-style
    pictures (``fig5_view0.png``: image, truth edges, default and tuned segmentation)."""
    from camproj import _core
    from camproj.coersu import tune as tn
    from camproj.coersu.segmentation import DEFAULT_PARAMS
    from camproj.sim import coersu_views as cv

    for name, v in (("--pop", pop), ("--gens", gens), ("--images", images)):
        if v < (2 if name == "--pop" else 1):
            raise InputError(name, f"too small: {v}")
    out = Path(out)
    cv.write_views(out / "views", list(range(images)))
    cv.write_views(out / "test_views", list(range(100, 105)))
    tr, te = tn.load_views(out / "views"), tn.load_views(out / "test_views")
    report = tn.run(*tr, out, seed, te, pop, gens)
    rgb, truth = te[0][0], te[1][0]
    tiles = [rgb, np.repeat(truth[..., None] * 255, 3, 2).astype(np.uint8)]
    for p in (DEFAULT_PARAMS, report["params"]):
        _, _, e = _core.coersu_segment(rgb, **p)
        tiles.append(np.repeat((e > 0).astype(np.uint8)[..., None] * 255, 3, 2))
    pic = np.concatenate([np.concatenate(tiles[:2], 1), np.concatenate(tiles[2:], 1)], 0)
    cv2.imwrite(str(out / "fig5_view100.png"), cv2.cvtColor(pic, cv2.COLOR_RGB2BGR))
    return report
