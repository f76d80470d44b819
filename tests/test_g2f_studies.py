"""The g2f-stereo and g2f-recognition studies (seed 003, issue #16): their grading, the
flat bag-of-words baseline, and one tiny run of each study through the runner, its rows
and the report's table."""

from __future__ import annotations

import numpy as np

from camproj.eval import g2f_studies as ev
from camproj.g2f import fine
from camproj.g2f import synthetic as sy
from camproj.g2f.retrieval import FlatBoW, segment_query
from camproj.trials.report import write_report
from camproj.trials.runner import run
from camproj.trials.store import load_trials


def test_depth_errors_leave_out_silhouette_edges():
    depth = np.full((20, 20), 0.5, np.float32)
    depth[:, 10:] = 1.0  # an edge between columns 9 and 10
    uv = np.array([[4.0, 5.0], [9.0, 5.0], [15.2, 5.0], [0.0, 0.0]])
    z = np.array([0.51, 0.5, 0.97, 0.5])
    e = ev.depth_relative_errors(uv, z, depth)
    assert np.isclose(e[0], 0.02) and np.isclose(e[2], 0.03)
    assert np.isnan(e[1]) and np.isnan(e[3])  # on the edge; at the border


def test_true_decomposition_uses_the_fine_motion_conventions():
    rng = np.random.default_rng(3)
    v = sy.planar_view_pair(rng, noise_px=0.2)
    h = fine.find_homography(v["uv_template"], v["uv"])
    sols = fine.decompose(h["G"], v["K"], v["uv_template"])
    assert len(sols) >= 2
    # X_c = R X_* + t: the template camera at the world origin, the current one at T_w_c
    T_c_star = np.eye(4)
    T_c_star[:3, :3], T_c_star[:3, 3] = v["R"], v["t"]
    T_w_c = np.linalg.inv(T_c_star)
    face_normal_w = -v["n"]  # out of the face, toward the template camera
    tr = ev.true_decomposition(sols, T_w_c, np.eye(4), face_normal_w)
    errs = [np.linalg.norm(s["R"] - v["R"]) + np.linalg.norm(s["n"] - v["n"]) for s in sols]
    assert tr["index"] == int(np.argmin(errs))
    assert tr["rotation_errors_deg"][tr["index"]] < 1.0
    assert max(tr["rotation_errors_deg"]) > 1.0  # the other candidate is told apart


def test_recognition_outcomes():
    assert ev.recognition_outcome(3, 3) == "right"
    assert ev.recognition_outcome(-1, 3) == "missed"
    assert ev.recognition_outcome(2, 3) == "wrong"
    assert ev.recognition_outcome(-1, -1) == "right"
    assert ev.recognition_outcome(4, -1) == "false_positive"


def test_flat_bow_retrieves_the_template_a_query_was_cut_from():
    from camproj.g2f.stereo import sift_features

    des = [sift_features(sy.textured_template(500 + i))[1] for i in range(6)]
    bow = FlatBoW.build(des, n_words=40, train=3000, seed=0)
    assert bow.histograms.shape == (6, 40)
    assert np.allclose(bow.histograms.sum(axis=1), 1.0)
    for i in range(6):
        docs, dist = bow.query(des[i][::2], top_k=3)
        assert docs[0] == i and len(docs) == 3 and np.all(np.diff(dist) >= 0)


def test_segment_query_keeps_features_near_the_stereo_points():
    uv = np.array([[10.0, 10.0], [50.0, 50.0], [70.0, 60.0], [200.0, 200.0]])
    des = np.arange(4 * 128, dtype=np.float32).reshape(4, 128)
    kept = np.array([[45.0, 45.0], [55, 55], [60, 50], [50, 60], [52, 52]])
    u, d = segment_query(uv, des, kept, margin_px=20)
    assert u.tolist() == [[50.0, 50.0], [70.0, 60.0]] and d.shape == (2, 128)
    u, _ = segment_query(uv, des, kept[:2])  # too few stereo points: the whole image
    assert len(u) == 4


def test_tiny_g2f_stereo_study_writes_rows_and_the_table(tmp_path):
    from camproj.trials.g2f_studies import g2f_stereo_study

    study = g2f_stereo_study(tmp_path, repeats=1, seed=0, frames=1)
    # one upright and one lying box on the high table, 0.4 m away
    study.specs = [s for s in study.specs if s.key in ("high-upright-0.4m-r0",
                                                       "high-lying-0.4m-r0")]  # fmt: skip
    assert len(study.specs) == 2
    stats = run(study, tmp_path, progress=False)
    assert stats.ran == 2
    rows = load_trials(tmp_path, "g2f-stereo")
    for r in rows:
        s = r["scores"]
        assert s["n_matches"] > 10 and len(s["depth_rel_errors"]) > 5
        assert np.median(s["depth_rel_errors"]) < 0.05  # 0.4 m: a few mm
        assert s["mismatch"]["injected"] > 0
        assert s["voted"] in range(4) and s["true_prototype"] in range(4)
        assert len(s["decomposition"]) == 1
        # the fifth round's dense cloud: many more points than SIFT's, Eq. 3 depths as good
        assert s["dense_n_cloud"] > 10 * s["n_cloud"] and s["dense_voted"] in range(4)
        assert np.median(s["dense_cloud_depth_rel_errors"]) < 0.05
        assert s["decomposition"][0]["stereo_free"] in (-1, 0, 1, 2, 3)
    lying = next(r for r in rows if r["spec"]["pose"] == "lying")
    assert lying["scores"]["true_prototype"] == 3  # the top face: +z
    text = write_report(tmp_path).read_text()
    assert "| distance | trials | points | median relative error" in text
    assert "Normal voting on the SIFT cloud" in text and "stereo third view right" in text
    assert "on the dense block-matching cloud" in text and "Round 4's stereo choice" in text
    # the seed-003 rig has no sensors mode: the report names its injected errors instead
    assert "Sensors: ideal" not in text and "stereo-extrinsic error" in text


def test_tiny_g2f_recognition_study_writes_rows_and_the_table(tmp_path):
    from camproj.trials import g2f_studies as gs

    study = gs.g2f_recognition_study(tmp_path, objects=2, distractors=6, views=1, unknown=1,
                                     seed=0, words=50)  # fmt: skip
    assert [s.key for s in study.specs] == ["obj0-v0", "obj1-v0", "unknown0"]
    run(study, tmp_path, progress=False)
    rows = load_trials(tmp_path, "g2f-recognition")
    assert len(rows) == 3
    for r in rows:
        for name in ("tree", "bow"):
            s = r["scores"][name]
            assert len(s["top5"]) <= 5 and s["ms"] > 0
            assert s["outcome"] in ("right", "wrong", "missed", "false_positive")
        assert r["result"]["db"]["n_templates"] == 2 * 4 + 6
    unknown = next(r for r in rows if r["key"] == "unknown0")
    assert unknown["result"]["true_label"] == -1
    # the tree recognises both boxes (tens of inliers) and labels nothing for the unknown
    assert all(r["scores"]["tree"]["outcome"] == "right" for r in rows)
    assert all(r["success"] for r in rows)
    text = write_report(tmp_path).read_text()
    assert "| | vocabulary tree + top-5 RANSAC | flat BoW + top-5 RANSAC | goal |" in text
    assert "unknown objects: false positives" in text
