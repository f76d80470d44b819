"""COERSU's three studies on the runner (seed 002; issue 15's goals): resumable, one row
per trial in ``DIR/trials.db``, shown by ``camproj report DIR``.

``coersu-recognition`` (Sec. 3.2): each of the twelve objects alone on the table at
``poses`` seeded poses under ``lights`` seeded lightings, seen by the fixed colour
camera, segmented with the tuned parameters, its largest object classified by 5-NN
against prototypes trained once per folder (``DIR/prototypes-views.json``: each object at 5
other seeded poses, each under another lighting, the feature weights fitted on them alone
by leave-one-out). ``coersu-pose`` (Sec. 3.6, Eq. 7): the same views of the six
elongated objects, twice the poses; the principal-axis yaw on the table through the
surveyed camera pose (the method's error) and through the coarse model (the pose
``POSE_ERROR_M``, ``POSE_ERROR_DEG`` off), against the settled body's yaw.
``coersu-pick`` (Secs. 3.3-3.7): picks of the default scene's targets against the
camera-pose error (0-10 cm / 0-10 degrees), each with the relative servoing and open
loop on the same coarse model; verification trials (the target removed, or moved
8 cm, once recognised); the soft objects' peak force and slip over the 2 s hold.

Seeds: ``--seed 0`` is where COERSU's parameters were chosen (docs/parameters.md);
``--seed 1`` is the test seed of the figures in docs/coersu.md. The trials are the
evaluator: they read the simulator's truth to grade what the domain code did.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from camproj.coersu.feature_sets import DEFAULT_FEATURE_SET
from camproj.trials.runner import Study, TrialSpec, WorkerState

ELONGATED = ("banana", "cucumber", "eggplant", "spoon", "fork", "knife")
POSE_ERROR_M, POSE_ERROR_DEG = 0.03, 2.0
PICK_TARGETS = ("cucumber", "egg", "kiwi")
PICK_LEVELS = (0.0, 2.5, 5.0, 7.5, 10.0)  # the robustness curve's camera-pose errors
MOVE_M = 0.08
SEED_RECOGNITION = 0.9  # 9/10 test cases (Sec. 4)
SEED_YAW_DEG = 2.0
SEED_FRAMES = 21


def _pose(seed: int, stream: int, obj: int, k: int) -> tuple:
    """One seeded pose on the table: ((x, y) m, yaw deg), independent of the plan's order."""
    rng = np.random.default_rng([seed, stream, obj, k])
    xy = (float(rng.uniform(-0.35, 0.35)), float(rng.uniform(-0.25, 0.2)))
    return xy, float(rng.uniform(-180, 180))


def view_specs(names: tuple, poses: int, lights: int, seed: int) -> list[TrialSpec]:
    from camproj.sim import coersu_objects as co

    specs = []
    for name in names:
        i = co.COERSU_OBJECTS.index(name)
        for k in range(poses):
            xy, yaw = _pose(seed, 21, i, k)
            for light in range(lights):
                ls = 2000 + 10 * seed + light
                specs.append(
                    TrialSpec(
                        f"{name}-p{k:02d}-l{light}",
                        100 * i + k,
                        light,
                        {
                            "object": name,
                            "xy_m": list(xy),
                            "yaw_deg": yaw,
                            "light_seed": ls,
                            "pose": k,
                        },
                    )
                )
    return specs


def _world(state: WorkerState, seed: int) -> object:
    from camproj.sim import coersu_objects as co

    return state.keep("coersu_world", lambda: co.make_coersu_world([], seed=seed))


def render_view(world: object, name: str, xy: tuple, yaw: float, light_seed: int) -> tuple:
    """(rgb, settled truth) of ``name`` alone at ``xy``, ``yaw`` under a seeded lighting."""
    from camproj.sim import coersu_objects as co

    co.remove_objects(world)
    co.spawn_object(world, name, xy, yaw)
    world.settle()
    cam = world.rig.kinect
    rgb, _ = co.render_colour(world, cam.T_table_view, cam.intrinsics, co.lighting(light_seed))
    return rgb, co.object_truth(world)[0]


def train_store(out: Path, params: dict, seed: int, features: str = DEFAULT_FEATURE_SET) -> Path:
    """``out/prototypes-views.json``: 5 poses of each object, pose k under lighting
    1000 + 10 seed + k (made once per folder; a resumed study reads it, and refuses it
    when it holds another feature set than ``features``: ``"width"``, the seed's seven and
    our solidity, phi3 and head width ratio; ``"extended"``, the same without the ratio;
    or ``"seed"``, seed 002's seven of Sec. 3.2). One lighting per
    pose, not one for all: with a single lighting the leave-one-out weight fit dropped
    the shape features (colour and area alone told the 60 prototypes apart), and under
    the test lightings the banana's colour came near the lemon's."""
    from camproj.coersu import pick as pk
    from camproj.coersu import recognition as rec
    from camproj.sim import coersu_objects as co

    names = rec.FEATURE_SETS[features]
    path = Path(out) / "prototypes-views.json"
    if path.is_file():
        held = rec.PrototypeStore.load(path).feature_names
        if held != names:
            raise ValueError(
                f"features: {path} holds {list(held)}, not the {features!r} set; use another --out"
            )
        return path
    world = co.make_coersu_world([], seed=seed)
    samples = []
    try:
        for i, name in enumerate(co.COERSU_OBJECTS):
            for k in range(5):
                xy, yaw = _pose(seed, 22, i, k)
                rgb, _ = render_view(world, name, xy, yaw, 1000 + 10 * seed + k)
                f = pk.largest_object_features(rgb, params, names)
                if f is not None:
                    samples.append((name, f))
    finally:
        world.close()
    store = rec.train(samples, features=names)
    store.weights = rec.fit_weights(store)
    path.parent.mkdir(parents=True, exist_ok=True)
    store.save(path)
    return path


def view_trial(state: WorkerState, spec: TrialSpec) -> dict:
    """One view: the largest object's class and, for the elongated objects, its yaw."""
    from camproj.coersu import geometry as geo
    from camproj.coersu import orientation as ori
    from camproj.coersu import pick as pk
    from camproj.coersu.pick import PickParams
    from camproj.coersu.recognition import PrototypeStore

    ctx, s = state.context, spec.spec
    store = state.keep("coersu_store", lambda: PrototypeStore.load(ctx["prototypes"]))
    world = _world(state, ctx["seed"])
    rgb, truth = render_view(world, s["object"], tuple(s["xy_m"]), s["yaw_deg"], s["light_seed"])
    cam = world.rig.kinect
    T = np.array(cam.T_table_view)
    true_cam = geo.CoarseCamera(cam.intrinsics.K, T, 0.0)
    rough = geo.rough_pose(T, POSE_ERROR_M, POSE_ERROR_DEG, ctx["seed"] * 1000 + spec.scene_seed)
    belief = geo.CoarseCamera(cam.intrinsics.K, rough, 0.0)
    objs = pk.analyse_scene(rgb, ctx["params"], store)
    name = s["object"]
    if not objs:
        return {
            "success": False,
            "failure_reason": "nothing segmented",
            "scores": {"predicted": None},
            "result": {"object": name},
        }
    o = max(objs, key=lambda o: o["area_px"])
    scores = {
        "predicted": o["label"],
        "neighbours": o["neighbours"],
        "n_regions": len(objs),
        "features": o["features"],
    }
    if name in ELONGATED:
        h = PickParams().nominal_half_height_m  # the plane the pick maps the axis on
        for key, model in (("true_pose", true_cam), ("coarse", belief)):
            c, cl = np.array(o["centroid_px"]), o["centre_line_px"]
            yaw = ori.table_yaw_deg(model, c, o["theta_rad"], h, centre_line_px=cl)
            scores[f"yaw_error_{key}_deg"] = abs(ori.fold_axis_deg(yaw - truth["yaw_deg"]))
    ok = o["label"] == name
    return {
        "success": ok,
        "failure_reason": None if ok else f"taken for {o['label']}",
        "scores": scores,
        "result": {"object": name, "truth_yaw_deg": truth["yaw_deg"]},
    }


def recognition_study(
    out: Path,
    params: dict,
    seed: int,
    poses: int = 10,
    lights: int = 3,
    name: str = "coersu-recognition",
    objects: tuple | None = None,
    features: str = DEFAULT_FEATURE_SET,
) -> Study:
    """``features``: ``"width"`` (the seed's seven, the solidity, phi3 and the head's width
    ratio, issue 15), ``"extended"`` (the same without the ratio) or ``"seed"`` (seed
    002's seven, Sec. 3.2)."""
    from camproj.sim import coersu_objects as co

    store = train_store(out, params, seed, features)
    names = tuple(objects or co.COERSU_OBJECTS)
    ctx = {
        "prototypes": str(Path(store).resolve()),
        "params": params,
        "seed": seed,
        "poses": poses,
        "lights": lights,
        "objects": list(names),
        "features": features,
    }
    ctx["prototypes_sha1"] = _sha1(store)
    return Study(name, view_specs(names, poses, lights, seed), view_trial, ctx)


def pose_study(
    out: Path,
    params: dict,
    seed: int,
    poses: int = 20,
    lights: int = 3,
    features: str = DEFAULT_FEATURE_SET,
) -> Study:
    return recognition_study(out, params, seed, poses, lights, "coersu-pose", ELONGATED, features)


def _sha1(path: Path) -> str:
    import hashlib

    return hashlib.sha1(Path(path).read_bytes()).hexdigest()


# ---------------------------------------------------------------- the pick study


PICK_PLANS = ("full", "rvs5")


def pick_specs(
    seeds: int, seed: int, levels: tuple = PICK_LEVELS, plan: str = "full"
) -> list[TrialSpec]:
    """Per seed k: each level with both modes, then the two verification picks (so a
    study stopped early holds whole seeds); the target cycles over :data:`PICK_TARGETS`
    with the seed and the level, so every target meets every level.

    ``plan="rvs5"``: only the relative-servoing picks up to 5 cm / 5 degrees (the sample
    of the 95 % and 5 mm goals), no open loop, no verification, and the 0 cm pick only
    for the first three seeds k (without a camera error the draw does not matter, so
    later seeds would repeat the same three picks): distinct picks for the same time."""
    if plan not in PICK_PLANS:
        raise ValueError(f"plan: expected one of {PICK_PLANS}, got {plan!r}")
    specs = []
    for k in range(seeds):
        es = 100 + 1000 * seed + k
        for li, lv in enumerate(levels):
            target = PICK_TARGETS[(k + li) % len(PICK_TARGETS)]
            if plan == "rvs5" and (lv > 5.0 or (lv == 0.0 and k >= len(PICK_TARGETS))):
                continue
            for mode in ("rvs",) if plan == "rvs5" else ("rvs", "open_loop"):
                spec = {
                    "kind": "camera_error",
                    "level": lv,
                    "error_seed": es,
                    "mode": mode,
                    "target": target,
                    "disturb": None,
                }
                specs.append(TrialSpec(f"s{k}-{lv:g}cm-{mode}", es, k, spec))
        for disturb in ("removed", "moved") if plan == "full" else ():
            spec = {
                "kind": "verification",
                "level": 3.0,
                "error_seed": es + 400,
                "mode": "rvs",
                "target": PICK_TARGETS[k % len(PICK_TARGETS)],
                "disturb": disturb,
            }
            specs.append(TrialSpec(f"s{k}-verify-{disturb}", es + 400, k, spec))
    return specs


def pick_trial(state: WorkerState, spec: TrialSpec) -> dict:
    """One pick of the default COERSU scene (``camproj.app.coersu.run_pick``)."""
    import tempfile

    from camproj.app import coersu as ac
    from camproj.coersu.pick import PickParams
    from camproj.coersu.recognition import PrototypeStore

    ctx, s = state.context, spec.spec
    store = state.keep("coersu_store", lambda: PrototypeStore.load(ctx["prototypes"]))
    params = PickParams(open_loop=s["mode"] == "open_loop")
    lv = float(s["level"])
    with tempfile.TemporaryDirectory() as tmp:
        r = ac.run_pick(
            ac.DEFAULT_SCENE,
            s["target"],
            Path(tmp),
            store,
            ctx["params"],
            (lv / 100.0, lv),
            s["error_seed"],
            params,
            pictures=False,
            disturb=s["disturb"],
            disturb_m=MOVE_M,
        )
    ver = r.get("verification") or []
    first = ver[0]["result"] if ver else None
    if s["disturb"]:
        # the disturbance is detected when the first touch meets the table (or the target
        # is no longer in the image); a "present" there is a false present
        detected = first is not None and first != "present"
        success = bool(detected and (r["success"] if s["disturb"] == "moved" else True))
        reason = None if success else ("false present" if not detected else r["failure"])
    else:
        success, reason = bool(r["success"]), r["failure"]
    keys = (
        "success",
        "label",
        "true_label",
        "xy_error_m",
        "xy_error_commanded_m",
        "yaw_error_deg",
        "frames",
        "peak_grip_force_n",
        "failure",
        "hold_slip_m",
        "pick_says_held",
    )
    return {
        "success": success,
        "failure_reason": reason,
        "scores": {k: r.get(k) for k in keys} | {"first_verification": first},
        "result": {"verification": ver, "alignments": r.get("alignments")},
    }


def pick_study(
    out: Path,
    params: dict,
    seed: int,
    seeds: int = 2,
    plan: str = "full",
    features: str = DEFAULT_FEATURE_SET,
) -> Study:
    """``features``: the prototypes' set (as for :func:`recognition_study`); a resumed
    folder whose ``prototypes-rig.json`` holds another set is refused (InputError
    naming ``features``)."""
    from camproj.app import coersu as ac
    from camproj.coersu import recognition as rec

    path = Path(out) / "prototypes-rig.json"  # through the rig's own camera
    if path.is_file():
        rec.check_feature_set(rec.PrototypeStore.load(path), features, str(path))
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        ac.train_prototypes(params, features=features).save(path)
    ctx = {
        "prototypes": str(path.resolve()),
        "prototypes_sha1": _sha1(path),
        "params": params,
        "seed": seed,
        "seeds": seeds,
        "plan": plan,
    }
    return Study("coersu-pick", pick_specs(seeds, seed, plan=plan), pick_trial, ctx)


# ---------------------------------------------------------------- the report's tables


def sensors_line(study: str) -> str:
    """What the COERSU study's images and devices were (its rows carry no sensor mode)."""
    if study == "coersu-pick":
        return ("Sensors: the COERSU rig's, realistic (the default: colour noise and drift, "
                "the arm's encoders and tracking, the finite Franka Hand).")  # fmt: skip
    return ("Images: rendered under the seeded lighting draw (direction within 35° of the "
            "default, ambient, diffuse, per-channel gains 0.92-1.08, 1.5 DN noise; "
            "`coersu_objects.render_colour`).")  # fmt: skip


def _stats(v: list) -> dict:
    a = np.asarray([x for x in v if x is not None], float)
    if a.size == 0:
        return {"n": 0, "mean": None, "p95": None, "max": None, "median": None,
                "p25": None, "p75": None}  # fmt: skip
    return {
        "n": int(a.size),
        "p25": float(np.percentile(a, 25)),
        "p75": float(np.percentile(a, 75)),
        "mean": float(a.mean()),
        "p95": float(np.percentile(a, 95)),
        "max": float(a.max()),
        "median": float(np.median(a)),
    }


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval (95 % for z = 1.96) of a success rate k/n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(max(0.0, c - h)), float(min(1.0, c + h))


def _f(x: float | None, fmt: str = "{:.2f}") -> str:
    return "-" if x is None else fmt.format(x)


def recognition_md(rows: list[dict]) -> list[str]:
    """Accuracy beside the seed's, per-object accuracy and the confusion matrix."""
    names = []
    for r in rows:
        if r["result"]["object"] not in names:
            names.append(r["result"]["object"])
    cols = names + sorted({str(r["scores"].get("predicted")) for r in rows} - set(names))
    conf = {(a, b): 0 for a in names for b in cols}
    for r in rows:
        conf[(r["result"]["object"], str(r["scores"].get("predicted")))] += 1
    ok = sum(r["success"] for r in rows)
    n = len(rows)
    rate = ok / n if n else 0.0
    verdict = "met" if rate >= 0.98 else "not met"
    lines = [
        "| | ours | seed 002 | goal |",
        "|---|---|---|---|",
        f"| recognition | {ok}/{n} ({100 * rate:.1f} %) | 9/10 (90 %) | >= 98 %: {verdict} |",
        "",
        "Confusion matrix (rows: truth, columns: predicted; None: nothing segmented):",
        "",
        "| truth | " + " | ".join(c[:4] for c in cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for a in names:
        cells = [str(conf[(a, b)]) if conf[(a, b)] else "" for b in cols]
        lines.append(f"| {a} | " + " | ".join(cells) + " |")
    return lines + _yaw_md(rows)


def _yaw_md(rows: list[dict]) -> list[str]:
    el = [r for r in rows if "yaw_error_true_pose_deg" in r["scores"]]
    if not el:
        return []
    lines = [
        "",
        "Yaw of the elongated objects on the table (degrees):",
        "",
        "| through | views | mean | p95 | max | seed 002 | goal |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, what in (
        ("true_pose", "the surveyed pose"),
        ("coarse", f"the coarse model ({100 * POSE_ERROR_M:g} cm, {POSE_ERROR_DEG:g}° off)"),
    ):
        st = _stats([r["scores"][f"yaw_error_{key}_deg"] for r in el])
        goal = ""
        if key == "true_pose" and st["n"]:
            goal = "met" if st["mean"] <= 1.0 and st["p95"] <= 2.0 else "not met"
        lines.append(
            f"| {what} | {st['n']} | {_f(st['mean'])} | {_f(st['p95'])} | "
            f"{_f(st['max'])} | < {SEED_YAW_DEG:g}° | mean <= 1°, p95 <= 2°: {goal} |"
        )
    lines += ["", "| object | mean | p95 (surveyed pose) |", "|---|---|---|"]
    for name in ELONGATED:
        st = _stats(
            [r["scores"]["yaw_error_true_pose_deg"] for r in el if r["result"]["object"] == name]
        )
        if st["n"]:
            lines.append(f"| {name} | {_f(st['mean'])} | {_f(st['p95'])} |")
    return lines


def pick_md(rows: list[dict]) -> list[str]:
    """Success, finger error and frames against the camera error, beside the open loop;
    the verification and the soft objects."""
    cam = [r for r in rows if r["spec"].get("kind") == "camera_error"]
    lines = [
        "| camera error | RVS success | finger xy error median / max (mm) | frames "
        "median / max | open loop success | open-loop xy error median (mm) |",
        "|---|---|---|---|---|---|",
    ]
    for lv in sorted({r["spec"]["level"] for r in cam}):
        rv = [r for r in cam if r["spec"]["level"] == lv and r["spec"]["mode"] == "rvs"]
        ol = [r for r in cam if r["spec"]["level"] == lv and r["spec"]["mode"] == "open_loop"]
        e = _stats([1000 * x for r in rv if (x := r["scores"].get("xy_error_m")) is not None])
        eo = _stats([1000 * x for r in ol if (x := r["scores"].get("xy_error_m")) is not None])
        fr = _stats([r["scores"].get("frames") for r in rv])
        lines.append(
            f"| {lv:g} cm, {lv:g}° | {sum(r['success'] for r in rv)}/{len(rv)} | "
            f"{_f(e['median'], '{:.1f}')} / {_f(e['max'], '{:.1f}')} | "
            f"{_f(fr['median'], '{:.0f}')} / {_f(fr['max'], '{:.0f}')} | "
            f"{sum(r['success'] for r in ol)}/{len(ol)} | {_f(eo['median'], '{:.1f}')} |"
        )
    rv5 = [r for r in cam if r["spec"]["mode"] == "rvs" and r["spec"]["level"] <= 5.0]
    if rv5:
        ok = sum(r["success"] for r in rv5)
        e = _stats([1000 * x for r in rv5 if (x := r["scores"].get("xy_error_m")) is not None])
        ec = _stats(
            [1000 * x for r in rv5 if (x := r["scores"].get("xy_error_commanded_m")) is not None]
        )
        fr = _stats([r["scores"].get("frames") for r in rv5])
        lo, hi = wilson_interval(ok, len(rv5))
        lines += [
            "",
            f"Up to 5 cm / 5°: RVS success {ok}/{len(rv5)} ({100 * ok / len(rv5):.1f} %,"
            f" Wilson 95 % interval {100 * lo:.0f}-{100 * hi:.0f} %; goal >= 95 %),"
            f" finger error median {_f(e['median'], '{:.1f}')} mm (goal <= 5; p25-p75"
            f" {_f(e['p25'], '{:.1f}')}-{_f(e['p75'], '{:.1f}')}, max {_f(e['max'], '{:.1f}')};"
            f" read from the encoders' believed tool pose: median {_f(ec['median'], '{:.1f}')}),"
            f" frames max {_f(fr['max'], '{:.0f}')} (goal <= 25; seed {SEED_FRAMES}).",
        ]
    ver = [r for r in rows if r["spec"].get("kind") == "verification"]
    if ver:
        lines += [
            "",
            "| disturbance after recognition | detected by touch | false present | then picked |",
            "|---|---|---|---|",
        ]
        for d in ("removed", "moved"):
            vs = [r for r in ver if r["spec"]["disturb"] == d]
            det = sum(r["scores"].get("first_verification") not in (None, "present") for r in vs)
            fp = sum(r["scores"].get("first_verification") == "present" for r in vs)
            held = sum(bool(r["scores"].get("success")) for r in vs) if d == "moved" else None
            lines.append(
                f"| {d} | {det}/{len(vs)} | {fp} | {'-' if held is None else f'{held}/{len(vs)}'} |"
            )
    soft = [
        r
        for r in cam
        if r["spec"]["target"] in ("egg", "kiwi")
        and r["spec"]["mode"] == "rvs"
        and r["scores"].get("peak_grip_force_n") is not None
    ]
    if soft:
        pk = _stats([r["scores"]["peak_grip_force_n"] for r in soft])
        sl = _stats(
            [1000 * abs(x) for r in soft if (x := r["scores"].get("hold_slip_m")) is not None]
        )
        lines += [
            "",
            f"Soft objects (egg, kiwi; {pk['n']} RVS picks): peak grip force max "
            f"{_f(pk['max'])} N (goal <= 5 N), slip over the 2 s hold max "
            f"{_f(sl['max'], '{:.1f}')} mm.",
        ]
    held = [r for r in cam if r["spec"]["mode"] == "rvs" and r["success"]]
    sl = _stats([1000 * abs(x) for r in held if (x := r["scores"].get("hold_slip_m")) is not None])
    if sl["n"]:
        lines += [
            "",
            f"Slip over the 2 s hold, every RVS pick that lifted ({sl['n']}): median "
            f"{_f(sl['median'], '{:.1f}')} mm, max {_f(sl['max'], '{:.1f}')} mm (goal: none).",
        ]
    reasons: dict = {}
    for r in rows:
        if not r["success"]:
            reasons[r["failure_reason"]] = reasons.get(r["failure_reason"], 0) + 1
    return lines + ["", f"Failures: {json.dumps(reasons) if reasons else 'none'}."]
