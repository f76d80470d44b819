"""The g2f domain functions (camproj.g2f) on synthetic data: the Eq. 3 stereo depth
against a triangulation, the outlier filters, the normal voting, the gross setpoint
(Eqs. 4-5), the homography decomposition's choice, Phase I/II on a kinematic camera and
recognition over a vocabulary tree."""

import numpy as np
import pytest

from camproj.g2f import fine, gross, normals, recognition, stereo
from camproj.g2f import synthetic as sy
from camproj.g2f.gross import rotation_exp, rotation_log


def _stereo_points(rng, n=300, noise_px=0.3):
    K, R_s, T_s = sy.stereo_rig()
    z = rng.uniform(0.4, 1.2, n)
    uv = np.column_stack([rng.uniform(10, 310, n), rng.uniform(10, 230, n)])
    X_L = stereo.normalised(K, uv) * z[:, None]
    X_R = X_L @ R_s.T + T_s
    uv_R = sy.project(K, X_R)
    return (
        K,
        R_s,
        T_s,
        X_L,
        X_R,
        uv + rng.normal(0, noise_px, uv.shape),
        uv_R + rng.normal(0, noise_px, uv.shape),
    )


def test_eq3_depth_equals_a_triangulation():
    import cv2

    rng = np.random.default_rng(0)
    K, R_s, T_s, X_L, X_R, uv, uv_R = _stereo_points(rng, noise_px=0.0)
    z_L, z_R, ratio, res = stereo.stereo_depth(
        stereo.normalised(K, uv), stereo.normalised(K, uv_R), R_s, T_s
    )
    assert np.allclose(z_L, X_L[:, 2], rtol=1e-9) and np.allclose(z_R, X_R[:, 2], rtol=1e-9)
    assert np.allclose(ratio, X_R[:, 2] / X_L[:, 2], rtol=1e-9) and res.max() < 1e-9
    # with 0.3 px noise, against OpenCV's linear triangulation of the same pixels
    K, R_s, T_s, X_L, X_R, uv, uv_R = _stereo_points(rng, noise_px=0.3)
    z_L, *_ = stereo.stereo_depth(stereo.normalised(K, uv), stereo.normalised(K, uv_R), R_s, T_s)
    P = cv2.triangulatePoints(
        K @ np.hstack([np.eye(3), np.zeros((3, 1))]),
        K @ np.hstack([R_s, T_s[:, None]]),
        uv.T,
        uv_R.T,
    )
    z_tri = P[2] / P[3]
    rel = np.abs(z_L - X_L[:, 2]) / X_L[:, 2]
    assert np.median(rel) < 0.02  # the goal at 0.4-1.2 m; measured 0.93 %
    assert np.median(np.abs(z_L - z_tri) / z_tri) < 0.005


def test_the_ratio_filter_rejects_injected_mismatches():
    rng = np.random.default_rng(1)
    K, R_s, T_s, X_L, X_R, uv, uv_R = _stereo_points(rng)
    uv_R2, injected = sy.inject_mismatches(uv_R, 100, rng)
    z_L, _, ratio, res = stereo.stereo_depth(
        stereo.normalised(K, uv), stereo.normalised(K, uv_R2), R_s, T_s
    )
    seed_only = stereo.depth_ratio_inliers(ratio)
    keep = stereo.depth_ratio_inliers(ratio, residual=res * K[0, 0])
    # measured: the ratio spread alone rejects 35 %, with the Eq. 3 residual 97 %
    assert (~keep[injected]).mean() >= 0.95
    assert keep[~injected].mean() >= 0.98
    assert (~seed_only[injected]).mean() < (~keep[injected]).mean()


def test_window_and_background_filters():
    rng = np.random.default_rng(2)
    obj = rng.normal([0.0, 0.0, 0.6], [0.02, 0.02, 0.005], (150, 3))
    back = rng.normal([0.02, 0.0, 0.68], [0.02, 0.02, 0.005], (40, 3))  # 8 cm behind
    far = rng.normal([0.3, 0.1, 0.6], 0.01, (30, 3))  # another object to the side
    X = np.vstack([obj, back, far])
    win = stereo.poi_window(X, np.array([0.0, 0.0, 0.6]))
    assert win[:150].mean() > 0.99 and not win[190:].any()
    keep = stereo.background_filter(X[win, 2])
    idx = np.nonzero(win)[0]
    assert keep[idx < 150].mean() > 0.97 and keep[(idx >= 150) & (idx < 190)].mean() < 0.05


def test_the_chain_finds_the_object_around_the_poi():
    rng = np.random.default_rng(3)
    K, R_s, T_s = sy.stereo_rig()
    obj = rng.normal([0.0, 0.0, 0.6], [0.025, 0.025, 0.004], (150, 3))  # the object's face
    back = rng.uniform([-0.5, -0.4, 0.7], [0.5, 0.4, 1.2], (150, 3))  # a cluttered scene
    X_L = np.vstack([obj, back])
    uv = sy.project(K, X_L) + rng.normal(0, 0.3, (300, 2))
    uv_R = sy.project(K, X_L @ R_s.T + T_s) + rng.normal(0, 0.3, (300, 2))
    centre = np.array([0.0, 0.0, 0.6])
    out = stereo.object_cloud(uv, uv_R, K, K, R_s, T_s, sy.project(K, centre[None])[0])
    assert np.all(np.abs(out["X_L_m"] - out["poi_L_m"]) <= 0.0762 + 1e-12)
    assert np.linalg.norm(out["poi_L_m"] - centre) < 0.02
    assert out["keep"][:150].mean() > 0.9 and out["keep"][150:].mean() < 0.05


@pytest.mark.parametrize("truth", [0, 1, 2, 3])
def test_normal_voting_finds_the_prototype(truth):
    R_w_c = gross.look_along(np.array([1.0, 0.2, -0.5]), np.array([0.0, -1.0, 0.0]))
    protos = normals.prototype_normals(R_w_c)
    assert np.allclose(np.linalg.norm(protos, axis=1), 1)
    assert np.all(protos[:3] @ R_w_c[:, 2] < 0)  # facing the camera
    rng = np.random.default_rng(truth)
    right = 0
    for _ in range(50):
        n = protos[truth] + rng.normal(0, 0.08, 3)  # the surface off its prototype by ~5 deg
        n /= np.linalg.norm(n)
        u = np.cross(n, [0.3, 0.5, 0.8])
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        ab = rng.uniform(-0.04, 0.04, (120, 2))
        P = np.array([0.6, 0.1, 0.8]) + ab @ np.vstack([u, v]) + rng.normal(0, 0.002, (120, 1)) * n
        P[:15] += rng.normal(0, 0.05, (15, 3))  # outliers
        right += normals.vote_normal(P, protos)["index"] == truth
    assert right >= 48  # goal 95 %


def test_depth_error_is_eq3s_response_to_the_disparity():
    # a right point moved by 0.1 px along x changes the Eq. 3 depth by z^2 / (f b) * 0.1
    K, R_s, T_s = sy.stereo_rig(vergence_deg=0.0)
    b = float(np.linalg.norm(T_s))
    for z in (0.4, 0.8, 1.2):
        X = np.array([[0.02, -0.01, z]])
        uv, uv_R = sy.project(K, X), sy.project(K, X @ R_s.T + T_s)
        z0 = stereo.stereo_depth(stereo.normalised(K, uv), stereo.normalised(K, uv_R), R_s, T_s)[0]
        z1 = stereo.stereo_depth(
            stereo.normalised(K, uv), stereo.normalised(K, uv_R + [0.1, 0.0]), R_s, T_s
        )[0]
        expect = stereo.depth_error_m(z, K[0, 0], b, 0.1)
        assert abs(abs(z1[0] - z0[0]) - expect) < 0.05 * expect


def _face_vote(rng, z0, truth, n=15, noise_px=0.3):
    """A 6 x 15 cm upright face at ``z0`` on prototype ``truth`` (0-2), n stereo points
    with ``noise_px`` noise: whether the fixed 4 mm vote and the depth-scaled vote are
    right."""
    K, R_s, T_s = sy.stereo_rig()
    R_w_c = gross.look_along(np.array([1.0, 0.0, -0.2]), np.array([0.0, 0.0, -1.0]))
    protos = normals.prototype_normals(R_w_c)
    u = np.cross(protos[truth], [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    ab = np.column_stack([rng.uniform(-0.03, 0.03, n), rng.uniform(-0.075, 0.075, n)])
    X_L = (R_w_c[:, 2] * z0 + ab @ np.vstack([u, [0.0, 0.0, 1.0]])) @ R_w_c
    uv = sy.project(K, X_L) + rng.normal(0, noise_px, (n, 2))
    uv_R = sy.project(K, X_L @ R_s.T + T_s) + rng.normal(0, noise_px, (n, 2))
    m = stereo.normalised(K, uv)
    X = m * stereo.stereo_depth(m, stereo.normalised(K, uv_R), R_s, T_s)[0][:, None]
    T = np.eye(4)
    T[:3, :3] = R_w_c
    fixed = normals.vote_normal(X @ R_w_c.T, protos, 0.004)["index"] == truth
    scaled = normals.vote_stereo_cloud(X, T, K[0, 0], float(np.linalg.norm(T_s)))
    return fixed, scaled["index"] == truth


def test_the_depth_scaled_plane_threshold_votes_better_at_a_metre():
    # 4 mm is below the 6 cm baseline's depth error beyond 0.6 m (docs/g2f.md)
    out = {}
    for z in (0.4, 1.0):
        rng = np.random.default_rng(0)
        out[z] = np.array([_face_vote(rng, z, t) for t in (0, 1, 2) for _ in range(20)]).sum(0)
    assert out[0.4][1] == 60 and out[0.4][0] == 60  # close: the same as the fixed threshold
    assert out[1.0][1] >= out[1.0][0] + 5  # measured 42 against 33 of 60


def test_the_poi_window_stretches_along_the_axis_with_the_depth_error():
    X = np.array([[0.0, 0.0, 1.10], [0.0, 0.0, 1.25], [0.1, 0.0, 1.2]])
    poi = np.array([0.0, 0.0, 1.2])
    assert stereo.poi_window(X, poi).tolist() == [False, True, False]
    assert stereo.poi_window(X, poi, depth_half_m=0.11).tolist() == [True, True, False]


def test_gross_setpoint_eqs_4_5():
    K = sy.stereo_rig()[0]
    R_w_ee = rotation_exp(np.array([0.1, -0.2, 0.3]))
    R_ee_c = rotation_exp(np.array([0.0, 0.0, np.pi / 2]))
    R_w_c = R_w_ee @ R_ee_c  # Eq. 1
    p_ee, d_ee_c = np.array([0.4, 0.1, 0.9]), np.array([0.0, 0.05, 0.08])
    X_c = np.array([0.05, -0.02, 0.7])  # the selected point in the camera frame
    poi = sy.project(K, X_c[None])[0]
    n_c = np.array([0.1, 0.2, -1.0])
    n_c /= np.linalg.norm(n_c)
    sp = gross.setpoint(poi, X_c[2], n_c, K, R_w_c, p_ee, R_w_ee, d_ee_c, 0.25)
    cam_w = p_ee + R_w_ee @ d_ee_c
    point_w = cam_w + R_w_c @ X_c
    # standoff along n, toward the camera: the camera ends nearer than the point
    assert np.allclose(sp["p_w_m"], point_w + 0.25 * (R_w_c @ n_c))
    assert np.linalg.norm(sp["p_w_m"] - cam_w) < np.linalg.norm(point_w - cam_w)
    assert np.allclose(sp["R_w_c"][:, 2], -(R_w_c @ n_c))  # looking at the surface
    n_w = R_w_c @ n_c
    assert sp["yaw_rad"] == pytest.approx(np.arctan2(n_w[1], n_w[0]))
    # the proportional approach reaches the setpoint
    p, R = cam_w.copy(), R_w_c.copy()
    for _ in range(400):
        tw = gross.approach_twist(p, R, sp["p_w_m"], sp["R_w_c"], k_v=2.0, k_w=2.0)
        p = p + tw[:3] * 0.02
        R = rotation_exp(tw[3:] * 0.02) @ R
    assert np.linalg.norm(p - sp["p_w_m"]) < 1e-3
    assert np.linalg.norm(rotation_log(sp["R_w_c"] @ R.T)) < 1e-3


def test_stereo_third_view_picks_the_true_decomposition():
    """Measured on 300 random poses (seed 0): the stereo third view picks the true solution
    in 99.7 %, cheirality alone in 56.7 % (two candidates remain in 232 of them)."""
    rng = np.random.default_rng(0)
    res = [r for r in (sy.decomposition_trial(rng) for _ in range(150)) if r]
    stereo_rate = np.mean([r["stereo"] for r in res])
    cheir_rate = np.mean([r["cheirality"] for r in res])
    assert len(res) >= 140
    assert stereo_rate >= 0.99
    assert cheir_rate < 0.8  # the monocular test alone is far from enough


def _truth_index(sols, v):
    return int(np.argmin([np.linalg.norm(s["R"] - v["R"]) + np.linalg.norm(s["n"] - v["n"])
                          for s in sols]))  # fmt: skip


def test_inverse_depth_score_picks_the_true_plane_despite_right_mismatches():
    """A synthetic plane seen by the template and the stereo pair, two candidates from the
    homography; 30 % of the right-image matches re-paired (ferns' wrong matches on the
    right, which the homography's RANSAC never sees). The inverse-depth score (epipolar
    gate, Huber fit of 1/d) must pick the true candidate, its residuals at the disparity
    noise, the other candidate's clearly larger."""
    rng = np.random.default_rng(7)
    picked, picked_d, seen = 0, 0, 0
    for _ in range(40):
        v = sy.planar_view_pair(rng, n_points=60, max_shift_m=0.08, noise_px=0.3)
        h = fine.find_homography(v["uv_template"], v["uv"])
        sols = fine.decompose(h["G"], v["K"], v["uv_template"])
        if len(sols) < 2:
            continue
        uv_r = v["uv_right"].copy()
        bad = rng.choice(len(uv_r), len(uv_r) * 3 // 10, replace=False)
        uv_r[bad] = uv_r[rng.permutation(bad)]
        args = (v["uv_template"], uv_r, v["K"], v["K"], v["R_s"], v["T_s"], v["uv"])
        i, cost = fine.choose_by_stereo(sols, *args)
        truth = _truth_index(sols, v)
        seen += 1
        picked += int(i == truth)
        i_d, _ = fine.choose_by_stereo(sols, *args, d_star_m=v["d_star_m"])
        picked_d += int(i_d == truth)
        r = fine.inverse_depth_residuals_px(sols[truth], v["uv"], uv_r, v["K"], v["K"],
                                            v["R_s"], v["T_s"])  # fmt: skip
        assert np.median(r[np.isfinite(r)]) < 1.0  # disparity noise ~0.4 px
    assert seen >= 30
    assert picked == seen
    assert picked_d == seen  # with the template's plane distance d* known (round 5)


def test_plane_distance_of_a_candidate_is_the_current_plane_distance():
    """d = d* (1 + (R n*)^T t/d*) of the true decomposition equals the distance of the
    plane from the current camera computed from the scene (noise-free); a wrong d* moves
    the other candidate's predicted disparity off the measured one, so the known d* is what
    the score tests, not a constant."""
    rng = np.random.default_rng(11)
    for _ in range(10):
        v = sy.planar_view_pair(rng, noise_px=0.0)
        h = fine.find_homography(v["uv_template"], v["uv"])
        sols = fine.decompose(h["G"], v["K"], v["uv_template"])
        s = sols[_truth_index(sols, v)]
        n_c = v["R"] @ v["n"]
        d_true = v["d_star_m"] + n_c @ v["t"]  # n_c^T (R X* + t) for n*^T X* = d*
        assert fine.plane_distance_m(s, v["d_star_m"]) == pytest.approx(d_true, rel=1e-6)
        args = (v["uv_template"], v["uv_right"], v["K"], v["K"], v["R_s"], v["T_s"], v["uv"])
        _, c_right = fine.choose_by_stereo([s], *args, d_star_m=v["d_star_m"])
        _, c_wrong = fine.choose_by_stereo([s], *args, d_star_m=2 * v["d_star_m"])
        assert c_right[0] < 1e-6 < c_wrong[0]


def test_choose_by_stereo_rejects_unknown_score_and_missing_left():
    v = sy.planar_view_pair(np.random.default_rng(3))
    h = fine.find_homography(v["uv_template"], v["uv"])
    sols = fine.decompose(h["G"], v["K"], v["uv_template"])
    args = (v["uv_template"], v["uv_right"], v["K"], v["K"], v["R_s"], v["T_s"])
    with pytest.raises(ValueError, match="uv_left"):
        fine.choose_by_stereo(sols, *args)
    with pytest.raises(ValueError, match="score"):
        fine.choose_by_stereo(sols, *args, v["uv"], score="nearest")
    with pytest.raises(ValueError, match="loss"):
        fine.choose_by_stereo(sols, *args, v["uv"], loss="mean")


def test_eq6_log_depth_ratio_matches_the_truth():
    rng = np.random.default_rng(4)
    v = sy.planar_view_pair(rng, noise_px=0.0)
    h = fine.find_homography(v["uv_template"], v["uv"])
    sols = fine.decompose(h["G"], v["K"], v["uv_template"])
    i, _ = fine.choose_by_stereo(
        sols, v["uv_template"], v["uv_right"], v["K"], v["K"], v["R_s"], v["T_s"], v["uv"]
    )
    Ki = np.linalg.inv(v["K"])
    m = Ki @ np.array([*v["uv"][0], 1.0])
    ms = Ki @ np.array([*v["uv_template"][0], 1.0])
    Z_star = v["d_star_m"] / (v["n"] @ ms)
    Z = (v["R"] @ (ms * Z_star) + v["t"])[2]
    assert fine.log_depth_ratio(sols[i], m, ms) == pytest.approx(np.log(Z / Z_star), abs=1e-6)


def _servo(rng, max_rot_deg, max_shift_m, steps=600, dt=0.05):
    """Phase I then Phase II on a kinematic camera (the twist integrated in numpy), the
    template frame being the world frame."""
    K, R_s, T_s = sy.stereo_rig()
    n = sy.rotation(rng, 20) @ np.array([0.0, 0.0, 1.0])
    uv_t = np.column_stack([rng.uniform(20, 300, 200), rng.uniform(20, 220, 200)])
    m = np.column_stack([uv_t, np.ones(200)]) @ np.linalg.inv(K).T
    X_w = m * (0.3 / (m @ n))[:, None]
    R_w_c = sy.rotation(rng, max_rot_deg)
    p = rng.uniform(-max_shift_m, max_shift_m, 3)
    phase, switched = 1, []
    for _ in range(steps):
        Xc = (X_w - p) @ R_w_c
        uv = sy.project(K, Xc) + rng.normal(0, 0.3, (200, 2))
        uv_r = sy.project(K, Xc @ R_s.T + T_s) + rng.normal(0, 0.3, (200, 2))
        vis = (uv[:, 0] > 0) & (uv[:, 0] < 319) & (uv[:, 1] > 0) & (uv[:, 1] < 239)
        if phase == 1:
            tw = fine.phase1_twist(uv[vis], K, R_w_c)
            c = np.linalg.norm(uv[vis].mean(axis=0) - uv_t.mean(axis=0))
            if c < 10:
                phase = 2
        else:
            h = fine.find_homography(uv_t[vis], uv[vis])
            sols = fine.decompose(h["G"], K, uv_t[vis])
            i, _ = fine.choose_by_stereo(sols, uv_t[vis], uv_r[vis], K, K, R_s, T_s, uv[vis])
            out = fine.phase2_twist(sols[max(i, 0)], uv[vis], uv_t[vis], K, R_w_c)
            tw = out["twist"]
            switched.append(out["rotating"])
        p = p + tw[:3] * dt
        R_w_c = rotation_exp(tw[3:] * dt) @ R_w_c
    return np.linalg.norm(p), np.degrees(np.linalg.norm(rotation_log(R_w_c))), switched


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_phase2_drives_the_camera_to_the_template_pose(seed):
    rng = np.random.default_rng(seed)
    dist_m, ang_deg, rotating = _servo(rng, 15.0, 0.04)
    assert dist_m < 0.002 and ang_deg < 0.3
    assert any(rotating)


def test_fov_switching_zeroes_the_rotation_while_the_error_is_large():
    rng = np.random.default_rng(5)
    v = sy.planar_view_pair(rng, max_shift_m=0.06)
    h = fine.find_homography(v["uv_template"], v["uv"])
    sols = fine.decompose(h["G"], v["K"], v["uv_template"])
    a = fine.phase2_twist(sols[0], v["uv"], v["uv_template"], v["K"], np.eye(3), switch_px=1e-3)
    b = fine.phase2_twist(sols[0], v["uv"], v["uv_template"], v["K"], np.eye(3), switch_px=1e6)
    assert not a["rotating"] and np.all(a["twist"][3:] == 0)
    assert b["rotating"] and np.linalg.norm(b["twist"][3:]) > 0
    assert np.allclose(a["twist"][:3], b["twist"][:3])


@pytest.fixture(scope="module")
def small_db():
    from camproj.g2f.stereo import sift_features

    temps = []
    for s in range(30):
        img = sy.textured_template(1000 + s)
        uv, d = sift_features(img)
        temps.append(recognition.Template(label=s if s < 10 else -1, uv=uv, descriptors=d))
    return recognition.TemplateDatabase.build(temps, branching=8, levels=4, iterations=5)


def test_recognition_finds_objects_and_rejects_unknowns(small_db):
    from camproj.g2f.stereo import sift_features

    rng = np.random.default_rng(0)
    right = 0
    for s in range(10):
        G = sy.random_homography(rng, (160, 120))
        img = sy.warp_homography(sy.textured_template(1000 + s), G)
        uv, d = sift_features(img)
        r = small_db.recognise(uv, d)
        right += r["label"] == s
    assert right >= 9
    for s in range(5):  # objects not in the database, and a distractor template's view
        uv, d = sift_features(sy.textured_template(5000 + s))
        assert small_db.recognise(uv, d)["label"] == -1
    uv, d = sift_features(sy.textured_template(1020))
    assert small_db.recognise(uv, d)["label"] == -1


def test_pca_reorientation_looks_square_on_the_dominant_face():
    rng = np.random.default_rng(6)
    # a box face 12 x 4 cm, tilted 40 deg about the camera's y axis, 0.5 m ahead
    R_f = rotation_exp(np.array([0.0, np.radians(40), 0.0]))
    ab = rng.uniform([-0.06, -0.02], [0.06, 0.02], (300, 2))
    P = np.column_stack([ab, rng.normal(0, 0.002, 300)]) @ R_f.T + [0, 0, 0.5]
    out = recognition.pca_reorientation(P, np.eye(3), np.zeros(3), standoff_m=0.3)
    face_n = R_f[:, 2] if R_f[2, 2] < 0 else -R_f[:, 2]  # toward the camera
    assert out["R_w_c"][:, 2] @ -face_n > np.cos(np.radians(3))
    assert abs(out["R_w_c"][:, 0] @ R_f[:, 0]) > 0.99  # image x along the long side
    assert np.allclose(out["p_w_m"], P.mean(axis=0) + 0.3 * face_n, atol=0.01)


def test_epipolar_sift_matching_on_a_rendered_stereo_pair():
    """A textured plane 0.5 m ahead rendered into both cameras through its plane-induced
    homographies; the known-F and the RANSAC-F matches agree with the true mapping."""
    import cv2

    K, R_s, T_s = sy.stereo_rig()
    n, d = np.array([0.0, 0.2, 1.0]) / np.linalg.norm([0.0, 0.2, 1.0]), 0.5
    tex = sy.textured_template(7, 640, 480)
    # texture pixel (a, b) -> plane point; the left image sees it through H_L
    S = np.array([[0.0006, 0, -0.19], [0, 0.0006, -0.14], [0, 0, 1.0]])  # texture -> plane uv
    u_ax = np.cross(n, [0, 1.0, 0])
    u_ax /= np.linalg.norm(u_ax)
    v_ax = np.cross(n, u_ax)
    P0 = n * d
    M_L = np.column_stack([u_ax, v_ax, P0]) @ S  # texture px -> X_L (homogeneous)
    H_L = K @ M_L
    H_R = K @ (R_s @ M_L + np.outer(T_s, [0, 0, 1.0]))
    left = cv2.warpPerspective(tex, H_L, (320, 240), borderValue=128)
    right = cv2.warpPerspective(tex, H_R, (320, 240), borderValue=128)
    uvL, dL = stereo.sift_features(left)
    uvR, dR = stereo.sift_features(right)
    G_LR = H_R @ np.linalg.inv(H_L)  # the true left -> right mapping
    F = stereo.fundamental(K, K, R_s, T_s)
    for F_in in (F, None):
        P = stereo.match_stereo(dL, dR, uvL, uvR, F_in)
        assert len(P) > 50
        pred = cv2.perspectiveTransform(uvL[P[:, 0]][None], G_LR)[0]
        err = np.linalg.norm(pred - uvR[P[:, 1]], axis=1)
        assert np.mean(err < 2.0) > 0.95
    e = stereo.epipolar_distance_px(
        F, uvL[P[:, 0]], cv2.perspectiveTransform(uvL[P[:, 0]][None], G_LR)[0]
    )
    assert e.max() < 1e-6  # F from the extrinsics is the true one


@pytest.mark.parametrize("z_m, turn_deg", [(0.5, 0.0), (1.0, 30.0)])
def test_dense_matches_give_eq3_depths_of_a_textured_plane(z_m, turn_deg):
    """A textured plane seen by the left camera as the texture itself, the right image its
    plane-induced homography H = K (R_s + T_s n^T / d) K^-1 (the rig: 6 cm, 2° vergence):
    the dense correspondences' Eq. 3 depths match the plane's (median within 0.5 %), over
    most of the image, and the plane fitted to them has the plane's normal (within 3°)."""
    K, R_s, T_s = sy.stereo_rig()
    a = np.radians(turn_deg)
    n = np.array([np.sin(a), 0.0, -np.cos(a)])  # toward the camera, turned about y
    d = z_m * np.cos(a)  # n^T X = -d for the plane's points: X_z = z_m on the optical axis
    left = sy.textured_template(5)
    H = K @ (R_s - np.outer(T_s, n) / d) @ np.linalg.inv(K)
    right = sy.warp_homography(left, H)
    uv_L, uv_R = stereo.dense_matches(left, right, K, K, R_s, T_s)
    assert len(uv_L) > 0.5 * 320 * 240
    m = stereo.normalised(K, uv_L)
    z, _, _, _ = stereo.stereo_depth(m, stereo.normalised(K, uv_R), R_s, T_s)
    z_true = -d / (m @ n)
    assert np.median(np.abs(z - z_true) / z_true) < 0.005
    X = m * z[:, None]
    c = X - np.median(X, axis=0)
    normal = np.linalg.svd(c[np.abs(z - z_true) < 0.05 * z_true], full_matrices=False)[2][2]
    assert np.degrees(np.arccos(min(1.0, abs(normal @ n)))) < 3.0


@pytest.mark.parametrize("turn_deg, expected", [(0.0, 0), (30.0, 1), (-30.0, 2)])
def test_dense_cloud_votes_the_turned_face_at_one_metre(turn_deg, expected):
    """The fifth round's vote: a textured plane 1.0 m away, square-on or turned +-30° about
    the vertical, seen by a camera looking horizontally; the dense cloud around the image
    centre votes the prototype of its turn (``normals.prototype_normals``: n2 = Rz(+30°) h)."""
    K, R_s, T_s = sy.stereo_rig()
    a = np.radians(turn_deg)
    n = np.array([np.sin(a), 0.0, -np.cos(a)])
    d = 1.0 * np.cos(a)
    left = sy.textured_template(8)
    right = sy.warp_homography(left, K @ (R_s - np.outer(T_s, n) / d) @ np.linalg.inv(K))
    cl = stereo.dense_cloud(left, right, K, K, R_s, T_s, np.array([K[0, 2], K[1, 2]]))
    assert len(cl["X_L_m"]) > 1000
    T_w_l = np.eye(4)
    T_w_l[:3, :3] = np.column_stack([[0, -1, 0], [0, 0, -1], [1, 0, 0]])  # looking along +x_w
    vote = normals.vote_stereo_cloud(cl["X_L_m"], T_w_l, K[0, 0], float(np.linalg.norm(T_s)),
                                     stereo.DENSE_DISPARITY_ERR_PX)  # fmt: skip
    assert vote["index"] == expected


def test_pruned_verification_keeps_every_decision(small_db):
    """recognise(prune=True) skips the RANSAC of candidates whose ratio-test matches cannot
    beat the best inlier count; its decisions must equal verifying every candidate
    (prune=False), on views that exercise both skips: known objects (strongly and weakly
    warped, half-cropped), unknown textures, a distractor's view, a two-template mosaic."""
    from camproj.g2f.stereo import sift_features

    rng = np.random.default_rng(3)
    views = []
    for s in range(6):
        img = sy.warp_homography(
            sy.textured_template(1000 + s), sy.random_homography(rng, (160, 120))
        )
        views.append(img)
        views.append(img[:, : img.shape[1] // 2])  # half the object: fewer inliers
    views += [sy.textured_template(5000 + s) for s in range(3)] + [sy.textured_template(1020)]
    a, b = sy.textured_template(1001), sy.textured_template(1025)
    views.append(np.hstack([a[:, : a.shape[1] // 3], b[:, a.shape[1] // 3 :]]))
    skipped = 0
    for img in views:
        uv, d = sift_features(img)
        full = small_db.recognise(uv, d, prune=False)
        fast = small_db.recognise(uv, d)
        for k in ("label", "template", "inliers"):
            assert fast[k] == full[k], k
        assert (fast["G"] is None) == (full["G"] is None)
        if full["G"] is not None:
            assert np.array_equal(fast["G"], full["G"])
        assert np.array_equal(fast["candidates"], full["candidates"])
        ci = fast["candidate_inliers"]
        # a verified candidate's count is its inliers as before; a skipped one's bound is
        # -matches, never above the best count it was skipped against (or below 15)
        for i, c in enumerate(ci):
            if c >= 0 and full["candidate_inliers"][i] > 0:
                assert c == full["candidate_inliers"][i]
            if c < 0:
                assert full["candidate_inliers"][i] <= -c
        skipped += int(np.sum(ci < 0))
    assert skipped >= 1  # some candidate's RANSAC was skipped


def test_blas_thread_limit_sets_and_restores_the_thread_count():
    """recognise's one-thread BLAS: the count is set inside the block and restored after;
    the float32 products agree with the default threads' to rounding (not bit for bit:
    OpenBLAS's kernels sum in another order on one thread), so only a ratio test within
    rounding of its bound could decide otherwise."""
    fns = recognition._openblas()
    if fns is None:
        pytest.skip("numpy does not use OpenBLAS here")
    before = int(fns[0]())
    rng = np.random.default_rng(1)
    Q = rng.random((300, 128), dtype=np.float32)
    T = rng.random((400, 128), dtype=np.float32)
    with recognition.blas_thread_limit(1):
        assert int(fns[0]()) == 1
        one = Q @ T.T
    assert int(fns[0]()) == before
    assert np.allclose(one, Q @ T.T, rtol=1e-6, atol=0)
