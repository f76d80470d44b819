"""Saliency kernel (Itti et al. 1998 + disparity, seed §3.3, weighted as in seed §2.2):
C++ core vs numpy twin, model properties, the p(M) / W(M) / N(.) building blocks, bad input.

Scenes are synthetic (camproj.reference.saliency.synthetic_table_scene): a beige table with
coloured boxes, a sphere and a cylinder, and a disparity map that is nonzero on the objects
only (the pre-processed disparity of seed Fig. 3(d)).
"""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from camproj import _core
from camproj.reference import saliency as ref

IMPLS = {"cpp": _core.saliency, "ref": ref.saliency}
impl_params = pytest.mark.parametrize("impl", list(IMPLS), ids=list(IMPLS))
# Stated tolerances of the C++ / twin agreement (in practice the maps agree bit for bit).
SAL_ATOL = 1e-3
CONS_ATOL = 1e-3
WEIGHT_RTOL = 1e-3
SIZES = [(480, 640), (240, 320), (64, 64), (132, 100), (484, 644)]


def uniform(H: int = 240, W: int = 320, colour=(128, 128, 128)) -> np.ndarray:
    rgb = np.empty((H, W, 3), np.uint8)
    rgb[...] = colour
    return rgb


def blob_mask(H: int, W: int, cy: float, cx: float, r: float) -> np.ndarray:
    y, x = np.mgrid[0:H, 0:W]
    return (y - cy) ** 2 + (x - cx) ** 2 < r * r


def level2_box(mask: np.ndarray, margin: int = 1) -> np.ndarray:
    """The level-2 pixels (H/4, W/4) that overlap ``mask``, dilated by ``margin``."""
    H, W = mask.shape
    m = mask.reshape(H // 4, 4, W // 4, 4).any(axis=(1, 3))
    out = m.copy()
    for dy in range(-margin, margin + 1):
        for dx in range(-margin, margin + 1):
            out |= np.roll(np.roll(m, dy, 0), dx, 1)
    return out


@pytest.fixture(scope="module")
def scene640():
    return ref.synthetic_table_scene(480, 640, seed=0)


# ----------------------------------------------------------------- C++ equals the twin
@pytest.mark.parametrize("size", SIZES, ids=[f"{w}x{h}" for h, w in SIZES])
def test_cpp_equals_twin_table_scene(size):
    H, W = size
    rgb, disp = ref.synthetic_table_scene(H, W, seed=H + W)
    s_c, c_c, w_c = _core.saliency(rgb, disp)
    s_r, c_r, w_r = ref.saliency(rgb, disp)
    assert s_c.shape == s_r.shape == (H // 4, W // 4) and s_c.dtype == np.float32
    assert c_c.shape == c_r.shape == (4, H // 4, W // 4) and c_c.dtype == np.float32
    assert w_c.shape == w_r.shape == (4,) and w_c.dtype == np.float32
    assert np.abs(s_c - s_r).max() <= SAL_ATOL
    assert np.abs(c_c - c_r).max() <= CONS_ATOL
    np.testing.assert_allclose(w_c, w_r, rtol=WEIGHT_RTOL, atol=1e-6)
    assert s_c.max() == 1.0 and s_c.min() >= 0.0


def test_cpp_is_a_bitwise_twin(scene640):
    """The design goal behind the tolerances: every float operation is the same, so N(.)'s
    local-maximum decisions are the same and the maps agree exactly."""
    rgb, disp = scene640
    s_c, c_c, w_c = _core.saliency(rgb, disp)
    s_r, c_r, w_r = ref.saliency(rgb, disp)
    assert np.array_equal(c_c, c_r)
    np.testing.assert_allclose(w_c, w_r, rtol=1e-6)
    assert np.abs(s_c - s_r).max() <= 1e-6


@pytest.mark.parametrize("tau", [0.0, 0.3, 0.75])
def test_cpp_equals_twin_weight_tau(scene640, tau):
    rgb, disp = scene640
    s_c, c_c, w_c = _core.saliency(rgb, disp, weight_tau=tau)
    s_r, c_r, w_r = ref.saliency(rgb, disp, weight_tau=tau)
    np.testing.assert_allclose(w_c, w_r, rtol=WEIGHT_RTOL, atol=1e-6)
    assert np.abs(s_c - s_r).max() <= SAL_ATOL


def test_baseline_isa_gives_the_same_bits(tmp_path, scene640):
    """CAMPROJ_SALIENCY_ISA=baseline forces the SSE2 / scalar kernels (the default picks AVX2
    where the CPU has it): both must give the same bits."""
    rgb, disp = scene640
    np.savez(tmp_path / "in.npz", rgb=rgb, disp=disp)
    code = (
        "import numpy as np; from camproj import _core; "
        f"d = np.load({str(tmp_path / 'in.npz')!r}); "
        "s, c, w = _core.saliency(d['rgb'], d['disp']); "
        f"np.savez({str(tmp_path / 'out.npz')!r}, s=s, c=c, w=w)"
    )
    env = dict(os.environ, CAMPROJ_SALIENCY_ISA="baseline")
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
    base = np.load(tmp_path / "out.npz")
    s, c, w = _core.saliency(rgb, disp)
    assert np.array_equal(base["c"], c)
    assert np.array_equal(base["s"], s)
    assert np.array_equal(base["w"], w)


def test_workspace_reuse_across_sizes(scene640):
    rgb, disp = scene640
    first = _core.saliency(rgb, disp)
    small = ref.synthetic_table_scene(132, 100, seed=3)
    _core.saliency(*small)
    again = _core.saliency(rgb, disp)
    for a, b in zip(first, again):
        assert np.array_equal(a, b)
    np.testing.assert_array_equal(_core.saliency(*small)[1], ref.saliency(*small)[1])


def test_cpp_runs_in_threads(scene640):
    rgb, disp = scene640
    other = ref.synthetic_table_scene(240, 320, seed=5)
    want = {0: _core.saliency(rgb, disp), 1: _core.saliency(*other)}
    got = {}

    def work(k: int) -> None:
        for _ in range(3):
            got[k] = _core.saliency(rgb, disp) if k == 0 else _core.saliency(*other)

    threads = [threading.Thread(target=work, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in (0, 1):
        for a, b in zip(want[k], got[k]):
            assert np.array_equal(a, b)


def test_outputs_are_consistent(scene640):
    """weights are W(M) of the returned conspicuity maps, saliency is sum W M scaled."""
    rgb, disp = scene640
    for tau in (0.5, 0.2):
        s, c, w = _core.saliency(rgb, disp, weight_tau=tau)
        want_w = [ref.feature_weight(m, tau) for m in c]
        np.testing.assert_allclose(w, want_w, rtol=1e-6, atol=1e-7)
        wsum = np.tensordot(w.astype(np.float64), c.astype(np.float64), axes=1)
        np.testing.assert_allclose(s, wsum / wsum.max(), atol=1e-6)
        assert np.all(c >= 0) and np.all(c <= 1)


def test_agrees_with_the_opencv_peer(scene640):
    """The bench's OpenCV-Python peer (cv2.pyrDown / filter2D / resize / dilate) is an
    independent implementation of the same model: its rounding differs, so N(.) can pick
    slightly different local maxima, but the maps must agree closely."""
    cv2 = pytest.importorskip("cv2")
    path = Path(__file__).resolve().parents[1] / "bench" / "entries_saliency.py"
    sys.path.insert(0, str(path.parent))
    try:
        spec = importlib.util.spec_from_file_location("_entries_saliency_for_test", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(path.parent))
    assert cv2 is not None
    rgb, disp = scene640
    s_p, c_p, w_p = mod.opencv_saliency(rgb, disp)
    s_c, c_c, w_c = _core.saliency(rgb, disp)
    for i in range(4):
        assert np.corrcoef(c_p[i].ravel(), c_c[i].ravel())[0, 1] > 0.999
    assert np.corrcoef(s_p.ravel(), s_c.ravel())[0, 1] > 0.999
    np.testing.assert_allclose(w_p[:3], w_c[:3], rtol=0.01, atol=1e-3)
    # The disparity is exactly 0 on the table, so its coarse feature maps have plateaus
    # (at the image corners D_c = 0 and up(D_s) is clamped to an edge pixel). The exact
    # kernels' x4 bilinear step turns such a plateau into a 1-ulp ripple of many local
    # maxima, cv2.resize keeps it flat (one): N(.) of the (4, 7) map differs by 30% and
    # W_D by 1.7% here (0.888 vs 0.903), so the disparity weight gets 3%.
    np.testing.assert_allclose(w_p[3], w_c[3], rtol=0.03)


# --------------------------------------------------------------------- model properties
@impl_params
def test_lone_coloured_blob_is_the_maximum(impl):
    H, W = 240, 320
    rgb = uniform(H, W, (120, 120, 120))
    blob = blob_mask(H, W, 150, 90, 10)
    rgb[blob] = (230, 30, 30)
    s, c, w = IMPLS[impl](rgb, np.zeros((H, W), np.float32))
    iy, ix = np.unravel_index(np.argmax(s), s.shape)
    assert level2_box(blob)[iy, ix]
    assert s.max() == 1.0
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(c)) and np.all(np.isfinite(w))
    # far from the blob little is salient: only the coarse surround scales' tails reach
    # there (conspicuity maps are scaled to [0, 1], not peak-suppressed by Itti's N)
    far = ~level2_box(blob, margin=12)
    assert s[far].max() < 0.1
    assert c[3].max() == 0 and w[3] == 0  # no disparity, no disparity feature


@impl_params
@pytest.mark.parametrize("colour", [(128, 128, 128), (210, 185, 140), (0, 0, 0), (255, 0, 0)])
def test_uniform_image_has_zero_saliency(impl, colour):
    H, W = 120, 160
    s, c, w = IMPLS[impl](uniform(H, W, colour), np.zeros((H, W), np.float32))
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(c)) and np.all(np.isfinite(w))
    assert np.all(s == 0)
    assert np.all(w == 0)  # a map that is flat (or zero) carries no information
    assert np.all(c[[0, 2, 3]] == 0)  # intensity, orientation, disparity: rounding noise floored


@impl_params
def test_disparity_only_object_is_salient(impl):
    H, W = 240, 320
    rgb = uniform(H, W, (140, 130, 110))
    disp = np.zeros((H, W), np.float32)
    obj = np.zeros((H, W), bool)
    obj[100:150, 200:260] = True
    disp[obj] = 25.0
    s, c, w = IMPLS[impl](rgb, disp)
    assert w[3] > 0.5 and np.all(w[:3] == 0)
    assert s.max() == 1.0
    np.testing.assert_allclose(s, c[3], atol=1e-6)  # S = W3 M3 / max(W3 M3)
    iy, ix = np.unravel_index(np.argmax(s), s.shape)
    assert level2_box(obj, margin=0)[iy, ix]
    assert s[27:36, 52:63].min() > 0.5  # level 2: rows 25..37, columns 50..64, blurred edges
    # Centre-surround maps have surround tails beyond the object, as the intensity and
    # colour maps do (test_lone_coloured_blob_is_the_maximum): s is no longer exactly 0
    # outside the object (which held while c[3] was the blurred mask itself), but low.
    assert s[~level2_box(obj, margin=4)].max() < 0.25


def table_scene_objects(H: int, W: int) -> dict:
    """The five objects of ``synthetic_table_scene(H, W)`` (its geometry), level-0 masks."""
    y, x = np.mgrid[0:H, 0:W]
    u, v = x / W, y / H
    return {
        "red box": (u >= 0.12) & (u < 0.27) & (v >= 0.42) & (v < 0.66),
        "blue box": (u >= 0.58) & (u < 0.70) & (v >= 0.38) & (v < 0.55),
        "green box": (u >= 0.38) & (u < 0.48) & (v >= 0.55) & (v < 0.82),
        "sphere": ((u - 0.82) * W) ** 2 + ((v - 0.72) * H) ** 2 < (0.075 * H) ** 2,
        "cylinder": (np.abs(u - 0.33) < 0.035) & (v > 0.36) & (v < 0.50),
    }


def _check_disparity_conspicuity(m: np.ndarray, objs: dict, disp: np.ndarray) -> None:
    """m (level 2) has a peak on every object and its high values only on objects."""
    for name, mask in objs.items():
        assert m[level2_box(mask, margin=0)].max() > 0.6, name
    near = level2_box(disp > 0, margin=1)
    assert m[~near].max() < 0.5  # between objects only the surround tails (0.43)


@impl_params
def test_disparity_conspicuity_peaks_on_objects(impl, scene640):
    """Disparity goes through the centre-surround maps like intensity: its conspicuity map
    peaks on each object and its seed 2.2 weight is comparable to the other features'.
    The object-only map itself (the disparity at level 2 scaled to [0, 1], the former
    conspicuity map) has nearly all its mass above tau max: W = -log p(M) ~ 0."""
    rgb, disp = scene640
    objs = table_scene_objects(*disp.shape)
    assert np.array_equal(np.logical_or.reduce(list(objs.values())), disp > 0)
    s, c, w = IMPLS[impl](rgb, disp)
    _check_disparity_conspicuity(c[3], objs, disp)
    assert w[3] > 0.5 and w[3] > 0.2 * w[:3].max()  # measured 0.90 vs 1.36, 0.93, 2.56
    object_only = ref.scale_to_unit(ref.pyr_down(ref.pyr_down(ref.disparity_feature(disp))))
    assert ref.feature_weight(object_only, 0.5) < 0.1  # measured 0.054


@impl_params
def test_disparity_only_objects_are_salient_with_uniform_colour(impl, scene640):
    """The table scene's disparity with a uniform image: depth alone makes every object
    salient."""
    _, disp = scene640
    H, W = disp.shape
    objs = table_scene_objects(H, W)
    s, c, w = IMPLS[impl](uniform(H, W, (150, 140, 120)), disp)
    assert np.all(w[:3] == 0) and w[3] > 0.5
    assert np.all(c[:3] == 0)
    _check_disparity_conspicuity(s, objs, disp)
    iy, ix = np.unravel_index(np.argmax(s), s.shape)
    assert level2_box(disp > 0, margin=0)[iy, ix]


@impl_params
def test_disparity_scale_does_not_matter(impl, scene640):
    rgb, disp = scene640
    base = IMPLS[impl](rgb, disp)
    for k in (2.0**-20, 8.0, 2.0**40):  # powers of two: exactly the same maps
        got = IMPLS[impl](rgb, (disp * np.float32(k)).astype(np.float32))
        for a, b in zip(base, got):
            assert np.array_equal(a, b)
    got = IMPLS[impl](rgb, (disp * np.float32(3.7)).astype(np.float32))
    np.testing.assert_allclose(got[1][3], base[1][3], atol=1e-5)


@impl_params
def test_invalid_disparity_counts_as_zero(impl, scene640):
    rgb, disp = scene640
    bad = disp.copy()
    rng = np.random.default_rng(1)
    holes = rng.random(disp.shape) < 0.02
    bad[holes] = np.nan
    bad[::97, ::89] = np.inf
    bad[5::101, 3::61] = -np.inf
    bad[7::53, 11::43] = -4.0
    bad[9::71, 13::37] = 3e37  # above the 1e30 cap
    bad[17::29, 19::31] = 1e-40  # denormal
    tiny = np.finfo(np.float32).tiny
    clean = np.where(np.isfinite(bad) & (bad >= tiny) & (bad <= 1e30), bad, 0).astype(np.float32)
    got = IMPLS[impl](rgb, bad)
    want = IMPLS[impl](rgb, clean)
    for a, b in zip(got, want):
        assert np.all(np.isfinite(a))
        assert np.array_equal(a, b)


def test_nan_disparity_everywhere():
    H, W = 64, 96
    rgb, _ = ref.synthetic_table_scene(H, W)
    disp = np.full((H, W), np.nan, np.float32)
    for impl in IMPLS.values():
        s, c, w = impl(rgb, disp)
        assert np.all(np.isfinite(s)) and c[3].max() == 0 and w[3] == 0


def test_weight_of_concentrated_map_exceeds_diffuse_map():
    """A map whose mass above tau * max is a small spot (on a low background) is rare,
    informative: W = -log p is large; a broad, diffuse map has most of its mass near its
    maximum: p is close to 1 and W small."""
    h, w = 120, 160
    y, x = np.mgrid[0:h, 0:w]
    concentrated = np.full((h, w), 0.05, np.float32)
    concentrated[58:62, 78:82] = 1.0
    diffuse = np.exp(-((y - 60.0) ** 2 + (x - 80.0) ** 2) / (2 * 60.0**2)).astype(np.float32)
    for tau in (0.3, 0.5, 0.7):
        for fw in (
            lambda m, t=tau: _core.saliency_feature_weight(m, weight_tau=t),
            lambda m, t=tau: ref.feature_weight(m, t),
        ):
            wc, wd = fw(concentrated), fw(diffuse)
            assert wc > wd > 0


@pytest.mark.parametrize(
    "impl",
    [lambda m, t: _core.saliency_feature_weight(m, weight_tau=t), ref.feature_weight],
    ids=["cpp", "ref"],
)
def test_p_and_w_on_hand_computed_maps(impl):
    m = np.array([[0.0, 1.0], [2.0, 4.0]], np.float32)
    # tau 0.5: threshold 2, only 4 is above (2 > 2 is false): p = 4 / 7
    assert impl(m, 0.5) == pytest.approx(-math.log(4.0 / 7.0), rel=1e-6)
    # tau 0.2: threshold 0.8: 1 + 2 + 4 above, p = 1, W = 0
    assert impl(m, 0.2) == 0.0
    # tau 0.3: threshold 1.2: 2 + 4 above, p = 6 / 7
    assert impl(m, 0.3) == pytest.approx(-math.log(6.0 / 7.0), rel=1e-6)
    assert impl(np.zeros((3, 3), np.float32), 0.5) == 0.0  # sum M = 0: W = 0
    assert impl(np.full((3, 4), 0.7, np.float32), 0.5) == 0.0  # flat: p = 1
    spot = np.zeros((10, 10), np.float32)
    spot[4, 4] = 3.0
    assert impl(spot, 0.9) == 0.0  # all the mass is the one spot


@pytest.mark.parametrize(
    "norm",
    [lambda m, f=0.0: _core.saliency_normalize(m, floor=f), ref.normalize],
    ids=["cpp", "ref"],
)
def test_itti_normalisation_on_hand_maps(norm):
    z = np.zeros((9, 11), np.float32)
    one = z.copy()
    one[4, 5] = 2.0
    np.testing.assert_array_equal(norm(one), one / 2)  # a lone peak: scaled to 1, kept
    two = z.copy()
    two[2, 2] = two[6, 8] = 3.0
    np.testing.assert_array_equal(norm(two), z)  # two equal peaks: mbar = 1, suppressed
    pair = z.copy()
    pair[2, 2], pair[6, 8] = 4.0, 2.0
    np.testing.assert_allclose(norm(pair), pair / 4 * (1 - 0.5) ** 2, rtol=1e-6)
    low = pair.copy()
    low[6, 8] = 0.1  # below 0.05 * max: not a local maximum
    np.testing.assert_allclose(norm(low), low / 4, rtol=1e-6)
    plateau = z.copy()
    plateau[3:6, 3:7] = 1.0  # a plateau is one local maximum (its first pixel)
    np.testing.assert_array_equal(norm(plateau), plateau)
    ridge = z.copy()
    ridge[1, :] = 1.0
    ridge[7, 2] = 0.5
    np.testing.assert_allclose(norm(ridge), ridge * 0.25, rtol=1e-6)
    np.testing.assert_array_equal(norm(z), z)  # an all-zero map stays zero
    np.testing.assert_array_equal(norm(one * 1e-5, 1e-4), z)  # below the floor: zero
    # the border pixels count (neighbours outside the map do not)
    corner = z.copy()
    corner[0, 0], corner[8, 10] = 1.0, 0.5
    np.testing.assert_allclose(norm(corner), corner * 0.25, rtol=1e-6)


def test_normalisation_cpp_equals_twin_on_random_maps():
    rng = np.random.default_rng(7)
    for shape in [(16, 16), (37, 23), (120, 160), (1, 9), (5, 1)]:
        m = rng.random(shape).astype(np.float32) ** 3
        m[rng.random(shape) < 0.3] = 0
        np.testing.assert_array_equal(_core.saliency_normalize(m), ref.normalize(m))
        q = np.round(m * 4) / 4  # many ties
        np.testing.assert_array_equal(_core.saliency_normalize(q), ref.normalize(q))


def test_pyramid_and_resize_match_opencv():
    """The twin's pyr_down and resize are cv2.pyrDown / cv2.resize INTER_LINEAR up to
    float rounding (the C++ evaluates its own loops so that the twin is exact)."""
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(2)
    for shape in [(480, 640), (15, 20), (3, 5), (2, 2)]:
        a = rng.random(shape).astype(np.float32)
        np.testing.assert_allclose(ref.pyr_down(a), cv2.pyrDown(a), atol=2e-6)
    for src, dst in [((15, 20), (120, 160)), ((60, 80), (120, 160)), ((2, 3), (30, 40))]:
        a = rng.random(src).astype(np.float32)
        np.testing.assert_allclose(
            ref.resize(a, dst), cv2.resize(a, dst[::-1], interpolation=cv2.INTER_LINEAR), atol=2e-6
        )
    kernels = ref.gabor_kernels_2d()
    a = rng.random((60, 80)).astype(np.float32)
    sep = ref.orientation_maps(a)
    for t, deg in enumerate(ref.ORIENTATIONS_DEG):
        assert abs(float(kernels[deg].astype(np.float64).sum())) < 1e-6  # zero mean
        full = np.abs(cv2.filter2D(a, cv2.CV_32F, kernels[deg]))
        np.testing.assert_allclose(sep[t], full, atol=2e-6)


def test_gabor_orientation_selectivity():
    """0 deg responds to vertical bars (intensity varying along x), 90 deg to horizontal."""
    h, w = 40, 40
    x = np.arange(w)
    vertical = np.tile((np.cos(2 * np.pi * x / ref.GABOR_LAMBDA) > 0).astype(np.float32), (h, 1))
    o = ref.orientation_maps(vertical)
    inner = (slice(8, -8), slice(8, -8))
    e = [float(m[inner].mean()) for m in o]
    assert e[0] > 5 * max(e[1], e[2], e[3])
    o = ref.orientation_maps(np.ascontiguousarray(vertical.T))
    e = [float(m[inner].mean()) for m in o]
    assert e[2] > 5 * max(e[0], e[1], e[3])


# ---------------------------------------------------------------------------- bad input
def _ok():
    return uniform(64, 64), np.zeros((64, 64), np.float32)


BAD_TYPE = {
    "rgb_float": lambda: (np.zeros((64, 64, 3), np.float32), _ok()[1]),
    "rgb_uint16": lambda: (np.zeros((64, 64, 3), np.uint16), _ok()[1]),
    "rgb_list": lambda: ([[[0, 0, 0]] * 64] * 64, _ok()[1]),
    "disp_float64": lambda: (_ok()[0], np.zeros((64, 64))),
    "disp_uint8": lambda: (_ok()[0], np.zeros((64, 64), np.uint8)),
}

BAD_VALUE = {
    "rgb_gray": lambda: (np.zeros((64, 64), np.uint8), _ok()[1]),
    "rgb_rgba": lambda: (np.zeros((64, 64, 4), np.uint8), _ok()[1]),
    "width_not_multiple_of_4": lambda: (uniform(64, 66), np.zeros((64, 66), np.float32)),
    "height_not_multiple_of_4": lambda: (uniform(70, 64), np.zeros((70, 64), np.float32)),
    "too_small": lambda: (uniform(60, 64), np.zeros((60, 64), np.float32)),
    "too_narrow": lambda: (uniform(64, 32), np.zeros((64, 32), np.float32)),
    "disp_shape": lambda: (uniform(64, 64), np.zeros((64, 68), np.float32)),
    "disp_3d": lambda: (uniform(64, 64), np.zeros((64, 64, 1), np.float32)),
    "rgb_non_contiguous": lambda: (uniform(64, 128)[:, ::2], np.zeros((64, 64), np.float32)),
    "disp_non_contiguous": lambda: (uniform(64, 64), np.zeros((64, 128), np.float32)[:, ::2]),
    "disp_fortran": lambda: (uniform(64, 64), np.asfortranarray(np.zeros((64, 64), np.float32))),
}


@impl_params
@pytest.mark.parametrize("case", list(BAD_TYPE))
def test_wrong_dtype_raises_type_error(impl, case):
    rgb, disp = BAD_TYPE[case]()
    with pytest.raises(TypeError):
        IMPLS[impl](rgb, disp)


@impl_params
@pytest.mark.parametrize("case", list(BAD_VALUE))
def test_bad_shape_or_layout_raises_value_error(impl, case):
    rgb, disp = BAD_VALUE[case]()
    with pytest.raises(ValueError):
        IMPLS[impl](rgb, disp)


@impl_params
@pytest.mark.parametrize("tau", [-0.1, 1.0, 1.5, float("nan"), float("inf")])
def test_bad_weight_tau_raises_value_error(impl, tau):
    rgb, disp = _ok()
    with pytest.raises(ValueError):
        IMPLS[impl](rgb, disp, weight_tau=tau)


def test_building_blocks_reject_bad_input():
    with pytest.raises(TypeError):
        _core.saliency_normalize(np.zeros((4, 4)))
    with pytest.raises(ValueError):
        _core.saliency_normalize(np.zeros(4, np.float32))
    with pytest.raises(ValueError):
        _core.saliency_normalize(np.full((4, 4), -1.0, np.float32))
    with pytest.raises(ValueError):
        _core.saliency_normalize(np.zeros((4, 4), np.float32), floor=-1.0)
    with pytest.raises(ValueError):
        _core.saliency_feature_weight(np.zeros((4, 4), np.float32), weight_tau=1.0)
    with pytest.raises(ValueError):
        _core.saliency_feature_weight(np.full((2, 2), np.nan, np.float32))
