"""Sessions of the gross-to-fine system (seed 003): the template database and the pick.

``build_db`` renders the template views of the boxes (:func:`camproj.sim.g2f_rig.
render_templates`) and adds generated distractor images (procedural textures under
random homographies, label -1), computes their SIFT features and builds the vocabulary
tree (:class:`camproj.g2f.recognition.TemplateDatabase`); ``pick`` opens the seed-003 rig
on a scene, runs :func:`camproj.g2f.pick.run_pick` and grades it
(:mod:`camproj.eval.g2f`).
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from camproj.errors import InputError
from camproj.g2f import recognition, stereo, synthetic
from camproj.g2f.pick import PickParams, run_pick


def _labels() -> None:
    """Give the simulator the procedural label textures (camproj.g2f.synthetic)."""
    from camproj.sim import g2f_rig

    g2f_rig.LABELS["fn"] = synthetic.textured_template


DB_TREE = "vocab.bin"
DB_TEMPLATES = "templates.npz"
DB_META = "db.json"


def build_db(out: Path, n_objects: int = 4, n_distractors: int = 100, k: int = 10,
             levels: int = 4, standoff_m: float = 0.22, seed: int = 0) -> dict:  # fmt: skip
    """Write the template database into ``out``: the tree + documents (``vocab.bin``), the
    templates' keypoints, descriptors and (objects only) images (``templates.npz``), and
    ``db.json`` (labels, faces, viewpoints, grasp points, build time)."""
    from camproj import _core
    from camproj.sim.g2f_rig import render_templates

    if n_objects < 1:
        raise InputError("--objects", f"must be >= 1, got {n_objects}")
    if n_distractors < 0:
        raise InputError("--distractors", f"must be >= 0, got {n_distractors}")
    if k < 2 or levels < 1:
        raise InputError("--k/--levels", f"need k >= 2 and levels >= 1, got {k}, {levels}")
    out.mkdir(parents=True, exist_ok=True)
    _labels()
    t0 = time.perf_counter()
    views = render_templates(list(range(n_objects)), standoff_m)
    rng = np.random.default_rng([seed, 16])
    templates, meta = [], []
    for v in views:
        uv, des = stereo.sift_features(v["image"])
        templates.append(recognition.Template(v["label"], uv, des, v["image"]))
        meta.append({"label": v["label"], "face": v["face"], "T_o_c": v["T_o_c"].tolist(),
                     "grasp_c_m": v["grasp_c_m"].tolist()})  # fmt: skip
    for i in range(n_distractors):
        img = synthetic.textured_template(200000 + seed * 100000 + i)
        img = synthetic.warp_homography(img, synthetic.random_homography(rng, (159.5, 119.5)))
        uv, des = stereo.sift_features(img)
        templates.append(recognition.Template(-1, uv, des, None))
        meta.append({"label": -1})
    t_render = time.perf_counter() - t0
    db = recognition.TemplateDatabase.build(templates, branching=k, levels=levels, seed=seed)
    t_build = time.perf_counter() - t0 - t_render
    db.db.save(str(out / DB_TREE))
    offs = np.cumsum([0] + [len(t.uv) for t in templates])
    imgs = np.stack([t.image for t in templates if t.image is not None])
    np.savez_compressed(
        out / DB_TEMPLATES, uv=np.concatenate([t.uv for t in templates]),
        descriptors=np.concatenate([t.descriptors for t in templates]), offsets=offs,
        labels=np.array([t.label for t in templates]), images=imgs,
    )  # fmt: skip
    info = {
        "n_objects": n_objects, "n_distractors": n_distractors, "n_templates": len(templates),
        "n_descriptors": int(offs[-1]), "k": k, "levels": levels, "standoff_m": standoff_m,
        "tree_nodes": int(db.stats["tree_nodes"]), "render_and_sift_s": t_render,
        "tree_build_s": t_build, "templates": meta, "seed": seed, "core": _core.__name__,
    }  # fmt: skip
    (out / DB_META).write_text(json.dumps(info, indent=1))
    return info


def load_db(d: Path) -> tuple[recognition.TemplateDatabase, dict]:
    from camproj import _core

    for name in (DB_TREE, DB_TEMPLATES, DB_META):
        if not (d / name).is_file():
            raise InputError("--db", f"{d / name} is missing (run camproj g2f build-db)")
    info = json.loads((d / DB_META).read_text())
    z = np.load(d / DB_TEMPLATES)
    offs, labels = z["offsets"], z["labels"]
    imgs = iter(z["images"])
    # each z[name] decompresses the whole array again: read them once (per template it
    # took minutes and, the slices keeping their arrays alive, 15 GB for 1200 templates)
    uv_all, des_all = z["uv"], z["descriptors"]
    templates = []
    for i, lab in enumerate(labels):
        a, b = offs[i], offs[i + 1]
        templates.append(recognition.Template(int(lab), uv_all[a:b], des_all[a:b],
                                              next(imgs) if lab >= 0 else None))  # fmt: skip
    db = recognition.TemplateDatabase(templates, _core.VocabDatabase.load(str(d / DB_TREE)))
    return db, info


def parse_poi(text: str | None) -> np.ndarray | None:
    if text is None:
        return None
    try:
        u, v = (float(x) for x in text.split(","))
    except ValueError:
        raise InputError("--poi", f"expected U,V in pixels, got {text!r}") from None
    if not (0 <= u < 320 and 0 <= v < 240):
        raise InputError("--poi", f"({u}, {v}) is outside the 320x240 left image")
    return np.array([u, v])


def load_scene(path: str | Path) -> object:
    from camproj.sim.g2f_rig import G2FScene

    try:
        return G2FScene.load(path)
    except FileNotFoundError:
        raise InputError("--scene", f"{path}: no such file") from None
    except (ValueError, TypeError, KeyError) as e:
        raise InputError("--scene", f"{path}: {e}") from None


def pick(scene_path: str | Path, out: Path, poi: str | None = None, select: int | None = None,
         db_dir: Path | None = None, params: PickParams | None = None,
         pictures: bool = True, scene: object = None,
         rerun: str | None = None) -> dict:  # fmt: skip
    """One pick on a scene; writes g2f.json, servo.csv and (``pictures``) the stereo
    pairs, the strip and the GIF into ``out``; ``rerun``: a recording of the stages'
    stereo views, the fine motion and the servo's errors (:func:`record_pick`). Returns
    the g2f.json record."""
    from camproj.eval.g2f import grade, pose_error, selected_object
    from camproj.sim.g2f_rig import G2FRig

    if (poi is None) == (select is None):
        raise InputError("--poi/--select", "give exactly one of them")
    poi_px = parse_poi(poi)
    if scene is None and scene_path is None:
        from camproj.scenes import scene_path as shipped

        scene_path = shipped("g2f-default")
    scene = scene if scene is not None else load_scene(scene_path)
    out.mkdir(parents=True, exist_ok=True)
    if db_dir is None:
        db_dir = out / "db"
        if not (db_dir / DB_META).is_file():
            n = max(4, max(o.label for o in scene.objects) + 1)
            build_db(db_dir, n_objects=n, n_distractors=100)
    db, info = load_db(Path(db_dir))
    meta = info["templates"]
    p = params or PickParams(standoff_m=info["standoff_m"])
    snaps: dict = {}
    t0 = time.perf_counter()
    _labels()
    with G2FRig(scene) as rig:
        truth = rig.truth
        n_obj = truth.n_objects()
        T_w_l0 = truth.T_w_l()
        T_w_os = [truth.T_w_o(i) for i in range(n_obj)]

        def hook(name: str) -> None:  # the evaluator's snapshot of the truth
            snaps[name] = {"T_w_l": truth.T_w_l(), "T_w_o": [truth.T_w_o(i) for i in range(n_obj)]}

        rec = run_pick(rig.stereo, rig.arm, rig.gripper, db, meta, poi_px, select, p, hook)
        target = scene.target
        if "poi_px" in rec:
            target = max(0, selected_object(T_w_l0, rig.stereo.intrinsics.K, rec["poi_px"], T_w_os))
        fe = snaps.get("fine_end")
        fine_end = None if fe is None else {"T_w_l": fe["T_w_l"], "T_w_o": fe["T_w_o"][target]}
        graded = grade(truth, rec, target, meta, fine_end, float(T_w_os[target][2, 3]))
        injected = truth.injected()
    frames = rec.pop("_frames", {})
    log_rows = rec.pop("servo_log", [])
    g = rec.get("gross", {})
    if "gross_end" in snaps and "setpoint_p_w_m" in g:
        T_sp = np.eye(4)
        T_sp[:3, :3], T_sp[:3, 3] = np.array(g["setpoint_R_w_c"]), np.array(g["setpoint_p_w_m"])
        g["true_end_error_m"], g["true_end_error_deg"] = pose_error(snaps["gross_end"]["T_w_l"],
                                                                    T_sp)  # fmt: skip
    record = {**rec, **graded, "injected_errors": injected, "wall_s": time.perf_counter() - t0,
              "db": str(db_dir)}  # fmt: skip
    (out / "g2f.json").write_text(json.dumps(_jsonable(record), indent=1))
    _write_csv(out / "servo.csv", log_rows)
    if pictures:
        _pictures(out, frames, record)
    if rerun:
        from camproj.app.recording import Recording

        with Recording(rerun, "g2f_pick") as log:
            record_pick(log, frames, log_rows, record)
    return record


def record_pick(log: object, frames: dict, rows: list[dict], record: dict) -> None:
    """The stereo pair of each stage (start, recognition, fine first and last; the point
    of interest marked), the fine motion's left views, then the servo log's errors
    (``servo.csv``) as time series, one moment per row."""
    for name in ("start", "recognition0", "fine_first", "fine_last"):
        if name in frames:
            left, right = frames[name]
            log.tick()
            log.text("events", name)
            log.image("stereo/left", left)
            log.image("stereo/right", right)
            if name == "start" and "poi_px" in record:
                log.points2d("stereo/left/poi", [record["poi_px"]], ["poi"])
    for im in frames.get("gif") or []:
        log.tick()
        log.image("stereo/left", im)
    for r in rows:
        log.tick()
        for k in ("err_m", "err_deg", "error_px", "image_error_px", "log_Z_Zstar",
                  "rotation_deg", "n_matches"):  # fmt: skip
            v = r.get(k)
            if isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool):
                log.scalar(f"{r.get('phase', 'servo')}/{k}", float(v))


def _jsonable(x: object) -> object:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


def _write_csv(path: Path, rows: list[dict]) -> None:
    keys = ["phase", "t_s", "err_m", "err_deg", "n_matches", "inliers", "centroid_px",
            "error_px", "image_error_px", "log_Z_Zstar", "rotation_deg", "rotation_raw_deg",
            "rotating", "lost"]  # fmt: skip
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)


def _pictures(out: Path, frames: dict, record: dict) -> None:
    """Stereo pairs per stage, a strip (start, end of gross, end of fine) as in the
    seed's Figs. 3-4, and a GIF of the fine motion's left views."""
    import cv2

    tiles = []
    for name in ("start", "recognition0", "fine_first", "fine_last"):
        if name in frames:
            L, R = frames[name]
            pair = np.hstack([L, R])
            cv2.imwrite(str(out / f"stereo_{name}.png"), pair)
            t = cv2.cvtColor(L, cv2.COLOR_GRAY2BGR)
            cv2.putText(t, name, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 255, 255), 1)
            tiles.append(t)
    if "poi_px" in record and tiles:
        u, v = (int(round(c)) for c in record["poi_px"])
        cv2.drawMarker(tiles[0], (u, v), (0, 0, 255), cv2.MARKER_CROSS, 14, 2)
    if tiles:
        cv2.imwrite(str(out / "strip.png"), np.hstack(tiles))
    gif = frames.get("gif")
    if gif:
        from PIL import Image

        ims = [Image.fromarray(f) for f in gif]
        ims[0].save(out / "fine.gif", save_all=True, append_images=ims[1:], duration=150, loop=0)
