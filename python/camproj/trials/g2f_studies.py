"""Seed-003 vision studies on the runner (issue #16): ``g2f-stereo`` and
``g2f-recognition``, on rendered views of the rig's labelled boxes
(:mod:`camproj.sim.g2f_views`), graded by :mod:`camproj.eval.g2f_studies`.

``g2f-stereo`` (§III-A.1 Eqs. 2-3, the filters, the normal voting; §III-B.1 the
decomposition's choice): per trial one box (labels 0-3 in turn) with a neighbour box
16 cm beside it on the high table, the low table or the floor, upright or lying; the
stereo head 0.4-1.2 m from the target face (upright: 10-20° above it, the face turned
0°, +30° or -30° from the head, +-5°, so each upright prototype is the truth a third of
the time; lying: the top face seen from 45-60° above), with the injected stereo-extrinsic
error of the trial's error seed. Scored: the Eq. 3 depth of every stereo match the
depth-ratio filter keeps against the rendered depth; injected re-pairings (a third of the
matches, right points permuted among them, those moved more than 3 px counted) rejected
by the ratio alone and by the ratio with the Eq. 3 residual (``object_cloud``'s filter);
the voted prototype against the true normal of the face the user pointed at (its centre);
then ``frames`` views near the face's template viewpoint (0.22 m square-on; turned 3-15°,
0.18-0.28 m, rolled +-10°, shifted +-2 cm), ferns matches of both images, the homography's
decompositions chosen by the stereo third view and by cheirality alone, against the true
relative pose.

``g2f-recognition`` (§III-B): the database of :func:`camproj.app.g2f.build_db` (``objects``
boxes x 4 faces rendered, ``distractors`` generated images, SIFT, the vocabulary tree),
built once per study folder (``DIR/db``), and the flat bag-of-words baseline over the same
templates (``DIR/db/bow.npz``). Queries: each object ``views`` times, on a support, upright
or lying, a face seen from where a gross motion leaves the head (0.18-0.30 m, 3-20° off
square-on, rolled +-10°, shifted +-2 cm; template: 0.22 m square-on) under a random lighting
(the templates: the default one) with a neighbour box not in the database beside it, plus
``unknown`` boxes whose labels are in no template (false positives). Per query the stereo
segment's SIFT goes to the tree (top 5 + RANSAC) and to the baseline (top 5 + the same
RANSAC): top 5, inliers, label, time.

Seeds: ``--seed 0`` was used while the studies were written (debugging runs; no parameter
was chosen on their results), ``--seed 1`` gives the figures of docs/g2f.md.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from camproj.trials.runner import Study, TrialSpec, WorkerState

SUPPORTS = ("high", "low", "floor")
POSES = ("upright", "lying")
DISTANCES_M = (0.4, 0.6, 0.8, 1.0, 1.2)
TURNS_DEG = (0.0, 30.0, -30.0)
# the head's heading from each support (away from the other supports, so the head never
# stands inside one): world-frame angle of the horizontal direction box -> head
HEADING_DEG = {"high": 0.0, "low": 90.0, "floor": -90.0}
FACE_ANGLE_DEG = (-90.0, 0.0, 90.0, 180.0)  # box-frame azimuth of each side face's normal
STANDOFF_M = 0.22  # the templates' viewpoint distance (app.g2f.build_db)
SENSORS = "g2f head: 2 DN noise, injected stereo-extrinsic error"
GOAL_DEPTH = 0.02
GOAL_REJECT = 0.95
GOAL_VOTE = 0.95
GOAL_TOP1 = 0.95
GOAL_FP = 0.01
GOAL_MS = 50.0
GOAL_DECOMP = 0.99


def _labels() -> None:
    """The rig's procedural face labels (the simulator does not import the domain)."""
    from camproj.g2f import synthetic
    from camproj.sim import g2f_rig

    g2f_rig.LABELS["fn"] = synthetic.textured_template


def _world(state: WorkerState) -> object:
    from camproj.sim.g2f_views import ViewWorld

    _labels()
    return state.keep("g2f_view_world", ViewWorld)


# ---------------------------------------------------------------- g2f-stereo


def stereo_specs(repeats: int, seed: int, frames: int = 2,
                 stereo_error_scale: float = 1.0) -> list[TrialSpec]:  # fmt: skip
    specs = []
    for si, support in enumerate(SUPPORTS):
        for pi, pose in enumerate(POSES):
            for di, d in enumerate(DISTANCES_M):
                for k in range(repeats):
                    rng = np.random.default_rng([seed, 31, si, pi, di, k])
                    upright = pose == "upright"
                    spec = {
                        "label": (k + di + si) % 4, "support": support, "pose": pose,
                        "distance_m": d, "face": (k + di) % 4 if upright else 0,
                        "turn_deg": (TURNS_DEG[(k + di) % 3] + float(rng.uniform(-5, 5)))
                        if upright else 0.0,
                        "heading_deg": HEADING_DEG[support] + float(rng.uniform(-30, 30)),
                        "elevation_deg": float(rng.uniform(10, 20) if upright
                                               else rng.uniform(45, 60)),
                        "yaw_deg": float(rng.uniform(-180, 180)),
                        "neighbour_yaw_deg": float(rng.uniform(-180, 180)),
                        "error_seed": int(seed * 100000 + si * 10000 + pi * 1000 + di * 100 + k),
                        "frames": frames, "sensors": SENSORS,
                        "stereo_error_scale": stereo_error_scale,
                    }  # fmt: skip
                    key = f"{support}-{pose}-{d:.1f}m-r{k}"
                    specs.append(TrialSpec(key, spec["error_seed"], k, spec))
    return specs


def _stereo_scene(s: dict) -> list:
    """The target box (index 0) and its neighbour, 16 cm to the side of the line of sight."""
    from camproj.sim.g2f_rig import G2FObject

    h = np.radians(s["heading_deg"])
    if s["pose"] == "upright":
        # the target face's world normal = the heading turned by turn_deg
        yaw = s["heading_deg"] + s["turn_deg"] - FACE_ANGLE_DEG[s["face"]]
    else:
        yaw = s["yaw_deg"]
    side = 0.16 * np.array([-np.sin(h), np.cos(h)])
    return [
        G2FObject(s["label"], s["support"], s["pose"], (0.0, 0.0), yaw),
        G2FObject(10 + s["label"], s["support"], "upright", tuple(side), s["neighbour_yaw_deg"]),
    ]


def _stereo_matches(left: np.ndarray, right: np.ndarray, K: np.ndarray, R_s: np.ndarray,
                    T_s: np.ndarray) -> dict:  # fmt: skip
    """SIFT on both images, matches under the nominal epipolar constraint (§III-A.1)."""
    from camproj.g2f import stereo

    uvL, dL = stereo.sift_features(left)
    uvR, dR = stereo.sift_features(right)
    F = stereo.fundamental(K, K, R_s, T_s)
    P = stereo.match_stereo(dL, dR, uvL, uvR, F)
    return {
        "uv_L": uvL[P[:, 0]] if len(P) else np.zeros((0, 2)),
        "uv_R": uvR[P[:, 1]] if len(P) else np.zeros((0, 2)),
        "uv_all": uvL, "des_all": dL,
    }  # fmt: skip


def _split(T_l_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    R = T_l_r[:3, :3].T
    return R, -R @ T_l_r[:3, 3]


def injected_mismatches(uv_L: np.ndarray, uv_R: np.ndarray, K: np.ndarray, R_s: np.ndarray,
                        T_s: np.ndarray, rng: np.random.Generator) -> dict:  # fmt: skip
    """A third of the matches re-paired (their right points permuted among them; those
    moved more than 3 px are the injected mismatches), then the depth-ratio filter alone
    and with the Eq. 3 residual (``stereo.object_cloud``'s): counts of injected rejected
    and of the other matches kept."""
    from camproj.g2f import stereo
    from camproj.g2f.synthetic import inject_mismatches

    uv_R2, inj = inject_mismatches(uv_R, len(uv_L) // 3, rng)
    _, _, ratio, res = stereo.stereo_depth(
        stereo.normalised(K, uv_L), stereo.normalised(K, uv_R2), R_s, T_s
    )
    a = stereo.depth_ratio_inliers(ratio)
    b = stereo.depth_ratio_inliers(ratio, residual=res * K[0, 0])
    return {
        "injected": int(inj.sum()), "rejected_ratio": int((~a[inj]).sum()),
        "rejected_ratio_residual": int((~b[inj]).sum()), "genuine": int((~inj).sum()),
        "genuine_kept": int(b[~inj].sum()),
    }  # fmt: skip


def _ferns(state: WorkerState, world: object, head: object, label: int, face: int,
           T_w_cstar: np.ndarray) -> object:  # fmt: skip
    """The ferns of a face's template (the template camera's view, background blanked),
    trained once per worker and (label, face): the box frame's template is the same
    wherever the box stands."""
    from camproj.g2f import fine
    from camproj.sim.g2f_views import template_view

    cache = state.keep("g2f_ferns", dict)
    if (label, face) not in cache:
        cache[(label, face)] = fine.FernsMatcher.train(template_view(world, head, 0, T_w_cstar))
    return cache[(label, face)]


def decomposition_frame(matcher: object, left: np.ndarray, right: np.ndarray, K: np.ndarray,
                        R_s: np.ndarray, T_s: np.ndarray,
                        d_star_m: float | None = STANDOFF_M) -> dict:  # fmt: skip
    """One frame of the fine motion's geometry (§III-B.1) as :func:`camproj.g2f.pick.
    fine_motion` runs it: ferns on both images, the homography, its decompositions, the
    stereo third view's choice (with the template's plane distance ``d_star_m``, the
    database's viewpoint standoff; round 5), round 4's choice with 1/d fitted
    (``stereo_free``) and cheirality's. Returns sols, stereo, stereo_free, cheirality
    (indices, -1: no choice) or a reason."""
    from camproj.g2f import fine

    mL = matcher.match(left)
    if len(mL["uv"]) < 10:
        return {"reason": "fewer than 10 ferns matches"}
    h = fine.find_homography(mL["uv_template"], mL["uv"])
    if h["G"] is None or h["inliers"].sum() < 10:
        return {"reason": "no homography"}
    inl = h["inliers"]
    uvt = mL["uv_template"][inl]
    sols = fine.decompose(h["G"], K, uvt)
    mR = matcher.match(right)
    common = {c: i for i, c in enumerate(mR["cls"])}
    pairs = [(i, common[c]) for i, c in enumerate(mL["cls"][inl]) if c in common]
    st = st_free = -1
    if len(pairs) >= 4:
        a = np.array(pairs)
        args = (sols, uvt[a[:, 0]], mR["uv"][a[:, 1]], K, K, R_s, T_s, mL["uv"][inl][a[:, 0]])
        st, _ = fine.choose_by_stereo(*args, d_star_m=d_star_m)
        st_free, _ = fine.choose_by_stereo(*args)
    ch = fine.choose_by_cheirality(sols, uvt, K)
    a = np.array(pairs, int).reshape(-1, 2)
    # the frame's geometry, for replaying the choice offline (docs/g2f.md, fourth round)
    raw = {"uv_template": uvt[a[:, 0]].tolist(), "uv_left": mL["uv"][inl][a[:, 0]].tolist(),
           "uv_right": mR["uv"][a[:, 1]].tolist(),
           "sols": [{k: np.asarray(v).tolist() for k, v in o.items()} for o in sols]}  # fmt: skip
    return {"sols": sols, "stereo": int(st), "stereo_free": int(st_free), "cheirality": int(ch),
            "inliers": int(inl.sum()),
            "right_pairs": len(pairs), "raw": raw}  # fmt: skip


def gross_view(state: WorkerState, s: dict) -> dict:
    """A g2f-stereo trial's scene, head and first stereo pair (the view the gross motion
    starts from): the world and head, K and the nominal extrinsics (R_s, T_s: what the
    system knows), the head's pose T_w_l (known), the images, the user's point of interest,
    and for the evaluator the box pose, the face's centre and normal and the true depth."""
    from camproj.sim import g2f_views as gv

    world = _world(state)
    world.set_objects(_stereo_scene(s))
    world.renderer.light = dict(gv.DEFAULT_LIGHT)
    head = gv.StereoHead(world, s["error_seed"],
                         stereo_error_scale=s.get("stereo_error_scale", 1.0))  # fmt: skip
    K = head.intrinsics.K
    R_s, T_s = _split(head.camera.T_l_r)  # the nominal extrinsics: what the system knows
    T_w_o = world.T_w_o(0)
    T_w_f = gv.face_T_w(T_w_o, s["face"])
    centre, n_face = T_w_f[:3, 3], T_w_f[:3, 2]
    h = np.array([np.cos(np.radians(s["heading_deg"])), np.sin(np.radians(s["heading_deg"]))])
    d = gv.direction(h, 0.0, s["elevation_deg"])  # upright: the face turned turn_deg from h
    T_w_l = gv.viewing_pose(centre, d, s["distance_m"])
    head.place(T_w_l)
    left, right = head.capture()
    poi = gv.user_poi_px(head.true_T_w_l(), K, centre)  # the user points at the face
    return {"world": world, "head": head, "K": K, "R_s": R_s, "T_s": T_s, "T_w_l": T_w_l,
            "left": left, "right": right, "poi": poi, "T_w_o": T_w_o, "centre": centre,
            "n_face": n_face, "depth": head.true_depth_left()}  # fmt: skip


def dense_vote(left: np.ndarray, right: np.ndarray, K: np.ndarray, R_s: np.ndarray,
               T_s: np.ndarray, poi: np.ndarray, T_w_l: np.ndarray, depth: np.ndarray,
               n_face: np.ndarray) -> dict:  # fmt: skip
    """The fifth round's vote (issue #16): the object cloud from dense block matching
    (:func:`camproj.g2f.stereo.dense_cloud`), voted with the plane threshold of its
    disparity error (``stereo.DENSE_DISPARITY_ERR_PX``), graded like the SIFT vote; the
    cloud's depth errors against the rendered depth. Keys prefixed ``dense_``."""
    from camproj.eval import g2f_studies as ev
    from camproj.g2f import normals, stereo

    t0 = time.perf_counter()
    cl = stereo.dense_cloud(left, right, K, K, R_s, T_s, poi)
    out: dict = {"dense_n_matches": int(cl["n_dense"]), "dense_n_cloud": int(len(cl["X_L_m"]))}
    if len(cl["X_L_m"]) < 5:
        out["dense_vote_correct"] = False
        return out
    vote = normals.vote_stereo_cloud(cl["X_L_m"], T_w_l, K[0, 0], float(np.linalg.norm(T_s)),
                                     stereo.DENSE_DISPARITY_ERR_PX)  # fmt: skip
    out["dense_vision_ms"] = 1e3 * (time.perf_counter() - t0)
    ti, _ = ev.true_prototype(vote["prototypes"], n_face)
    rel = ev.depth_relative_errors(cl["uv_L"][cl["keep"]], cl["X_L_m"][:, 2], depth)
    out.update(dense_voted=int(vote["index"]), dense_true_prototype=ti,
               dense_votes=vote["votes"].tolist(), dense_plane_threshold_m=vote["inlier_m"],
               dense_vote_correct=int(vote["index"]) == ti,
               dense_cloud_depth_rel_errors=[float(x) for x in rel if np.isfinite(x)])  # fmt: skip
    return out


def stereo_trial(state: WorkerState, spec: TrialSpec) -> dict:
    """One g2f-stereo trial (see the module docstring)."""
    from camproj.eval import g2f_studies as ev
    from camproj.g2f import normals, stereo
    from camproj.sim import g2f_views as gv
    from camproj.sim.g2f_rig import template_camera_pose

    s = spec.spec
    v = gross_view(state, s)
    world, head, K, R_s, T_s, T_w_l = (v[k] for k in ("world", "head", "K", "R_s", "T_s",
                                                       "T_w_l"))  # fmt: skip
    left, right, poi, depth = v["left"], v["right"], v["poi"], v["depth"]
    T_w_o, centre, n_face = v["T_w_o"], v["centre"], v["n_face"]
    rng = np.random.default_rng([s["error_seed"], 32])
    t0 = time.perf_counter()
    m = _stereo_matches(left, right, K, R_s, T_s)
    scores: dict = {"n_matches": len(m["uv_L"])}
    result: dict = {"poi_px": poi.tolist()}
    reason = None
    if len(m["uv_L"]) >= 2:
        z_L, _, ratio, res = stereo.stereo_depth(
            stereo.normalised(K, m["uv_L"]), stereo.normalised(K, m["uv_R"]), R_s, T_s
        )
        kept = stereo.depth_ratio_inliers(ratio, residual=res * K[0, 0]) & (z_L > 0)
        rel = ev.depth_relative_errors(m["uv_L"][kept], z_L[kept], depth)
        scores["depth_rel_errors"] = [float(x) for x in rel if np.isfinite(x)]
        scores["n_kept"] = int(kept.sum())
    if len(m["uv_L"]) >= 6:
        scores["mismatch"] = injected_mismatches(m["uv_L"], m["uv_R"], K, R_s, T_s, rng)
    cl = None
    if len(m["uv_L"]) >= 5:
        cl = stereo.object_cloud(m["uv_L"], m["uv_R"], K, K, R_s, T_s, poi)
    if cl is None or len(cl["X_L_m"]) < 5:
        reason = "fewer than 5 stereo points near the point of interest"
    else:
        uv_c = m["uv_L"][cl["keep"]]
        rel_c = ev.depth_relative_errors(uv_c, cl["X_L_m"][:, 2], depth)
        scores["cloud_depth_rel_errors"] = [float(x) for x in rel_c if np.isfinite(x)]
        # the head's pose (known)
        vote = normals.vote_stereo_cloud(cl["X_L_m"], T_w_l, K[0, 0], float(np.linalg.norm(T_s)))
        protos = vote["prototypes"]
        ti, t_ang = ev.true_prototype(protos, n_face)
        scores.update(
            n_cloud=int(len(cl["X_L_m"])), voted=int(vote["index"]), true_prototype=ti,
            true_to_prototype_deg=t_ang, votes=vote["votes"].tolist(),
            plane_threshold_m=vote["inlier_m"],
            vote_correct=int(vote["index"]) == ti,
            voted_to_true_normal_deg=ev.angle_deg(vote["normal"], n_face),
        )  # fmt: skip
        if not scores["vote_correct"]:
            reason = f"voted prototype {vote['index']}, true {ti}"
    scores["vision_ms"] = 1e3 * (time.perf_counter() - t0)
    scores.update(dense_vote(left, right, K, R_s, T_s, poi, T_w_l, depth, n_face))
    # the decomposition's choice near the template viewpoint
    T_w_cstar = T_w_o @ template_camera_pose(s["face"], STANDOFF_M)
    matcher = _ferns(state, world, head, s["label"], s["face"], T_w_cstar)
    frames = []
    for _ in range(s["frames"]):
        T = gv.perturbed_view(
            T_w_cstar, centre, float(rng.uniform(3, 15)), float(rng.uniform(0, 2 * np.pi)),
            float(rng.uniform(0.18, 0.28)), float(rng.uniform(-10, 10)),
            tuple(rng.uniform(-0.02, 0.02, 2)),
        )  # fmt: skip
        head.place(T)
        L, R = head.capture()
        fr = decomposition_frame(matcher, L, R, K, R_s, T_s)
        if "sols" in fr:
            tr = ev.true_decomposition(fr.pop("sols"), head.true_T_w_l(), T_w_cstar, n_face)
            fr["raw"].update(K=K.tolist(), R_s=R_s.tolist(), T_s=np.asarray(T_s).tolist())
            fr.update(n_solutions=len(tr["rotation_errors_deg"]), true=tr["index"],
                      relative_rotation_deg=tr["relative_rotation_deg"],
                      rotation_errors_deg=tr["rotation_errors_deg"],
                      stereo_right=fr["stereo"] == tr["index"],
                      stereo_free_right=fr["stereo_free"] == tr["index"],
                      cheirality_right=fr["cheirality"] == tr["index"])  # fmt: skip
        frames.append(fr)
    scores["decomposition"] = frames
    return {"success": reason is None, "failure_reason": reason, "scores": scores,
            "result": result}  # fmt: skip


def g2f_stereo_study(out: Path, repeats: int = 3, seed: int = 0, frames: int = 2,
                     stereo_error_scale: float = 1.0) -> Study:  # fmt: skip
    """``repeats`` trials per support, pose and distance (3: each upright prototype once);
    ``stereo_error_scale`` scales the injected stereo-extrinsic error (0: a diagnostic run
    without it)."""
    return Study("g2f-stereo", stereo_specs(repeats, seed, frames, stereo_error_scale),
                 stereo_trial, {"repeats": repeats, "seed": seed, "frames": frames,
                                "stereo_error_scale": stereo_error_scale})  # fmt: skip


# ---------------------------------------------------------------- g2f-recognition


def recognition_specs(objects: int, views: int, unknown: int, seed: int) -> list[TrialSpec]:
    specs = []
    plan = [(lab, v) for lab in range(objects) for v in range(views)]
    plan += [(100 + j, 0) for j in range(unknown)]
    for lab, v in plan:
        rng = np.random.default_rng([seed, 41, lab, v])
        i = lab + v
        pose = POSES[(lab // 3 + v) % 2]
        face = i % 4 if pose == "upright" else (0, 1, 3)[i % 3]
        spec = {
            "label": lab, "known": lab < objects, "support": SUPPORTS[i % 3], "pose": pose,
            "face": face, "yaw_deg": float(rng.uniform(-180, 180)),
            "tilt_deg": float(rng.uniform(3, 20)), "tilt_axis_rad": float(rng.uniform(0, 6.283)),
            "distance_m": float(rng.uniform(0.18, 0.30)), "roll_deg": float(rng.uniform(-10, 10)),
            "shift_m": rng.uniform(-0.02, 0.02, 2).tolist(),
            "sensors": SENSORS, "light_seed": int(seed * 100000 + 1000 * v + lab),
            "error_seed": int(seed * 100000 + 50000 + 1000 * v + lab),
        }  # fmt: skip
        key = f"obj{lab}-v{v}" if lab < objects else f"unknown{lab - 100}"
        specs.append(TrialSpec(key, spec["error_seed"], v, spec))
    return specs


def _recognition_scene(s: dict) -> list:
    """The query box (index 0) and a neighbour not in the database, 14 cm beside it,
    horizontally along the seen face (a side face: perpendicular to its normal; the top
    face of a lying box: along the face's x axis), so that it stands at the image's edge
    and never between the head and the face."""
    from camproj.sim.g2f_rig import G2FObject, G2FWorld, face_frame

    target = G2FObject(s["label"], s["support"], s["pose"], (0.0, 0.0), s["yaw_deg"])
    T_w_f = G2FWorld.object_T(None, target) @ face_frame(s["face"])
    n = T_w_f[:3, 2]
    along = np.cross(n, [0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else T_w_f[:3, 0]
    side = 0.14 * along[:2] / np.linalg.norm(along[:2])
    return [
        target,
        G2FObject(300 + s["label"], s["support"], "upright", tuple(side), s["yaw_deg"] + 90),
    ]


def _db(state: WorkerState) -> tuple:
    from camproj.app.g2f import load_db
    from camproj.g2f.recognition import TemplateDatabase
    from camproj.g2f.retrieval import FlatBoW

    def make() -> tuple:
        db, info = load_db(Path(state.context["db"]))
        bow = FlatBoW.load(Path(state.context["db"]) / "bow.npz")
        return db, TemplateDatabase(db.templates, bow), info

    return state.keep("g2f_dbs", make)


def recognition_query(state: WorkerState, spec: TrialSpec) -> dict:
    """The rendered view of one g2f-recognition trial and its query: the stereo segment's
    SIFT (``uv``, ``des``), the number of stereo points kept (``n_stereo_kept``), the SIFT +
    stereo matching time (``stereo_sift_ms``) and the truth (``true_label``, -1 for a box
    in no template; the evaluator's, never given to ``recognise``)."""
    from camproj.g2f import stereo
    from camproj.g2f.retrieval import segment_query
    from camproj.sim import g2f_views as gv
    from camproj.sim.g2f_rig import template_camera_pose

    s = spec.spec
    world = _world(state)
    world.set_objects(_recognition_scene(s))
    head = gv.StereoHead(world, s["error_seed"])
    K = head.intrinsics.K
    R_s, T_s = _split(head.camera.T_l_r)
    T_w_o = world.T_w_o(0)
    T_w_f = gv.face_T_w(T_w_o, s["face"])
    T_w_cstar = T_w_o @ template_camera_pose(s["face"], STANDOFF_M)
    head.place(gv.perturbed_view(T_w_cstar, T_w_f[:3, 3], s["tilt_deg"], s["tilt_axis_rad"],
                                 s["distance_m"], s["roll_deg"], tuple(s["shift_m"])))  # fmt: skip
    world.renderer.light = gv.random_light(np.random.default_rng([s["light_seed"], 42]))
    try:
        left, right = head.capture()
    finally:
        world.renderer.light = dict(gv.DEFAULT_LIGHT)
    t0 = time.perf_counter()
    m = _stereo_matches(left, right, K, R_s, T_s)
    sift_ms = 1e3 * (time.perf_counter() - t0)
    centre = np.array([K[0, 2], K[1, 2]])
    kept = np.zeros((0, 2))
    if len(m["uv_L"]) >= 5:
        cl = stereo.object_cloud(m["uv_L"], m["uv_R"], K, K, R_s, T_s, centre)
        kept = m["uv_L"][cl["keep"]]
    uv, des = segment_query(m["uv_all"], m["des_all"], kept)
    return {"uv": uv, "des": des, "n_stereo_kept": int(len(kept)), "stereo_sift_ms": sift_ms,
            "true_label": s["label"] if s["known"] else -1}  # fmt: skip


def recognition_trial(state: WorkerState, spec: TrialSpec) -> dict:
    """One g2f-recognition query (see the module docstring)."""
    from camproj.eval import g2f_studies as ev

    db, bow_db, info = _db(state)
    q = recognition_query(state, spec)
    uv, des, true_label = q["uv"], q["des"], q["true_label"]
    scores: dict = {"n_query": int(len(des)), "n_stereo_kept": q["n_stereo_kept"],
                    "stereo_sift_ms": q["stereo_sift_ms"]}  # fmt: skip
    for name, d in (("tree", db), ("bow", bow_db)):
        t0, c0 = time.perf_counter(), time.process_time()
        r = d.recognise(uv, des) if len(des) >= 2 else None
        ms, cpu_ms = 1e3 * (time.perf_counter() - t0), 1e3 * (time.process_time() - c0)
        if r is None:
            scores[name] = {"label": -1, "top5": [], "top5_labels": [], "inliers": [], "ms": ms,
                            "cpu_ms": cpu_ms,
                            "outcome": ev.recognition_outcome(-1, true_label)}  # fmt: skip
            continue
        labels = [int(db.templates[int(i)].label) for i in r["candidates"]]
        scores[name] = {
            "label": int(r["label"]), "top5": [int(i) for i in r["candidates"]],
            "top5_labels": labels, "inliers": np.asarray(r["candidate_inliers"]).tolist(),
            "ms": ms, "cpu_ms": cpu_ms,
            "outcome": ev.recognition_outcome(int(r["label"]), true_label),
            "top1_retrieved_right": bool(labels and labels[0] == true_label),
            "in_top5": bool(true_label in labels),
        }  # fmt: skip
    ok = scores["tree"]["outcome"] == "right"
    db_info = {k: info.get(k) for k in ("n_objects", "n_distractors", "n_templates",
                                         "n_descriptors", "tree_nodes", "render_and_sift_s",
                                         "tree_build_s", "k", "levels")}  # fmt: skip
    return {
        "success": ok, "failure_reason": None if ok else scores["tree"]["outcome"],
        "scores": scores,
        "result": {"true_label": true_label, "db": db_info | {"bow_build_s": state.context.get(
            "bow_build_s")}},
    }  # fmt: skip


def build_bow(db_dir: Path, seed: int, n_words: int = 1000) -> float:
    """``db_dir/bow.npz``: the flat bag of words over the database's templates; returns the
    build time (s)."""
    from camproj.app.g2f import load_db
    from camproj.g2f.retrieval import FlatBoW

    db, _ = load_db(db_dir)
    t0 = time.perf_counter()
    bow = FlatBoW.build([t.descriptors for t in db.templates], n_words=n_words, seed=seed)
    dt = time.perf_counter() - t0
    bow.save(db_dir / "bow.npz")
    meta = json.loads((db_dir / "db.json").read_text())
    meta["bow_build_s"], meta["bow_words"] = dt, n_words
    (db_dir / "db.json").write_text(json.dumps(meta, indent=1))
    return dt


def g2f_recognition_study(out: Path, objects: int = 50, distractors: int = 1000,
                          views: int = 2, unknown: int = 25, seed: int = 0,
                          words: int = 1000) -> Study:  # fmt: skip
    from camproj.app.g2f import DB_META, build_db

    db = Path(out) / "db"
    if not (db / DB_META).is_file():
        _labels()
        build_db(db, n_objects=objects, n_distractors=distractors, seed=seed)
    meta = json.loads((db / DB_META).read_text())
    if meta["n_objects"] != objects or meta["n_distractors"] != distractors:
        from camproj.errors import InputError

        raise InputError("--out", f"{db} holds {meta['n_objects']} objects and "
                         f"{meta['n_distractors']} distractors; use another folder")  # fmt: skip
    if not (db / "bow.npz").is_file():
        build_bow(db, seed, words)
        meta = json.loads((db / DB_META).read_text())
    ctx = {"db": str(db.resolve()), "objects": objects, "distractors": distractors,
           "views": views, "unknown": unknown, "seed": seed, "words": words,
           "bow_build_s": meta.get("bow_build_s")}  # fmt: skip
    return Study("g2f-recognition", recognition_specs(objects, views, unknown, seed),
                 recognition_trial, ctx)  # fmt: skip


# ---------------------------------------------------------------- the report's tables


def _verdict(value: float | None, goal: float, higher: bool, unit: str = " points",
             scale: float = 100.0) -> str:  # fmt: skip
    if value is None:
        return "not measured"
    ok = value >= goal if higher else value <= goal
    if ok:
        return "met"
    return f"missed by {scale * abs(value - goal):.1f}{unit}"


def _pct(a: int, n: int) -> str:
    return f"{a}/{n} ({100 * a / n:.1f} %)" if n else "0/0"


def _scores(r: dict) -> dict:
    s = r.get("scores")
    return json.loads(s) if isinstance(s, str) else (s or {})


def _spec(r: dict) -> dict:
    s = r.get("spec")
    return json.loads(s) if isinstance(s, str) else (s or {})


def g2f_stereo_md(rows: list[dict]) -> list[str]:
    """Depth error per distance, mismatch rejection, voting, decomposition choice, each
    against its goal."""
    lines = ["Eq. 3 depth of the stereo matches the depth-ratio filter keeps, against the "
             "rendered depth (silhouette-edge points left out):", "",
             "| distance | trials | points | median relative error | p90 | object-cloud points "
             "| their median |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    by_d: dict = {}
    for r in rows:
        by_d.setdefault(_spec(r).get("distance_m"), []).append(_scores(r))
    worst = None
    for d in sorted(k for k in by_d if k is not None):
        e = np.concatenate([np.asarray(s.get("depth_rel_errors", []), float) for s in by_d[d]])
        c = np.concatenate([np.asarray(s.get("cloud_depth_rel_errors", []), float)
                            for s in by_d[d]])  # fmt: skip
        med = float(np.median(e)) if e.size else None
        if med is not None:
            worst = med if worst is None else max(worst, med)
        lines.append(
            f"| {d:.1f} m | {len(by_d[d])} | {e.size} | "
            f"{'-' if med is None else f'{100 * med:.2f} %'} | "
            f"{'-' if not e.size else f'{100 * np.percentile(e, 90):.2f} %'} | {c.size} | "
            f"{'-' if not c.size else f'{100 * np.median(c):.2f} %'} |"
        )
    lines += ["", f"Depth goal (median <= 2 % at every distance of 0.4-1.2 m): worst median "
              f"{'-' if worst is None else f'{100 * worst:.2f} %'}: "
              f"{_verdict(worst, GOAL_DEPTH, False, ' points')}.", ""]  # fmt: skip
    mm = [s["mismatch"] for s in map(_scores, rows) if "mismatch" in s]
    inj = sum(x["injected"] for x in mm)
    ra = sum(x["rejected_ratio"] for x in mm)
    rb = sum(x["rejected_ratio_residual"] for x in mm)
    gen, gk = sum(x["genuine"] for x in mm), sum(x["genuine_kept"] for x in mm)
    rate = rb / inj if inj else None
    lines += ["| injected re-pairings | rejected by the ratio alone | by ratio + Eq. 3 residual "
              "| genuine matches kept | goal |", "|---|---|---|---|---|",
              f"| {inj} ({len(mm)} trials) | {_pct(ra, inj)} | {_pct(rb, inj)} | {_pct(gk, gen)} "
              f"| >= 95 %: {_verdict(rate, GOAL_REJECT, True)} |", ""]  # fmt: skip
    voted = [s for s in map(_scores, rows) if "voted" in s]
    lines += ["| pose | true prototype | voted right | trials without a cloud |",
              "|---|---|---|---|"]  # fmt: skip
    for pose in POSES:
        pr = [r for r in rows if _spec(r).get("pose") == pose]
        ps = [_scores(r) for r in pr]
        for ti in sorted({s["true_prototype"] for s in ps if "voted" in s}):
            sel = [s for s in ps if s.get("true_prototype") == ti]
            right = sum(s["vote_correct"] for s in sel)
            lines.append(f"| {pose} | n{ti + 1} | {_pct(right, len(sel))} | |")
        lines.append(f"| {pose} | all | "
                     f"{_pct(sum(bool(s.get('vote_correct')) for s in ps), len(ps))} | "
                     f"{sum('voted' not in s for s in ps)} |")  # fmt: skip
    per_d = []
    for d in sorted({_spec(r).get("distance_m") for r in rows} - {None}):
        ds = [_scores(r) for r in rows if _spec(r).get("distance_m") == d]
        per_d.append(f"{d:.1f} m {sum(bool(s.get('vote_correct')) for s in ds)}/{len(ds)}")
    lines += ["", f"Voted right by distance: {', '.join(per_d)}."]
    ok = sum(s["vote_correct"] for s in voted)
    n = len(rows)
    vr = ok / n if n else None
    lines += ["", f"Normal voting on the SIFT cloud (the seed's matching): right prototype in "
              f"{_pct(ok, n)} of the trials (a trial without 5 cloud points counts as wrong; "
              f"{_pct(ok, len(voted))} of those voted); goal >= 95 %: "
              f"{_verdict(vr, GOAL_VOTE, True)}.", ""]  # fmt: skip
    dense = [_scores(r) for r in rows if "dense_vote_correct" in _scores(r)]
    if dense:
        dk = sum(bool(s["dense_vote_correct"]) for s in dense)
        dd = []
        for d in sorted({_spec(r).get("distance_m") for r in rows} - {None}):
            ds = [_scores(r) for r in rows if _spec(r).get("distance_m") == d]
            e = np.concatenate([np.asarray(s.get("dense_cloud_depth_rel_errors", []), float)
                                for s in ds])  # fmt: skip
            dd.append(
                f"{d:.1f} m {sum(bool(s.get('dense_vote_correct')) for s in ds)}/{len(ds)}"
                f" (cloud {int(np.median([s.get('dense_n_cloud', 0) for s in ds]))} points,"
                f" depth median {'-' if not e.size else f'{100 * np.median(e):.2f} %'})"
            )
        ms = [s["dense_vision_ms"] for s in dense if "dense_vision_ms" in s]
        lines += [f"Normal voting on the dense block-matching cloud (round 5, "
                  f"`stereo.dense_cloud`): right prototype in {_pct(dk, len(dense))}; goal >= 95 "
                  f"%: {_verdict(dk / len(dense), GOAL_VOTE, True)}. By distance: "
                  f"{', '.join(dd)}. Dense matching + cloud + vote: median "
                  f"{np.median(ms) if ms else float('nan'):.1f} ms.", ""]  # fmt: skip
    fr = [f for s in map(_scores, rows) for f in s.get("decomposition", [])]
    got = [f for f in fr if "true" in f]
    two = [f for f in got if f["n_solutions"] >= 2]
    st = sum(bool(f["stereo_right"]) for f in two)
    sf = [bool(f["stereo_free_right"]) for f in two if "stereo_free_right" in f]
    ch = sum(bool(f["cheirality_right"]) for f in two)
    reasons: dict = {}
    for f in fr:
        if "reason" in f:
            reasons[f["reason"]] = reasons.get(f["reason"], 0) + 1
    sr = st / len(two) if two else None

    def chosen_err(key: str) -> str:
        e = [f["rotation_errors_deg"][f[key]] for f in two if f[key] >= 0]
        return f"{np.median(e):.1f}°" if e else "-"

    lines += ["| frames | with a homography | two or more candidates | stereo third view right "
              "| cheirality alone right | goal |", "|---|---|---|---|---|---|",
              f"| {len(fr)} | {len(got)} | {len(two)} | {_pct(st, len(two))} | {_pct(ch, len(two))}"
              f" | >= 99 %: {_verdict(sr, GOAL_DECOMP, True)} |", "",
              (f"Round 4's stereo choice (the plane's 1/d fitted, d* not used) on the same "
               f"frames: {_pct(sum(sf), len(sf))}. " if sf else "") +
              f"Frames without a homography: {reasons or 'none'}. Rotation error of the chosen "
              f"solution against the true relative rotation, median: stereo {chosen_err('stereo')}"
              f", cheirality {chosen_err('cheirality')}.", ""]  # fmt: skip
    fails: dict = {}
    for r in rows:
        if not r["success"]:
            k = str(r.get("failure_reason"))
            k = k if k.startswith(("fewer", "error")) else "voted the wrong prototype"
            fails[k] = fails.get(k, 0) + 1
    return lines + [f"Failures: {fails or 'none'}."]


def g2f_recognition_md(rows: list[dict]) -> list[str]:
    """Tree and flat bag of words on the same queries, against the goals."""
    known = [r for r in rows if _spec(r).get("known")]
    unk = [r for r in rows if not _spec(r).get("known")]
    db = next((r["result"].get("db") for r in rows if isinstance(r.get("result"), dict)), None)
    lines = []
    if db:
        lines += [f"Database: {db['n_objects']} objects x 4 rendered faces + "
                  f"{db['n_distractors']} generated distractors = {db['n_templates']} templates, "
                  f"{db['n_descriptors']} SIFT descriptors; tree k = {db['k']}, L = {db['levels']}"
                  f", {db['tree_nodes']} nodes; rendering + SIFT {db['render_and_sift_s']:.1f} s, "
                  f"tree {db['tree_build_s']:.1f} s, flat BoW (1000 words) "
                  f"{db.get('bow_build_s') or 0:.1f} s.", ""]  # fmt: skip
    lines += ["| | vocabulary tree + top-5 RANSAC | flat BoW + top-5 RANSAC | goal |",
              "|---|---|---|---|"]  # fmt: skip
    cells: dict = {}
    for name in ("tree", "bow"):
        ks = [_scores(r)[name] for r in known]
        us = [_scores(r)[name] for r in unk]
        right = sum(s["outcome"] == "right" for s in ks)
        ms = [s["ms"] for s in ks + us]
        cells[name] = {
            "top1": right / len(ks) if ks else None,
            "right": _pct(right, len(ks)),
            "retrieved": _pct(sum(bool(s.get("top1_retrieved_right")) for s in ks), len(ks)),
            "top5": _pct(sum(bool(s.get("in_top5")) for s in ks), len(ks)),
            "wrong": _pct(sum(s["outcome"] == "wrong" for s in ks), len(ks)),
            "fp_rate": sum(s["outcome"] == "false_positive" for s in us) / len(us) if us else None,
            "fp": _pct(sum(s["outcome"] == "false_positive" for s in us), len(us)),
            "ms": float(np.median(ms)) if ms else None,
            "p95": float(np.percentile(ms, 95)) if ms else None,
            "cpu": float(np.median([s.get("cpu_ms", np.nan) for s in ks + us])) if ms else None,
            "split": " / ".join(f"{np.median([s['ms'] for s in g]):.1f}" if g else "-"
                                for g in (ks, us)),
        }  # fmt: skip
    t, b = cells["tree"], cells["bow"]
    ahead = t["top1"] is not None and b["top1"] is not None and (
        t["top1"] > b["top1"] or (t["top1"] == b["top1"] and t["ms"] < b["ms"]))  # fmt: skip
    lines += [
        f"| known queries: right label (top-1) | {t['right']} | {b['right']} | >= 95 %: "
        f"{_verdict(t['top1'], GOAL_TOP1, True)} |",
        f"| retrieval alone: first candidate right | {t['retrieved']} | {b['retrieved']} | |",
        f"| right object among the top 5 | {t['top5']} | {b['top5']} | |",
        f"| known queries given another object's label | {t['wrong']} | {b['wrong']} | |",
        f"| unknown objects: false positives | {t['fp']} | {b['fp']} | <= 1 %: "
        f"{_verdict(t['fp_rate'], GOAL_FP, False)} |",
        f"| ms per query, median (retrieval + verification) | {t['ms']:.1f} | {b['ms']:.1f} | "
        f"<= 50 ms: {_verdict(t['ms'], GOAL_MS, False, ' ms', 1.0)} |",
        f"| ms per query, p95 | {t['p95']:.1f} | {b['p95']:.1f} | |",
        f"| ms per query, median, known / unknown objects | {t['split']} | {b['split']} | |",
        f"| CPU ms per query, median (the process's time: less hostage to the box's load) | "
        f"{t['cpu']:.1f} | {b['cpu']:.1f} | |",
        "", f"Ahead of the flat bag of words (higher top-1, or equal and faster): "
        f"{'yes' if ahead else 'no'}. SIFT on both images and the stereo segment: median "
        f"{np.median([_scores(r)['stereo_sift_ms'] for r in rows]):.1f} ms per query, not "
        "counted above (the pick has them from the gross motion's last frame).",
    ]  # fmt: skip
    return lines
