"""Arrow features and KLT (seed §4.3, §5.3): C++ core vs numpy twin vs truth vs OpenCV.

§4.3: "The arrow is then easily recovered as the difference between the two images" and
its segments ab, ac, ad, "detected using the Hough transform", meet at the vertex a.
§5.3: "The feature points are tracked using KLT tracker". Synthetic arrows are drawn with
design.arrow_segments in the table frame (w, w'), carried into a 640x480 image by a
homography of a camera above the table (image x ~ w', y ~ w, then an in-plane rotation and
a perspective), drawn with _core.draw_segments, on noise and clutter in the difference.
"""

from __future__ import annotations

import numpy as np
import pytest

from camproj import _core
from camproj.feedback.design import arrow_segments
from camproj.reference import track as ref

H, W = 480, 640


def arrow_homography(rng: np.random.Generator) -> np.ndarray:
    """(w', w) metres -> image pixels: x ~ w', y ~ w, rotated, perspective, placed."""
    s = rng.uniform(1500.0, 2500.0)  # px per metre
    a = rng.uniform(0.0, 2.0 * np.pi)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    Hm = np.eye(3)
    Hm[:2, :2] = s * R
    Hm[2, :2] = rng.uniform(-1.5, 1.5, 2)  # perspective (1/m)
    Hm[:2, 2] = [W / 2 + rng.uniform(-80, 80), H / 2 + rng.uniform(-60, 60)]
    return Hm


def to_image(Hm: np.ndarray, pts_w: np.ndarray) -> np.ndarray:
    """Points (.., 2) in (w, w') through Hm, which takes (w', w, 1)."""
    p = np.asarray(pts_w).reshape(-1, 2)
    q = np.column_stack([p[:, 1], p[:, 0], np.ones(len(p))]) @ Hm.T
    return (q[:, :2] / q[:, 2:]).reshape(np.shape(pts_w))


def arrow_scene(rng: np.random.Generator, segments: slice = slice(0, 3)):
    """(diff uint8, truth dict a, b, c, d) for one random arrow."""
    L = rng.uniform(0.06, 0.1)
    segs_w = arrow_segments(L, 0.0) - np.array([L / 2, 0.0])  # centred on the shaft
    Hm = arrow_homography(rng)
    segs = to_image(Hm, segs_w)
    art = np.zeros((H, W), np.uint8)
    width = rng.uniform(3.0, 5.0)
    _core.draw_segments(art, np.ascontiguousarray(segs[segments]), np.full(3, width)[segments])
    yy, xx = np.mgrid[0:H, 0:W]
    background = 90 + 60 * np.sin(xx / 7.0) * np.cos(yy / 11.0) + rng.normal(0, 20, (H, W))
    gain = rng.uniform(0.6, 0.9)
    with_arrow = background + gain * art + rng.normal(0, 3, (H, W))
    blank = background + rng.normal(0, 3, (H, W))
    diff = np.abs(with_arrow - blank)
    # clutter in the difference: faint texture change and a few small bright blobs
    diff += 12 * (1 + np.sin(xx / 5.0 + yy / 9.0))
    for _ in range(8):
        cx, cy, r = rng.uniform(0, W), rng.uniform(0, H), rng.uniform(1.5, 3.5)
        diff[(xx - cx) ** 2 + (yy - cy) ** 2 <= r * r] = 200
    diff = np.clip(np.rint(diff), 0, 255).astype(np.uint8)
    (a, b), (_, c), (_, d) = segs
    return diff, {"a": a, "b": b, "c": c, "d": d}


@pytest.mark.parametrize("seed", range(12))
def test_arrow_features_truth_labels_and_twin(seed):
    diff, truth = arrow_scene(np.random.default_rng(seed))
    got = _core.arrow_features(diff)
    twin = ref.arrow_features(diff)
    assert got["ok"], got["reason"]
    assert twin["ok"], twin["reason"]
    for k in "abcd":
        assert np.hypot(*(got[k] - truth[k])) < 1.5, (k, got[k], truth[k])
        assert np.hypot(*(got[k] - twin[k])) < 1.0, (k, got[k], twin[k])
    seg = got["segments"]
    assert seg.shape == (3, 2, 2) and seg.dtype == np.float64
    np.testing.assert_array_equal(seg[:, 0], np.tile(got["a"], (3, 1)))
    np.testing.assert_array_equal(seg[:, 1], np.array([got["b"], got["c"], got["d"]]))


def test_arrow_c_is_design_c_with_negative_cross():
    """c is design.arrow_segments' +w' head end; (b - a) x (c - a) < 0 in the image."""
    rng = np.random.default_rng(100)
    diff, truth = arrow_scene(rng)
    got = _core.arrow_features(diff)
    a, b, c, d = (got[k] for k in "abcd")
    assert (b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0] < 0
    assert (b - a)[0] * (d - a)[1] - (b - a)[1] * (d - a)[0] > 0
    assert np.hypot(*(c - truth["c"])) < 1.5


@pytest.mark.parametrize("fn", [_core.arrow_features, ref.arrow_features])
def test_arrow_failures(fn):
    rng = np.random.default_rng(7)
    two, _ = arrow_scene(rng, slice(1, 3))  # the head only: two segments
    out = fn(two)
    assert out["ok"] is False and "segments" in out["reason"]
    assert np.all(np.isnan(out["a"]))
    empty = np.zeros((H, W), np.uint8)
    out = fn(empty)
    assert out["ok"] is False and out["reason"]
    one = np.zeros((H, W), np.uint8)
    _core.draw_segments(one, np.array([[[100.0, 100.0], [300.0, 200.0]]]), np.array([4.0]))
    assert fn(one)["ok"] is False
    parallel = np.zeros((H, W), np.uint8)
    segs = np.array([[[100.0, 100.0 + 40 * i], [400.0, 100.0 + 40 * i]] for i in range(3)])
    _core.draw_segments(parallel, segs, np.full(3, 4.0))
    assert fn(parallel)["ok"] is False
    noise = (rng.random((H, W)) < 0.5).astype(np.uint8) * 255
    assert fn(noise)["ok"] is False


def test_arrow_bad_inputs():
    with pytest.raises(TypeError):
        _core.arrow_features(np.zeros((H, W), np.float32))
    with pytest.raises(TypeError):
        _core.arrow_features([[0, 1], [2, 3]])
    with pytest.raises(ValueError):
        _core.arrow_features(np.zeros((H, W, 3), np.uint8))
    with pytest.raises(ValueError):
        _core.arrow_features(np.zeros((H, W * 2), np.uint8)[:, ::2])
    with pytest.raises(ValueError):
        _core.arrow_features(np.zeros((H, W), np.uint8), threshold=0)
    with pytest.raises(ValueError):
        _core.arrow_features(np.zeros((H, W), np.uint8), band=-1.0)
    with pytest.raises(TypeError):
        _core.arrow_features(np.zeros((H, W), np.uint8), 40)  # keyword-only


# ---------------------------------------------------------------------------------------
# KLT


def texture(rng: np.random.Generator, h: int = H, w: int = W) -> np.ndarray:
    """A smooth random texture (float, ~[20, 235]) as a function sampled anywhere."""
    k = 40
    fx, fy = rng.uniform(-0.25, 0.25, (2, k))
    ph = rng.uniform(0, 2 * np.pi, k)
    amp = rng.uniform(5, 15, k)

    def f(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        v = 128 + np.tensordot(
            amp, np.sin(fx[:, None, None] * x + fy[:, None, None] * y + ph[:, None, None]), 1
        )
        return np.clip(v * 0.6 + 51, 0, 255)

    return f


def warped_pair(rng: np.random.Generator, shift: np.ndarray, A: np.ndarray | None = None):
    """prev(x) = f(x); next(x) = f(M^-1 (x - c) + c - shift) (next = prev moved by M, shift)."""
    f = texture(rng)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    prev = np.rint(f(xx, yy)).astype(np.uint8)
    M = np.eye(2) if A is None else A
    Mi = np.linalg.inv(M)
    c = np.array([W / 2, H / 2])
    dx, dy = xx - c[0] - shift[0], yy - c[1] - shift[1]
    sx = Mi[0, 0] * dx + Mi[0, 1] * dy + c[0]
    sy = Mi[1, 0] * dx + Mi[1, 1] * dy + c[1]
    nxt = np.rint(f(sx, sy)).astype(np.uint8)

    def motion(p: np.ndarray) -> np.ndarray:
        return (p - c) @ M.T + c + shift

    return prev, nxt, motion


def klt_points(rng: np.random.Generator, n: int = 8) -> np.ndarray:
    return np.column_stack([rng.uniform(80, W - 80, n), rng.uniform(80, H - 80, n)])


@pytest.mark.parametrize("seed", range(6))
def test_klt_shift_truth_twin_and_opencv(seed):
    rng = np.random.default_rng(seed)
    shift = rng.uniform(-1, 1, 2) * rng.uniform(0.3, 15.0) / np.sqrt(2)
    A = None
    if seed % 2:
        a = rng.uniform(-0.005, 0.005)
        A = (1 + rng.uniform(-0.005, 0.005)) * np.array(
            [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
        )
    prev, nxt, motion = warped_pair(rng, shift, A)
    pts = klt_points(rng)
    got, st, err = _core.klt_track(prev, nxt, pts)
    assert got.shape == (len(pts), 2) and st.dtype == bool and err.shape == (len(pts),)
    assert st.all()
    truth = motion(pts)
    assert np.abs(got - truth).max() < 0.05, np.abs(got - truth).max()
    tw, tst, terr = ref.klt_track(prev, nxt, pts)
    np.testing.assert_array_equal(st, tst)
    assert np.abs(got - tw).max() < 1e-3
    np.testing.assert_allclose(err, terr, atol=1e-6)
    cv2 = pytest.importorskip("cv2")
    cvp, cst, _ = cv2.calcOpticalFlowPyrLK(
        prev,
        nxt,
        pts.astype(np.float32).reshape(-1, 1, 2),
        None,
        winSize=(21, 21),
        maxLevel=3,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 0.01),
    )
    assert cst.all()
    assert np.abs(cvp.reshape(-1, 2) - got).max() < 0.1


def test_klt_points_leaving_the_image_are_lost():
    rng = np.random.default_rng(11)
    shift = np.array([12.0, -9.5])
    prev, nxt, _ = warped_pair(rng, shift)
    pts = np.array([[W - 5.0, 200.0], [300.0, 4.0], [320.0, 240.0], [np.nan, 10.0]])
    for fn in (_core.klt_track, ref.klt_track):
        out, st, err = fn(prev, nxt, pts)
        assert st.tolist() == [False, False, True, False]
        assert np.isnan(err[[0, 1, 3]]).all() and np.isfinite(err[2])
        assert np.abs(out[2] - (pts[2] + shift)).max() < 0.05


def test_klt_flat_image_is_ill_conditioned():
    flat = np.full((H, W), 100, np.uint8)
    for fn in (_core.klt_track, ref.klt_track):
        _, st, _ = fn(flat, flat, np.array([[320.0, 240.0]]))
        assert not st.any()
    # a horizontal ramp: G is rank one
    ramp = np.tile(np.arange(W, dtype=np.float64) * 0.3, (H, 1)).astype(np.uint8)
    _, st, _ = _core.klt_track(ramp, ramp, np.array([[320.0, 240.0]]))
    assert not st.any()


def test_pyramid_twin_matches_opencv():
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(3)
    for shape in [(480, 640), (37, 51), (5, 3), (1, 7)]:
        img = rng.integers(0, 256, shape, dtype=np.uint8)
        np.testing.assert_array_equal(ref.pyr_down(img), cv2.pyrDown(img))


@pytest.mark.parametrize("shape", [(37, 51), (123, 97), (480, 640)])
def test_klt_lazy_pyramid_matches_twin_on_odd_sizes_and_borders(shape):
    """The C++ builds pyramid levels only in the row bands it samples; the twin builds whole
    levels. Odd sizes (reflected borders), points near the edges and a lone point (few bands
    computed) must agree with the twin."""
    h, w = shape
    rng = np.random.default_rng(h)
    f = texture(rng)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    prev = np.rint(f(xx, yy)).astype(np.uint8)
    nxt = np.rint(f(xx - 1.7, yy + 2.3)).astype(np.uint8)
    pts = np.array([[w / 2, h / 2], [3.0, 4.0], [w - 6.0, h - 3.0], [w / 3, 2.0]])
    for levels in (0, 1, 3):
        for sel in (slice(0, 1), slice(0, 4)):
            got = _core.klt_track(prev, nxt, pts[sel], levels=levels)
            tw = ref.klt_track(prev, nxt, pts[sel], levels=levels)
            np.testing.assert_array_equal(got[1], tw[1])
            assert np.abs(got[0] - tw[0]).max() < 1e-6, (levels, sel)
            np.testing.assert_allclose(got[2], tw[2], atol=1e-6)


def test_klt_bad_inputs():
    img = np.zeros((H, W), np.uint8)
    pts = np.zeros((2, 2))
    with pytest.raises(TypeError):
        _core.klt_track(img.astype(np.float32), img, pts)
    with pytest.raises(TypeError):
        _core.klt_track(img, img, pts.astype(np.float32))
    with pytest.raises(ValueError):
        _core.klt_track(img, img[:, :100].copy(), pts)
    with pytest.raises(ValueError):
        _core.klt_track(img, img, np.zeros((2, 3)))
    with pytest.raises(ValueError):
        _core.klt_track(img, img, pts, window=20)
    with pytest.raises(ValueError):
        _core.klt_track(img, img, pts, levels=-1)
    with pytest.raises(ValueError):
        _core.klt_track(img, img, pts, epsilon=0.0)
    out, st, err = _core.klt_track(img, img, np.zeros((0, 2)))
    assert out.shape == (0, 2) and st.shape == (0,) and err.shape == (0,)
