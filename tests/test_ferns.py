"""Random ferns (cpp/include/camproj/ferns.hpp) against the numpy twin, and their matches
on a synthetic textured template under known homographies."""

import numpy as np
import pytest

from camproj import _core
from camproj.g2f import fine
from camproj.g2f import synthetic as sy
from camproj.reference import ferns as ref


@pytest.fixture(scope="module")
def template():
    return sy.textured_template(3)


def test_the_warp_equals_the_twin(template):
    rng = np.random.default_rng(0)
    for _ in range(5):
        A = np.array([[1, 0, 0], [0, 1, 0.0]]) + rng.normal(0, [0.15, 0.15, 8], (2, 3))
        assert np.array_equal(_core.ferns_warp(template, A, 7), ref.warp(template, A, 7))


@pytest.mark.parametrize("seed", [0, 1])
def test_training_and_classification_equal_the_twin(template, seed):
    kp = fine.fast_keypoints(template, 60, 18)
    pairs, warps = fine.ferns_draws(12, 8, 15, 40, (159.5, 119.5), seed)
    a = _core.ferns_train(template, kp, pairs, warps, background=100)
    b = ref.ferns_train(template, kp, pairs, warps, background=100)
    assert np.array_equal(a.counts, b.counts)  # the same warps, box sums and counting
    assert np.array_equal(a.class_samples, b.class_samples)
    assert a.class_samples.min() > 0 and np.median(a.class_samples) > 30
    assert np.allclose(a.log_prob, b.log_prob, rtol=1e-6, atol=0)
    image = ref.warp(template, np.ascontiguousarray(warps[3]), 100)
    q = fine.fast_keypoints(image, 200, 18, 15)
    q = np.vstack([q, [[2, 2]]]).astype(np.int32)  # one keypoint whose patch leaves the image
    ra, rb = _core.ferns_classify(a, image, q), ref.ferns_classify(b, image, q)
    assert np.array_equal(ra["cls"], rb["cls"])
    assert np.allclose(ra["score"][:-1], rb["score"][:-1], rtol=1e-6)
    assert np.allclose(ra["margin"], rb["margin"], atol=1e-4)
    assert ra["cls"][-1] == -1


def test_matches_under_known_homographies(template):
    import cv2

    fm = fine.FernsMatcher.train(template, n_warps=300, seed=0)
    rng = np.random.default_rng(0)
    precision, recall = [], []
    for _ in range(6):
        G = sy.random_homography(rng, (160, 120))
        image = sy.warp_homography(template, G)
        image = np.clip(image + rng.normal(0, 3, image.shape), 0, 255).astype(np.uint8)
        r = fm.match(image)
        proj = cv2.perspectiveTransform(r["uv_template"][None], G)[0]
        ok = np.linalg.norm(proj - r["uv"], axis=1) < 3.0
        vis = cv2.perspectiveTransform(fm.template_kp[None].astype(np.float64), G)[0]
        n_vis = int(((vis > 20) & (vis < [300, 220])).all(axis=1).sum())
        precision.append(ok.mean())
        recall.append(ok.sum() / n_vis)
        h = fine.find_homography(r["uv_template"], r["uv"])
        corners = np.array([[[40, 40], [280, 40], [280, 200], [40, 200]]], np.float64)
        err = np.linalg.norm(
            cv2.perspectiveTransform(corners, h["G"]) - cv2.perspectiveTransform(corners, G),
            axis=2,
        )
        assert err.max() < 4.0  # corners extrapolated 40 px inside the border
    # measured 0.81-0.91 precision, 0.80-0.84 recall (seed 0)
    assert np.mean(precision) > 0.7 and np.mean(recall) > 0.6


def test_an_unrelated_image_gives_few_confident_matches(template):
    fm = fine.FernsMatcher.train(template, n_warps=150, seed=0)
    other = sy.textured_template(99)
    r = fm.match(other)
    h = fine.find_homography(r["uv_template"], r["uv"])
    assert h["G"] is None or h["inliers"].sum() < 15


def test_bad_input_raises(template):
    kp = fine.fast_keypoints(template, 10, 18)
    pairs, warps = fine.ferns_draws(4, 6, 15, 5, (160, 120), 0)
    with pytest.raises(TypeError, match="template"):
        _core.ferns_train(template.astype(np.float32), kp, pairs, warps)
    with pytest.raises(ValueError, match="pairs"):
        _core.ferns_train(template, kp, pairs * 3, warps)
    with pytest.raises(ValueError, match="warps"):
        _core.ferns_train(template, kp, pairs, np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match="keypoints"):
        _core.ferns_train(template, np.zeros((3, 3), np.int32), pairs, warps)
    m = _core.ferns_train(template, kp, pairs, warps)
    with pytest.raises(TypeError, match="keypoints"):
        _core.ferns_classify(m, template, kp.astype(np.float64))
