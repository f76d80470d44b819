"""Measure the g2f goals of issue #16 on synthetic textured templates (no simulator):

    python scripts/g2f_measure.py [--objects 50] [--distractors 1000] [--json FILE]

Recognition: a database of `objects` object templates and `distractors` distractor
templates (camproj.g2f.synthetic.textured_template), queried with 2 random-homography
views of each object (top-1 right?) and with views of 100 textures in no template
(false positives), over the vocabulary tree + top-5 RANSAC, and over OpenCV's flat bag of
words (k-means words, nearest-word histograms, a linear L1 scan; cv2.BOWKMeansTrainer is
absent from opencv-python 5) as the baseline. Fine motion: ferns + homography +
decomposition + Phase II per frame. The
decomposition choice over 300 random poses.
"""

from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np

from camproj.g2f import fine, recognition
from camproj.g2f import synthetic as sy
from camproj.g2f.retrieval import FlatBoW
from camproj.g2f.stereo import sift_features


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--objects", type=int, default=50)
    ap.add_argument("--distractors", type=int, default=1000)
    ap.add_argument("--words", type=int, default=1000, help="flat BoW vocabulary size")
    ap.add_argument("--json")
    a = ap.parse_args()
    cv2.setNumThreads(1)
    out: dict = {}
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    temps = []
    for s in range(a.objects + a.distractors):
        uv, d = sift_features(sy.textured_template(10_000 + s))
        temps.append(recognition.Template(label=s if s < a.objects else -1, uv=uv, descriptors=d))
    out["sift_s"] = time.perf_counter() - t0
    out["descriptors"] = int(sum(len(t.descriptors) for t in temps))
    t0 = time.perf_counter()
    db = recognition.TemplateDatabase.build(temps)
    out["tree_build_s"] = time.perf_counter() - t0
    out["tree_nodes"] = db.stats["tree_nodes"]
    queries = []
    for s in range(a.objects):
        for _ in range(2):
            G = sy.random_homography(rng, (160, 120))
            img = sy.warp_homography(sy.textured_template(10_000 + s), G)
            img = np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)
            queries.append((s, *sift_features(img)))
    # hard queries: the object at 0.45-0.7 scale over a cluttered background (a texture in
    # no template), i.e. a scene not segmented to the object
    hard = []
    for s in range(a.objects):
        bg = sy.textured_template(70_000 + s)
        G = sy.random_homography(rng, (160, 120), scale_range=(0.45, 0.7))
        obj = sy.warp_homography(sy.textured_template(10_000 + s), G, background=0)
        mask = sy.warp_homography(np.full_like(bg, 255), G, background=0) > 128
        img = np.where(mask, obj, bg)
        img = np.clip(img + rng.normal(0, 3, img.shape), 0, 255).astype(np.uint8)
        hard.append((s, *sift_features(img)))
    unknown = [(-1, *sift_features(sy.textured_template(90_000 + s))) for s in range(100)]
    right, times, top1_tree = 0, [], 0
    for s, uv, d in queries:
        t0 = time.perf_counter()
        r = db.recognise(uv, d)
        times.append(time.perf_counter() - t0)
        right += r["label"] == s
        top1_tree += db.templates[int(r["candidates"][0])].label == s
    hard_right, hard_tree = 0, 0
    for s, uv, d in hard:
        r = db.recognise(uv, d)
        hard_right += r["label"] == s
        hard_tree += db.templates[int(r["candidates"][0])].label == s
    known_times = list(times)
    fp = 0
    for _, uv, d in unknown:
        t0 = time.perf_counter()
        fp += db.recognise(uv, d)["label"] != -1
        times.append(time.perf_counter() - t0)
    out["recognition"] = {
        "queries": len(queries),
        "top1_accept_rate": right / len(queries),
        "tree_top1_rate": top1_tree / len(queries),
        "false_positive_rate": fp / len(unknown),
        "median_query_ms": 1e3 * float(np.median(times)),
        "p95_query_ms": 1e3 * float(np.percentile(times, 95)),
        "median_known_query_ms": 1e3 * float(np.median(known_times)),
        "median_unknown_query_ms": 1e3 * float(np.median(times[len(known_times) :])),
        "hard_queries": len(hard),
        "hard_accept_rate": hard_right / len(hard),
        "hard_tree_top1_rate": hard_tree / len(hard),
    }
    # flat bag of words baseline
    t0 = time.perf_counter()
    allD = np.concatenate([t.descriptors for t in temps])
    sub = allD[rng.choice(len(allD), min(len(allD), 30_000), replace=False)]
    # cv2.BOWKMeansTrainer / BOWImgDescriptorExtractor are absent from this opencv-python
    # (5.x headless); the same flat BoW from its parts: cv2.kmeans (k-means++, as
    # BOWKMeansTrainer calls it), nearest-word assignment by cv2.BFMatcher (as
    # BOWImgDescriptorExtractor does), an L1-normalised histogram, a linear L1 scan.
    _, _, vocab = cv2.kmeans(
        sub,
        a.words,
        None,
        (cv2.TERM_CRITERIA_MAX_ITER + cv2.TERM_CRITERIA_EPS, 10, 1e-3),
        1,
        cv2.KMEANS_PP_CENTERS,
    )
    bow = FlatBoW(vocab.astype(np.float32), np.zeros((0, a.words), np.float32))
    bow.histograms = np.array([bow.histogram(t.descriptors) for t in temps])
    out["bow_build_s"] = time.perf_counter() - t0
    bright, btimes = 0, []
    for s, _uv, d in queries:
        t0 = time.perf_counter()
        best = int(bow.query(d, 1)[0][0])
        btimes.append(time.perf_counter() - t0)
        bright += temps[best].label == s
    bhard = sum(temps[int(bow.query(d, 1)[0][0])].label == s for s, _uv, d in hard)
    out["bow_baseline"] = {
        "top1_rate": bright / len(queries),
        "hard_top1_rate": bhard / len(hard),
        "median_query_ms": 1e3 * float(np.median(btimes)),
    }
    # fine motion per frame
    T = sy.textured_template(10_000)
    fm = fine.FernsMatcher.train(T)
    K = sy.stereo_rig()[0]
    ft = []
    for _ in range(30):
        G = sy.random_homography(rng, (160, 120), max_rotation_deg=10)
        img = sy.warp_homography(T, G)
        t0 = time.perf_counter()
        m = fm.match(img)
        h = fine.find_homography(m["uv_template"], m["uv"])
        sols = fine.decompose(h["G"], K, m["uv_template"][h["inliers"]])
        if sols:
            fine.phase2_twist(
                sols[0], m["uv"][h["inliers"]], m["uv_template"][h["inliers"]], K, np.eye(3)
            )
        ft.append(time.perf_counter() - t0)
    out["fine_frame_ms_median"] = 1e3 * float(np.median(ft))
    res = [r for r in (sy.decomposition_trial(rng) for _ in range(300)) if r]
    out["decomposition"] = {
        "trials": len(res),
        "stereo_rate": float(np.mean([r["stereo"] for r in res])),
        "cheirality_rate": float(np.mean([r["cheirality"] for r in res])),
    }
    print(json.dumps(out, indent=2))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
