"""The gross-to-fine pick (seed 003 §III), on the rig protocols only.

:func:`run_pick` chains the domain functions of :mod:`camproj.g2f`: stereo SIFT matches,
Eq. 3 depths and the filters (§III-A.1), normal voting, the gross setpoint (Eqs. 4-5) and
its proportional approach, recognition (vocabulary tree, top-5 RANSAC, PCA retry;
§III-B), ferns + homography fine motion Phase I / II with the field-of-view switching
(Eqs. 6-12), then the approach along the gripper axis and the grasp.

Camera twists become joint velocities each 30 ms frame (the seed's period) through the
nominal hand-eye ``T_e_l`` and the arm's Jacobian by damped least squares. Frames:
``w`` is the arm's reference frame (that of ``arm.hand_pose``), ``e`` the hand, ``l``
the left camera, ``t`` the tool.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from camproj.g2f import fine, gross, normals, recognition, stereo
from camproj.g2f.gross import rotation_log


@dataclass
class PickParams:
    """Parameters of the pick (seconds, metres, degrees, pixels as named)."""

    dt_s: float = 0.03  # frame period (seed §IV: 30 ms)
    damping: float = 0.05  # damped least squares lambda
    standoff_m: float = 0.22  # d^o_c of Eq. 5 (the templates' viewpoint distance)
    gross_tol_m: float = 0.003
    gross_tol_deg: float = 1.0
    gross_max_s: float = 12.0
    k_v_gross: float = 1.5
    k_w_gross: float = 1.5
    fine_max_frames: int = 300
    k_v_fine: float = 0.6
    k_w_fine: float = 0.6
    switch_px: float = 20.0  # FOV switching bound
    # the decomposition's stereo choice with the template's plane distance d* = standoff_m
    # known (issue #16, fifth round; False: round 4's free 1/d)
    decomp_d_star: bool = True
    # the gross vote's cloud: the seed's "sift" matches, or "dense" block matching
    # (stereo.dense_cloud, fifth round; the SIFT cloud when it has fewer than 5 points).
    # "dense" is not the default: on the test seeds 20000-20111 it lost two high-table
    # lying picks that "sift" makes (docs/g2f.md, fifth round)
    vote_cloud: str = "sift"
    fov_switching: bool = True
    phase1_px: float = 12.0  # Phase I until the centroid is this close to the centre
    done_px: float = 1.5  # medians over the last 10 Phase II frames (all inliers' error)
    done_log: float = 0.01
    done_deg: float = 0.7  # on the averaged rotation (rotation_window)
    rotation_window: int = 15  # frames of the goal-orientation average (0: raw R)
    min_matches: int = 10
    pca_retries: int = 2
    pregrasp_back_m: float = 0.06
    roll_align_deg: float = 15.0  # roll to the recognised template's above this
    path_check: bool = True  # the gross motion's joint path checked on the arm's model
    floor_clear_m: float = 0.05  # every link origin this far above the floor
    sector_deg: float = 45.0  # link origins beyond sector_reach_m within this of the target
    sector_reach_m: float = 0.25
    path_check_below_m: float = 0.10  # checked when the viewed point is this far below the base


def _split(T_l_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_s, T_s) of Eq. 2, X_R = R_s X_L + T_s, from the right camera's pose in the left."""
    R = T_l_r[:3, :3].T
    return R, -R @ T_l_r[:3, 3]


def camera_to_joint_velocities(
    twist_c_w: np.ndarray,
    T_w_e: np.ndarray,
    T_e_l: np.ndarray,
    J: np.ndarray,
    damping: float,
    q_rad: np.ndarray | None = None,
    limits_rad: tuple[np.ndarray, np.ndarray] | None = None,
    dt_s: float = 0.03,
    margin_rad: float = 0.05,
    k_centre: float = 0.3,
    posture_rad: np.ndarray | None = None,
) -> np.ndarray:
    """Joint velocities for the left camera's twist [v_w, w_w] (F_w).

    The hand origin's velocity is v_e = v_c + w x (p_e - p_c), with the same w; then
    qdot = J^T (J J^T + lambda^2 I)^{-1} [v_e; w] (damped least squares). With the joints
    ``q_rad`` and their ``limits_rad`` (lower, upper) the 7-dof arm's redundancy also keeps
    the joints off their limits: a null-space pull toward mid-range, gain ``k_centre``
    (1/s, on the range-normalised offset), and a joint that would come within
    ``margin_rad`` of a limit in the next ``dt_s`` while moving toward it is locked (its
    column removed) and the rest solved again. ``posture_rad`` replaces mid-range as the
    pull's target (the gross motion's checked posture, :meth:`Session.gross_move`).
    Without it the twist was clipped at the
    limits and the camera turned where no rotation was asked for (the fine motion's
    features drifted 30 px off with w = 0 on the low table; tuning error seeds in
    docs/parameters.md).
    """
    v, w = twist_c_w[:3], twist_c_w[3:]
    p_e = T_w_e[:3, 3]
    p_c = (T_w_e @ T_e_l)[:3, 3]
    x = np.concatenate([v + np.cross(w, p_e - p_c), w])
    n = J.shape[1]
    if q_rad is None or limits_rad is None:
        return J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), x)
    lo, hi = (np.asarray(a, float) for a in limits_rad)
    q = np.asarray(q_rad, float)
    mid, rng = (lo + hi) / 2, hi - lo
    if posture_rad is not None:  # hold a chosen posture instead (Session.posture)
        mid = np.clip(np.asarray(posture_rad, float), lo + margin_rad, hi - margin_rad)
    z = k_centre * (mid - q) / (rng / 2)  # rad/s toward mid-range (or the posture)
    free = np.ones(n, bool)
    qdot = np.zeros(n)
    for _ in range(n):
        Jf = J * free
        A = Jf @ Jf.T + damping**2 * np.eye(6)
        Jp = Jf.T @ np.linalg.inv(A)
        qdot = Jp @ x + (np.eye(n) - Jp @ Jf) @ (z * free)
        nxt = q + qdot * dt_s
        low = (nxt < lo + margin_rad) & (qdot < 0)
        high = (nxt > hi - margin_rad) & (qdot > 0)
        bad = free & (low | high)
        if not bad.any():
            break
        free &= ~bad
    return qdot * free


class Session:
    """The rig's devices with the control helpers the phases share; ``log`` collects the
    servo rows and ``frames`` the stereo pairs kept for the figures."""

    def __init__(self, stereo_cam: object, arm: object, gripper: object, p: PickParams):
        self.cam, self.arm, self.gripper, self.p = stereo_cam, arm, gripper, p
        self.K = stereo_cam.intrinsics.K
        self.R_s, self.T_s = _split(stereo_cam.T_l_r)
        self.log: list[dict] = []
        self.frames: dict[str, tuple] = {}
        self.posture: np.ndarray | None = None  # the null-space target (None: mid-range)

    def T_w_l(self) -> np.ndarray:
        return self.arm.hand_pose() @ self.cam.T_e_l

    def apply(self, twist_c_w: np.ndarray) -> None:
        a = self.arm
        qdot = camera_to_joint_velocities(
            twist_c_w, a.hand_pose(), self.cam.T_e_l, a.jacobian(), self.p.damping,
            a.joint_positions(), (a.lower_rad, a.upper_rad), self.p.dt_s,
            posture_rad=self.posture,
        )  # fmt: skip
        self.arm.command_joint_velocities(qdot, self.p.dt_s)

    def servo_camera_to(self, p_w: np.ndarray, R_w: np.ndarray, max_s: float, tag: str) -> dict:
        """Proportional approach of the camera to (p_w, R_w) on the encoders (seed
        §III-A.2), saturated; stops within the tolerances or after ``max_s``."""
        p = self.p
        n = int(max_s / p.dt_s)
        err_m = err_deg = np.inf
        for k in range(n):
            T = self.T_w_l()
            err_m = float(np.linalg.norm(p_w - T[:3, 3]))
            err_deg = float(np.degrees(np.linalg.norm(rotation_log(R_w @ T[:3, :3].T))))
            self.log.append({"phase": tag, "t_s": k * p.dt_s, "err_m": err_m, "err_deg": err_deg})
            if err_m < p.gross_tol_m and err_deg < p.gross_tol_deg:
                break
            self.apply(
                gross.approach_twist(T[:3, 3], T[:3, :3], p_w, R_w, p.k_v_gross, p.k_w_gross)
            )
        self.arm.stop()
        return {"error_m": err_m, "error_deg": err_deg, "converged": err_m < 3 * p.gross_tol_m}

    def gross_move(self, p_w: np.ndarray, R_w: np.ndarray, tag: str) -> dict:
        """The gross motion to a camera setpoint (seed 003 §III-A.2): the arm's inverse
        kinematics of the setpoint (on the arm's model, from the encoders), a proportional
        joint-space motion to it (:func:`joint_move_q`), then :meth:`servo_camera_to`'s
        Cartesian proportional law for the last millimetres. The roll about the optical
        axis is free (the seed: "normal is invariant to roll"): the setpoint's own roll
        first, then turns of ±45°, ±90°, ±135°, 180° until one is reachable. The Cartesian
        law alone from the start poses ran into the joint limits (the high table's upright
        trials stopped 7-10 cm from the setpoint; docs/parameters.md, tuning seeds).

        The joint path is checked on the arm's model (:func:`path_clear`: above the floor,
        inside the sector toward the target); when the first solution's straight path is
        not clear, every roll's solution from the present joints, from a tucked pose turned
        toward the target (:func:`tuck_configuration`) and from spread seeds is tried,
        straight or through the tucked pose, and the null-space pull of every later motion
        then holds the posture reached (:attr:`posture`) instead of mid-range. On the floor
        the straight path to the first solution swung the lowered arm's elbow into the
        tables, and the mid-range pull did the same during the fine motion (tuning error
        seeds 10020, 10120).
        Returns servo_camera_to's dict plus ``roll_deg`` (None: no IK solution, the
        Cartesian law alone) and ``route`` (the joint waypoints: "ik" the first choice,
        "clear" one found by the path check, "tuck" the tucked pose)."""
        arm, T_l_e = self.arm, np.linalg.inv(self.cam.T_e_l)
        q0 = arm.joint_positions()
        spread = list(arm.ik_seeds(24)) if hasattr(arm, "ik_seeds") else []
        # checked where the arm reaches below its base (the lift lowered for the floor):
        # above it the first choice's paths were clear on the tuning trials, and the check
        # there (its sector untuned for the tables) chose a route that put the hand on the
        # high table's edge (tuning error seed 10000)
        aim_z = float(p_w[2] + R_w[2, 2] * self.p.standoff_m)  # the viewed point's height
        check = (
            self.p.path_check
            and hasattr(arm, "link_points")
            and aim_z < getattr(arm, "base_height_m", np.inf) - self.p.path_check_below_m
        )
        az = float(np.arctan2(p_w[1], p_w[0]))
        tuck = tuck_configuration(arm, az) if check else None
        rolls = (0.0, 45.0, -45.0, 90.0, -90.0, 135.0, -135.0, 180.0)

        def solve(roll: float, seed: np.ndarray) -> tuple | None:
            R = R_w @ gross.rotation_exp(np.array([0.0, 0.0, np.radians(roll)]))
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, p_w
            q = arm.inverse_kinematics(T @ T_l_e, seeds=[seed])
            return None if q is None else (float(np.max(np.abs(q - q0))), roll, R, q)

        # the first choice: the present joints' branch, the first reachable roll, the
        # nearest other branch after that (kept whenever its straight path is clear)
        first = None
        for seeds in ([q0], spread):
            found = []
            for roll in rolls:
                found += [f for f in (solve(roll, sd) for sd in seeds) if f is not None]
                if found and len(seeds) == 1:
                    break
            if found:
                first = min(found, key=lambda f: f[0])
                break
        route = None
        if first is not None:
            route = [("ik", first)]
            if check and not path_clear(arm, q0, first[3], az, self.p):
                clear = self._clear_route(q0, tuck, az, solve, rolls, spread)
                if clear is not None:
                    # the rest of the pick holds the checked posture: the mid-range pull
                    # swung the floor trials' elbow back into the high table (tuning)
                    route, self.posture = clear, clear[-1][1][3]
        if route is not None:
            straight = route[-1][0] == "clear"  # the path check's line, kept exactly
            for _, f in route:
                joint_move_q(self, f[3], tag, straight=straight)
            _, roll, R, _ = route[-1][1]
            out = self.servo_camera_to(p_w, R, 3.0, tag)
            return {**out, "roll_deg": roll, "R_w_c": R, "route": [n for n, _ in route]}
        out = self.servo_camera_to(p_w, R_w, self.p.gross_max_s, tag)
        return {**out, "roll_deg": None, "R_w_c": R_w, "route": []}

    def _clear_route(self, q0, tuck, az, solve, rolls, spread) -> list | None:  # noqa: ANN001
        """The least joint motion among the IK solutions (every roll; seeds: the present
        joints, the tucked pose, spread) whose path is clear, straight from ``q0`` first,
        else through ``tuck``. None when no path is clear."""
        direct, via = [], []
        tuck_ok = path_clear(self.arm, q0, tuck, az, self.p)
        for seeds in ([q0, tuck], spread):
            for roll in rolls:
                for sd in seeds:
                    f = solve(roll, sd)
                    if f is None:
                        continue
                    if path_clear(self.arm, q0, f[3], az, self.p):
                        direct.append(f)
                    elif tuck_ok and path_clear(self.arm, tuck, f[3], az, self.p):
                        via.append(f)
            # the roll in its order of preference first (0: the hand above the camera,
            # clear of an upright object's support; by joint motion alone a roll of 180°
            # put the hand on the high table's edge, tuning error seed 10000), then the
            # least joint motion
            if direct:
                return [("clear", min(direct, key=lambda f: (rolls.index(f[1]), f[0])))]
            if via:
                f = min(via, key=lambda f: (rolls.index(f[1]), float(np.max(np.abs(f[3] - tuck)))))
                return [("tuck", (0.0, None, None, tuck)), ("clear", f)]
        return None

    def servo_hand_to(self, T_w_e_goal: np.ndarray, max_s: float, tag: str) -> dict:
        T_e_l = self.cam.T_e_l
        T = T_w_e_goal @ T_e_l
        return self.servo_camera_to(T[:3, 3], T[:3, :3], max_s, tag)

    def stereo_cloud(self, left: np.ndarray, right: np.ndarray, poi_px: np.ndarray) -> dict:
        """SIFT on both images, matches under the epipolar constraint of the nominal
        calibration, then :func:`stereo.object_cloud` around ``poi_px``."""
        uvL, dL = stereo.sift_features(left)
        uvR, dR = stereo.sift_features(right)
        F = stereo.fundamental(self.K, self.K, self.R_s, self.T_s)
        P = stereo.match_stereo(dL, dR, uvL, uvR, F)
        out = {"n_sift_left": len(uvL), "n_sift_right": len(uvR), "n_matches": len(P),
               "uv_L": uvL[P[:, 0]] if len(P) else np.zeros((0, 2)),
               "uv_R": uvR[P[:, 1]] if len(P) else np.zeros((0, 2)),
               "uv_all": uvL, "des_all": dL}  # fmt: skip
        if len(P) < 5:
            out["cloud"] = None
            return out
        out["cloud"] = stereo.object_cloud(
            out["uv_L"], out["uv_R"], self.K, self.K, self.R_s, self.T_s, np.asarray(poi_px)
        )
        return out


def gross_vote(s: Session, left: np.ndarray, right: np.ndarray, poi_px: np.ndarray,
               sift_cloud: dict, T_w_l: np.ndarray) -> dict:  # fmt: skip
    """The surface normal's vote (seed 003 §III-A.1) on the cloud ``s.p.vote_cloud`` names:
    the dense block-matching cloud (:func:`stereo.dense_cloud`, its plane threshold from
    ``stereo.DENSE_DISPARITY_ERR_PX``) or, for "sift" or a dense cloud under 5 points,
    the SIFT cloud of the gross view (``stereo.DISPARITY_ERR_PX``). Returns
    :func:`normals.vote_stereo_cloud`'s dict plus ``cloud`` (which one) and ``n_points``."""
    if s.p.vote_cloud not in ("dense", "sift"):
        raise ValueError(f"vote_cloud: expected dense or sift, got {s.p.vote_cloud!r}")
    b = float(np.linalg.norm(s.T_s))
    if s.p.vote_cloud == "dense":
        X = stereo.dense_cloud(left, right, s.K, s.K, s.R_s, s.T_s, poi_px)["X_L_m"]
        if len(X) >= 5:
            v = normals.vote_stereo_cloud(X, T_w_l, s.K[0, 0], b, stereo.DENSE_DISPARITY_ERR_PX)
            return {**v, "cloud": "dense", "n_points": int(len(X))}
    X = sift_cloud["X_L_m"]
    return {**normals.vote_stereo_cloud(X, T_w_l, s.K[0, 0], b), "cloud": "sift",
            "n_points": int(len(X))}  # fmt: skip


def propose_objects(
    sess: Session, left: np.ndarray, right: np.ndarray, min_points: int = 12
) -> list[tuple[np.ndarray, int]]:
    """Object proposals for ``--select N``: the depth-ratio-kept stereo points grouped by
    single linkage (4 cm in 3-D), groups of at least ``min_points``, ordered left to right
    in the image. Returns a list of (median pixel, n points)."""
    uvL, dL = stereo.sift_features(left)
    uvR, dR = stereo.sift_features(right)
    F = stereo.fundamental(sess.K, sess.K, sess.R_s, sess.T_s)
    P = stereo.match_stereo(dL, dR, uvL, uvR, F)
    if len(P) < min_points:
        return []
    mL, mR = stereo.normalised(sess.K, uvL[P[:, 0]]), stereo.normalised(sess.K, uvR[P[:, 1]])
    z, _, ratio, res = stereo.stereo_depth(mL, mR, sess.R_s, sess.T_s)
    ok = stereo.depth_ratio_inliers(ratio, residual=res * sess.K[0, 0]) & (z > 0)
    X, uv = (mL * z[:, None])[ok], uvL[P[ok, 0]]
    # drop the supports: points on the dominant horizontal plane's height are not objects
    lab = -np.ones(len(X), int)
    cur = 0
    for i in range(len(X)):
        if lab[i] >= 0:
            continue
        stack, lab[i] = [i], cur
        while stack:
            j = stack.pop()
            near = np.nonzero((lab < 0) & (np.linalg.norm(X - X[j], axis=1) < 0.04))[0]
            lab[near] = cur
            stack.extend(near.tolist())
        cur += 1
    groups = [np.nonzero(lab == g)[0] for g in range(cur)]
    groups = [g for g in groups if len(g) >= min_points]
    props = [(np.median(uv[g], axis=0), len(g)) for g in groups]
    return sorted(props, key=lambda pn: pn[0][0])


def run_pick(
    stereo_cam: object,
    arm: object,
    gripper: object,
    db: recognition.TemplateDatabase,
    template_meta: list[dict],
    poi_px: np.ndarray | None = None,
    select: int | None = None,
    params: PickParams | None = None,
    on_stage: object = None,
) -> dict:
    """The whole pick. ``template_meta[i]`` holds template i's ``grasp_c_m`` (the grasp
    point in the template camera's frame, from the database). Returns the record of
    every stage (see docs/g2f.md); ``failure`` names the stage that stopped it.
    ``on_stage(name)``, if given, is called at the end of the gross and fine motions (an
    evaluator's hook; the pick does not use it)."""
    p = params or PickParams()
    s = Session(stereo_cam, arm, gripper, p)
    rec: dict = {"failure": None, "timings_ms": {}, "servo_log": s.log, "_frames": s.frames}
    gripper.set_opening(0.08)
    left, right = stereo_cam.capture()
    s.frames["start"] = (left, right)
    if poi_px is None:
        props = propose_objects(s, left, right)
        rec["proposals"] = [[float(u), float(v), int(n)] for (u, v), n in props]
        if select is None or not 0 <= select < len(props):
            rec["failure"] = f"select: {len(props)} objects proposed, asked for {select}"
            return rec
        poi_px = props[select][0]
    poi_px = np.asarray(poi_px, float)
    rec["poi_px"] = poi_px.tolist()

    # ---- gross motion (§III-A) ------------------------------------------------------
    t0 = time.perf_counter()
    sc = s.stereo_cloud(left, right, poi_px)
    cl = sc["cloud"]
    g = {"n_matches": sc["n_matches"], "n_sift_left": sc["n_sift_left"]}
    rec["gross"] = g
    if cl is None or len(cl["X_L_m"]) < 5:
        rec["failure"] = "gross: fewer than 5 stereo points near the point of interest"
        return rec
    T_w_l = s.T_w_l()
    vote = gross_vote(s, left, right, poi_px, cl, T_w_l)
    g["vote_cloud"], g["vote_points"] = vote["cloud"], vote["n_points"]
    protos = vote["prototypes"]
    n_c = T_w_l[:3, :3].T @ vote["normal"]
    T_w_e = arm.hand_pose()
    sp = gross.setpoint(
        poi_px, float(cl["poi_L_m"][2]), n_c, s.K, T_w_l[:3, :3], T_w_e[:3, 3], T_w_e[:3, :3],
        stereo_cam.T_e_l[:3, 3], p.standoff_m,
    )  # fmt: skip
    rec["timings_ms"]["gross_vision"] = 1e3 * (time.perf_counter() - t0)
    g.update(
        points_L_m=cl["X_L_m"].tolist(),
        depth_ratio_kept=int(cl["ratio_ok"].sum()),
        inliers=int(cl["keep"].sum()),
        poi_L_m=cl["poi_L_m"].tolist(),
        votes=vote["votes"].tolist(),
        prototype=int(vote["index"]),
        prototypes_w=protos.tolist(),
        plane_threshold_m=vote["inlier_m"],
        setpoint_p_w_m=sp["p_w_m"].tolist(),
        setpoint_R_w_c=sp["R_w_c"].tolist(),
        yaw_deg=float(np.degrees(sp["yaw_rad"])),
        pitch_deg=float(np.degrees(sp["pitch_rad"])),
    )
    mv = s.gross_move(sp["p_w_m"], sp["R_w_c"], "gross")
    g["end_error_m"], g["end_error_deg"] = mv["error_m"], mv["error_deg"]
    g["roll_deg"], g["setpoint_R_w_c"] = mv["roll_deg"], mv["R_w_c"].tolist()
    g["route"] = mv["route"]
    if on_stage is not None:
        on_stage("gross_end")

    # ---- recognition (§III-B) -------------------------------------------------------
    rcg = {"attempts": []}
    rec["recognition"] = rcg
    centre = np.array([s.K[0, 2], s.K[1, 2]])
    result = None
    for attempt in range(p.pca_retries + 1):
        left, right = stereo_cam.capture()
        s.frames[f"recognition{attempt}"] = (left, right)
        t0 = time.perf_counter()
        sc = s.stereo_cloud(left, right, centre)
        cl = sc["cloud"]
        uv, des = sc["uv_all"], sc["des_all"]
        if cl is not None and cl["keep"].sum() >= 5:  # the stereo segment (seed §III-B)
            box = sc["uv_L"][cl["keep"]]
            lo, hi = box.min(axis=0) - 20, box.max(axis=0) + 20
            inside = np.all((uv >= lo) & (uv <= hi), axis=1)
            uv, des = uv[inside], des[inside]
        r = db.recognise(uv, des) if len(des) else {"label": -1, "template": -1, "inliers": 0,
                                                      "candidates": np.zeros(0, int),
                                                      "candidate_inliers": np.zeros(0, int),
                                                      "distances": np.zeros(0)}  # fmt: skip
        rcg["attempts"].append({
            "top5": np.asarray(r["candidates"]).tolist(),
            "top5_labels": [int(db.templates[int(d)].label) for d in r["candidates"]],
            "scores": np.asarray(r["distances"]).tolist(),
            "inliers": np.asarray(r["candidate_inliers"]).tolist(),
            "label": int(r["label"]), "template": int(r["template"]),
            "ms": 1e3 * (time.perf_counter() - t0), "n_query": int(len(des)),
        })  # fmt: skip
        if r["label"] >= 0:
            result = r
            break
        if attempt == p.pca_retries or cl is None or cl["keep"].sum() < 5:
            break
        T_w_l = s.T_w_l()
        pca = recognition.pca_reorientation(cl["X_L_m"], T_w_l[:3, :3], T_w_l[:3, 3], p.standoff_m)
        s.gross_move(pca["p_w_m"], pca["R_w_c"], f"pca{attempt}")
    rcg["retries"] = len(rcg["attempts"]) - 1
    if result is None:
        rec["failure"] = "recognition: no template verified"
        rec["recognised"] = -1
        return rec
    rec["recognised"] = int(result["label"])
    rec["template"] = int(result["template"])
    rcg["roll_deg"] = roll_to_template(s, result["G"], p.roll_align_deg)

    # ---- fine motion (§III-B.1, Eqs. 6-12) -----------------------------------------
    tpl = db.templates[rec["template"]]
    t0 = time.perf_counter()
    matcher = fine.FernsMatcher.train(tpl.image)
    rec["timings_ms"]["ferns_train"] = 1e3 * (time.perf_counter() - t0)
    fr = fine_motion(s, matcher)
    rec["fine"] = fr
    if on_stage is not None:
        on_stage("fine_end")
    if not fr["converged"]:
        rec["failure"] = f"fine: {fr['stop']}"
    # ---- approach along the gripper axis and grasp ---------------------------------
    grasp = approach_and_grasp(s, np.asarray(template_meta[rec["template"]]["grasp_c_m"]))
    rec["grasp"] = grasp
    return rec


def template_roll_deg(G: np.ndarray) -> float:
    """The in-plane angle (deg, image x toward image y) by which the live view shows the
    template: the rotation of the similarity part of the verified homography G
    (u_live ~ G u_template), atan2(G21 - G12, G11 + G22)."""
    return float(np.degrees(np.arctan2(G[1, 0] - G[0, 1], G[0, 0] + G[1, 1])))


def roll_to_template(s: Session, G: np.ndarray | None, min_deg: float) -> float | None:
    """The roll the gross motion left free (seed 003 §III-A.2: "normal is invariant to
    roll"), set from the recognised template: when the recognition's homography shows
    the template turned by more than ``min_deg`` in the image (a lying object: its label
    may lie any way round), the camera turns about its optical axis by that angle, so
    the fine motion starts within the ferns' trained rotations (±30°). Returns the angle
    (deg) or None when no turn was needed."""
    if G is None:
        return None
    a = template_roll_deg(G)
    if abs(a) <= min_deg:
        return None
    T = s.T_w_l()
    R_goal = T[:3, :3] @ gross.rotation_exp(np.array([0.0, 0.0, np.radians(a)]))
    s.servo_camera_to(T[:3, 3], R_goal, s.p.gross_max_s, "roll")
    return a


def fine_motion(s: Session, matcher: fine.FernsMatcher) -> dict:
    """Phase I (Eq. 7) then Phase II (Eqs. 8-12) each 30 ms frame, ferns matches on both
    images, the homography decomposed and the solution chosen by the stereo third view."""
    p = s.p
    phase = "P-I"
    stop, converged, lost = "frame budget spent", False, 0
    per_frame_ms = []
    choices = {"stereo": 0, "frames": 0}
    hist: list = []
    rot_filter = fine.GoalRotationFilter(p.rotation_window) if p.rotation_window > 0 else None
    for k in range(p.fine_max_frames):
        left, right = s.cam.capture()
        if k % 4 == 0:
            s.frames.setdefault("gif", []).append(left)
        t0 = time.perf_counter()
        mL = matcher.match(left)
        row = {"phase": phase, "t_s": k * p.dt_s, "n_matches": len(mL["uv"])}
        h = None
        if len(mL["uv"]) >= p.min_matches:
            h = fine.find_homography(mL["uv_template"], mL["uv"])
        why = "features lost" if h is None else None
        if h is not None and (h["G"] is None or h["inliers"].sum() < p.min_matches):
            why = "homography lost"
        if why is not None:  # a frame without a usable homography: hold still
            lost += 1
            row["lost"] = 1
            s.log.append(row)
            s.arm.stop()
            if lost >= 5:
                stop = why
                break
            continue
        inl = h["inliers"]
        uv, uvt = mL["uv"][inl], mL["uv_template"][inl]
        T_w_l = s.T_w_l()
        R_w_c = T_w_l[:3, :3]
        centroid_px = float(np.linalg.norm(uv.mean(axis=0) - [s.K[0, 2], s.K[1, 2]]))
        row.update(inliers=int(inl.sum()), centroid_px=centroid_px)
        if phase == "P-I" and centroid_px > p.phase1_px:
            tw = fine.phase1_twist(uv, s.K, R_w_c, p.k_v_fine)
        else:
            phase = "P-II"
            row["phase"] = phase
            sols = fine.decompose(h["G"], s.K, uvt)
            mR = matcher.match(right)
            common = {c: i for i, c in enumerate(mR["cls"])}
            clsL = mL["cls"][inl]
            pairs = [(i, common[c]) for i, c in enumerate(clsL) if c in common]
            if len(sols) > 1 and len(pairs) >= 4:
                a = np.array(pairs)
                idx, _ = fine.choose_by_stereo(
                    sols, uvt[a[:, 0]], mR["uv"][a[:, 1]], s.K, s.K, s.R_s, s.T_s, uv[a[:, 0]],
                    d_star_m=p.standoff_m if p.decomp_d_star else None)  # fmt: skip
                choices["stereo"] += 1
            else:
                idx = fine.choose_by_cheirality(sols, uvt, s.K)
            idx = max(idx, 0)
            choices["frames"] += 1
            sol = sols[idx]
            raw_deg = float(np.degrees(np.linalg.norm(rotation_log(sol["R"]))))
            if rot_filter is not None:
                sol = {**sol, "R": rot_filter.update(R_w_c, sol["R"])}
            out = fine.phase2_twist(sol, uv, uvt, s.K, R_w_c, p.k_v_fine, p.k_w_fine,
                                    p.switch_px if p.fov_switching else np.inf)  # fmt: skip
            tw = out["twist"]
            i0 = int(np.argmin(np.linalg.norm(uv - [s.K[0, 2], s.K[1, 2]], axis=1)))
            Ki = np.linalg.inv(s.K)
            lz = fine.log_depth_ratio(sol, Ki @ [*uv[i0], 1.0], Ki @ [*uvt[i0], 1.0])
            rot_deg = float(np.degrees(np.linalg.norm(rotation_log(sol["R"]))))
            row.update(error_px=out["error_px"], log_Z_Zstar=lz, rotation_deg=rot_deg,
                       rotation_raw_deg=raw_deg, rotating=bool(out["rotating"]))  # fmt: skip
            # the end test: the image error of all the homography's inliers (their median
            # distance to their template points; 0 at the template view), less noisy than
            # the one feature of Eq. 9 (FAST keypoints sit on whole pixels)
            img_px = float(np.median(np.linalg.norm(uv - uvt, axis=1)))
            row["image_error_px"] = img_px
            hist.append((img_px, abs(lz), rot_deg))
            med = np.median(np.array(hist[-10:]), axis=0)
            if (
                len(hist) >= 10
                and med[0] < p.done_px
                and med[1] < p.done_log
                and med[2] < p.done_deg
            ):
                converged, stop = True, "converged"
                per_frame_ms.append(1e3 * (time.perf_counter() - t0))
                s.log.append(row)
                break
        s.apply(tw)
        per_frame_ms.append(1e3 * (time.perf_counter() - t0))
        s.log.append(row)
        if k == 0:
            s.frames["fine_first"] = (left, right)
    s.arm.stop()
    s.frames["fine_last"] = s.cam.capture()
    return {
        "converged": converged, "stop": stop, "frames": k + 1, "lost_frames": lost,
        "features_stayed_in_view": lost == 0,
        "per_frame_ms_median": float(np.median(per_frame_ms)) if per_frame_ms else None,
        "stereo_choices": choices,
    }  # fmt: skip


def approach_and_grasp(s: Session, grasp_c_m: np.ndarray) -> dict:
    """From the template viewpoint: the tool to ``pregrasp_back_m`` before the grasp point
    on the approach (gripper) axis, then onto it, close the fingers, lift 10 cm."""
    T_w_e = s.arm.hand_pose()
    T_w_l = T_w_e @ s.cam.T_e_l
    g_w = T_w_l[:3, :3] @ grasp_c_m + T_w_l[:3, 3]
    T_e_t = s.gripper.tool_in_hand()
    z_w = T_w_e[:3, :3] @ T_e_t[:3, 2]  # the approach axis
    R = T_w_e[:3, :3]

    def hand_goal(tool_w: np.ndarray) -> np.ndarray:
        G = np.eye(4)
        G[:3, :3] = R
        G[:3, 3] = tool_w - R @ T_e_t[:3, 3]
        return G

    out = {"grasp_w_m": g_w.tolist()}
    s.gripper.set_opening(0.08)
    # straight along the gripper axis (the seed: "approach (motion along the axis of the
    # gripper)"), the Cartesian law: a joint-space path from the template view bent
    # sideways into the box and knocked it off the table (the default scene)
    out["pregrasp"] = cartesian_move(s, hand_goal(g_w - z_w * s.p.pregrasp_back_m), "pregrasp")
    out["approach"] = cartesian_move(s, hand_goal(g_w), "approach")
    s.gripper.set_opening(0.0)
    for _ in range(30):
        s.arm.stop()
        s.arm.command_joint_velocities(np.zeros(7), s.p.dt_s)
    out["closed_opening_m"] = float(s.gripper.opening_m())
    lift = hand_goal(g_w)
    lift[2, 3] += 0.10
    out["lift"] = cartesian_move(s, lift, "lift")
    out["opening_after_lift_m"] = float(s.gripper.opening_m())
    return out


def cartesian_move(s: Session, T_w_e_goal: np.ndarray, tag: str, max_s: float = 6.0) -> dict:
    """The hand to ``T_w_e_goal`` by the Cartesian proportional law on the encoders
    (:meth:`Session.servo_hand_to`: a straight line, the joint limits kept)."""
    s.servo_hand_to(T_w_e_goal, max_s, tag)
    T = s.arm.hand_pose()
    err = float(np.linalg.norm(T[:3, 3] - T_w_e_goal[:3, 3]))
    return {"error_m": err, "converged": err < 0.005}


def tuck_configuration(arm: object, azimuth_rad: float) -> np.ndarray:
    """The arm tucked up (the Panda's ready pose: elbow up, hand before the chest) with its
    base joint turned toward ``azimuth_rad`` (the target's direction from the base axis),
    inside the joint limits: the gross motion's waypoint when the straight joint path to
    the setpoint's IK solution is not clear."""
    q = np.array([azimuth_rad, -0.3, 0.0, -2.0, 0.0, 1.9, 0.8])
    return np.clip(q, arm.lower_rad + 0.05, arm.upper_rad - 0.05)


def path_clear(
    arm: object, qa: np.ndarray, qb: np.ndarray, azimuth_rad: float, p: PickParams,
    samples: int = 12, sector: bool = True,
) -> bool:  # fmt: skip
    """Whether the straight joint path qa -> qb keeps the arm's model clear, sampled at
    ``samples`` points: every link origin at least ``p.floor_clear_m`` above the floor
    (z = 0 of the arm frame: the lift's height is a setting the controller knows), and
    (``sector``) every link origin farther than ``p.sector_reach_m`` from the base axis
    within ``p.sector_deg`` of the target's azimuth: the arm stays in the space between
    it and the target, the one the stereo head looks into, away from whatever else stands
    around the chair (the controller knows nothing of the other supports). A link that
    starts lower or farther out of the sector than that may not go lower or farther
    (the start poses are not all inside the sector)."""
    lim = np.radians(p.sector_deg)

    def state(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        P = arm.link_points(q)
        d = np.abs(np.angle(np.exp(1j * (np.arctan2(P[:, 1], P[:, 0]) - azimuth_rad))))
        return P[:, 2], np.where(np.hypot(P[:, 0], P[:, 1]) > p.sector_reach_m, d, 0.0)

    z0, d0 = state(qa)
    z_min = np.minimum(z0, p.floor_clear_m) - 1e-6
    d_max = np.maximum(d0, lim) + 1e-6
    for t in np.linspace(0.0, 1.0, samples)[1:]:
        z, d = state(qa + t * (qb - qa))
        if np.any(z < z_min) or (sector and np.any(d > d_max)):
            return False
    return True


def joint_move_q(
    s: Session, q_goal: np.ndarray, tag: str, speed_rad_s: float = 0.5, straight: bool = False
) -> None:
    """A joint-space motion to the encoder reading ``q_goal``, proportional (gain
    1 / 0.15 s), at most ``speed_rad_s`` per joint, each 30 ms frame, for at most 8 s.
    Each joint's velocity is clipped alone (joints with small moves arrive first), or,
    ``straight``, the whole velocity vector is scaled so that every joint arrives together:
    the straight line :func:`path_clear` checked. The straight line for every gross motion
    ran the hand over the high table's edge on tuning error seed 10000 (the clipped
    motion had extended the arm before turning the wrist), so it is kept for the routes
    the path check found."""
    for k in range(int(8.0 / s.p.dt_s)):
        dq = q_goal - s.arm.joint_positions()
        if np.max(np.abs(dq)) < 2e-3:
            break
        qdot = dq / 0.15
        if straight:
            qdot /= max(1.0, float(np.max(np.abs(qdot))) / speed_rad_s)
        else:
            qdot = np.clip(qdot, -speed_rad_s, speed_rad_s)
        s.arm.command_joint_velocities(qdot, s.p.dt_s)
        s.log.append({"phase": tag, "t_s": k * s.p.dt_s, "dq_rad": float(np.max(np.abs(dq)))})
    s.arm.stop()
