"""Property-based tests of every ``camproj._core`` binding (issue #17, item 2).

For each binding, Hypothesis draws a call from tests/core_cases.py: valid arguments, then
up to two of them broken (dtype, rank, extent, stride, read-only output, empty, NaN / inf /
1e300, a non-array, an integer or float parameter out of range). The property: a result of
the documented structure, or ValueError / TypeError whose message names an argument; never
another exception, a crash or a hang (faulthandler ends a call stuck for 60 s with the
stack). Valid calls alone must succeed, so the property cannot hold by refusing everything.
Then twins: on random valid inputs, a few kernels against their numpy twins
(camproj.reference), with the tolerances of their own tests (tests/test_raster.py,
test_track.py, test_cloud.py), on inputs those tests do not reach (points far outside the
image, arbitrary label images, segments that leave the bitmap).

Profiles: ``bindings-ci`` (make test, about 30 s) and ``bindings-fuzz`` (make fuzz, more
examples); ``CAMPROJ_HYPOTHESIS_PROFILE`` picks one.
"""

import faulthandler
import os

import core_cases as cc
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from camproj import _core
from camproj.reference import cloud as ref_cloud
from camproj.reference import raster as ref_raster
from camproj.reference import track as ref_track

_COMMON = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
    "derandomize": True,  # make test gives the same examples every run
}
settings.register_profile("bindings-ci", max_examples=60, **_COMMON)
settings.register_profile("bindings-fuzz", max_examples=3000, **{**_COMMON, "derandomize": False})
PROFILE = settings.get_profile(os.environ.get("CAMPROJ_HYPOTHESIS_PROFILE", "bindings-ci"))
HANG_S = 60


class HypothesisSource(cc.Source):
    def __init__(self, data: st.DataObject) -> None:
        self.data = data

    def int(self, lo: int, hi: int) -> int:
        return self.data.draw(st.integers(lo, hi))


def test_every_binding_has_cases():
    public = {n for n in dir(_core) if not n.startswith("_")} - {"build_info"}
    assert public == cc.COVERED


@pytest.mark.parametrize("name", sorted(cc.BUILDERS))
@settings(PROFILE)
@given(data=st.data())
def test_binding_returns_or_raises_value_or_type_error(name, data):
    call = cc.make_call(HypothesisSource(data), name)
    faulthandler.dump_traceback_later(HANG_S, exit=True)
    try:
        cc.check_call(call)
    finally:
        faulthandler.cancel_dump_traceback_later()


@pytest.mark.parametrize("name", sorted(cc.BUILDERS))
def test_valid_calls_succeed(name):
    for seed in range(15):
        call = cc.make_call(cc.RandomSource(seed), name, max_mutations=0)
        assert cc.check_call(call) == "ok", cc.describe(call)


@pytest.mark.parametrize(
    "name, make",
    [
        ("points_w", lambda a: a[::2]),  # non-contiguous
        ("T_p_w", lambda a: np.asfortranarray(a)),
        ("K_p", lambda a: a.astype(np.float32)),
        ("points_w", lambda a: np.empty((0, 2**40))),  # empty, with an absurd extent
        ("points_w", lambda a: a[:, :2].copy()),
        ("points_w", lambda a: a.tolist()),
    ],
)
def test_a_broken_argument_is_named(name, make):
    call = cc.make_call(cc.RandomSource(1), "project_to_projector", max_mutations=0)
    arr = call.args[name].value
    call.args[name] = cc.Arg(make(np.concatenate([arr, arr]) if name == "points_w" else arr), "")
    with pytest.raises((ValueError, TypeError), match=name):
        call.invoke()


def test_read_only_output_is_refused_and_read_only_input_accepted():
    call = cc.make_call(cc.RandomSource(2), "draw_segments", max_mutations=0)
    call.args["segments_px"].value.flags.writeable = False
    assert cc.check_call(call) == "ok"
    call.args["bitmap"].value.flags.writeable = False
    with pytest.raises(ValueError, match="bitmap: array must be writable"):
        call.invoke()


@pytest.mark.parametrize("x", [1e300, -1e300, 1e15, -(2.0**31), 2.0**31, np.inf, np.nan])
def test_klt_point_far_outside_is_lost_not_a_crash(x):
    img = np.random.default_rng(0).integers(0, 256, (40, 50), np.uint8)
    pts = np.array([[x, 10.0], [10.0, x], [20.0, 20.0]])
    got = _core.klt_track(img, img, pts)
    twin = ref_track.klt_track(img, img, pts)
    np.testing.assert_array_equal(got[1], [False, False, True])
    np.testing.assert_array_equal(got[1], twin[1])
    np.testing.assert_array_equal(got[0][:2], pts[:2])  # a lost point stays as given
    np.testing.assert_array_equal(twin[0][:2], pts[:2])


# ---------------------------------------------------------------------------------------
# twins on random valid inputs

TWIN = settings(PROFILE, max_examples=min(PROFILE.max_examples, 25))


@TWIN
@given(data=st.data())
def test_klt_twin_on_points_inside_and_far_outside(data):
    s = HypothesisSource(data)
    call = cc.make_call(s, "klt_track", max_mutations=0)
    a = {k: v.value for k, v in call.args.items()}
    H, W = a["prev"].shape
    scale = s.pick((1.0, 4.0, 2.0 ** (a["levels"] + 6), 1e6))
    pts = np.random.default_rng(s.int(0, 99)).uniform(-scale, scale, (6, 2)) + [W / 2, H / 2]
    a["points"] = pts
    got = _core.klt_track(**a)
    twin = ref_track.klt_track(**a)
    np.testing.assert_array_equal(got[1], twin[1])
    np.testing.assert_allclose(got[0], twin[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(got[2], twin[2], atol=1e-6)


@TWIN
@given(data=st.data())
def test_draw_segments_twin_bit_identical_with_segments_leaving_the_bitmap(data):
    s = HypothesisSource(data)
    call = cc.make_call(s, "draw_segments", max_mutations=0)
    a = {k: v.value for k, v in call.args.items()}
    reach = s.pick((50.0, 1e3, 1e6))
    rng = np.random.default_rng(s.int(0, 99))
    segs = rng.uniform(-reach, reach, a["segments_px"].shape)
    got = _core.draw_segments(a["bitmap"].copy(), segs, a["widths_px"])
    twin = ref_raster.draw_segments(a["bitmap"].copy(), segs, a["widths_px"])
    np.testing.assert_array_equal(got, twin)


@TWIN
@given(data=st.data())
def test_region_points_and_segment_regions_twins_on_random_labels(data):
    s = HypothesisSource(data)
    call = cc.make_call(s, "region_points", max_mutations=0)
    a = {k: v.value for k, v in call.args.items()}
    for got, twin in zip(_core.region_points(**a), ref_cloud.region_points(**a)):
        np.testing.assert_array_equal(got, twin)
    call = cc.make_call(s, "segment_regions", max_mutations=0)
    a = {k: v.value for k, v in call.args.items()}
    got, twin = _core.segment_regions(**a), ref_cloud.segment_regions(**a)
    np.testing.assert_array_equal(got[0], twin[0])
    assert got[1] == twin[1]


@TWIN
@given(data=st.data())
def test_project_to_projector_twin_on_random_poses(data):
    s = HypothesisSource(data)
    call = cc.make_call(s, "project_to_projector", max_mutations=0)
    a = {k: v.value for k, v in call.args.items()}
    got = _core.project_to_projector(**a)
    twin = ref_raster.project_to_projector(**a)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(twin))
    ok = ~np.isnan(twin)
    np.testing.assert_allclose(got[ok], twin[ok], rtol=1e-9, atol=1e-9)


# ---------------------------------------------------------------------------------------
# the new families' findings (docs/reliability.md), each fixed in the kernel


def test_vocab_tree_depth_and_size_are_bounded():
    same = np.ones((50, 4), np.float32)  # k-means cannot split: one child keeps every point
    with pytest.raises(ValueError, match="branching, levels"):  # was a stack overflow
        _core.VocabTree.build(same, branching=2, levels=2**31 - 1)
    with pytest.raises(ValueError, match="branching, levels"):
        _core.VocabTree.build(same, branching=10, levels=10)
    with pytest.raises(ValueError, match="iterations"):  # was hours
        _core.VocabTree.build(same, iterations=2**31 - 1)
    t = _core.VocabTree.build(same, branching=2, levels=30)
    assert t.levels == 30 and t.n_nodes == 1 + 2 * 30  # the deepest tree k = 2 allows
    with pytest.raises(ValueError, match="branching, levels"):
        _core.VocabTree.build(same, branching=2, levels=31)


def test_vocab_file_with_huge_levels_is_refused(tmp_path):
    X = np.random.default_rng(0).normal(size=(40, 3)).astype(np.float32)
    db = _core.VocabDatabase(_core.VocabTree.build(X, branching=3, levels=2))
    db.add(X[:10])
    db.finalize()
    path = tmp_path / "v.cpvocab"
    db.save(str(path))
    data = bytearray(path.read_bytes())
    data[20:24] = (2**31 - 1).to_bytes(4, "little")  # levels: quantize allocated n x levels
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="^path: .*branching, levels"):
        _core.VocabDatabase.load(str(path))


def _ferns_inputs():
    rng = np.random.default_rng(0)
    tmpl = rng.integers(0, 256, (32, 32), np.uint8)
    kp = np.array([[16, 16], [10, 20]], np.int32)
    pairs = rng.integers(-4, 5, (4, 5, 4)).astype(np.int32)
    warps = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    return tmpl, kp, pairs, warps


@pytest.mark.parametrize("x", [-(2**31), 2**31 - 1])
def test_ferns_keypoint_at_int32_limits_is_outside(x):
    tmpl, kp, pairs, warps = _ferns_inputs()
    model = _core.ferns_train(tmpl, kp, pairs, warps, patch_radius=4)
    got = _core.ferns_classify(model, tmpl, np.array([[x, 5], [5, x], [16, 16]], np.int32))
    np.testing.assert_array_equal(got["cls"][:2], [-1, -1])  # x - margin overflowed int
    assert got["cls"][2] >= 0


@pytest.mark.parametrize("t", [1e300, -1e300, 3e9, -3e9])
def test_ferns_keypoint_warped_far_away_is_skipped(t):
    tmpl, kp, pairs, warps = _ferns_inputs()
    warps = np.concatenate([warps, [[[1.0, 0.0, t], [0.0, 1.0, 0.0]]]])
    model = _core.ferns_train(tmpl, kp, pairs, warps, patch_radius=4)  # was an int cast UB
    np.testing.assert_array_equal(model.class_samples, [1, 1])  # only the identity's


def test_ferns_offsets_and_radii_out_of_range_are_refused():
    tmpl, kp, pairs, warps = _ferns_inputs()
    pairs[0, 0, 0] = -(2**31)  # std::abs(INT32_MIN) was UB and let it through
    with pytest.raises(ValueError, match="pairs"):
        _core.ferns_train(tmpl, kp, pairs, warps, patch_radius=4)
    pairs[0, 0, 0] = 0
    with pytest.raises(ValueError, match="patch_radius"):  # patch + box radius overflowed
        _core.ferns_train(tmpl, kp, pairs, warps, patch_radius=2**31 - 1)
    with pytest.raises(ValueError, match="pairs, keypoints"):  # M 2^S C entries: 2^16 2^11
        _core.ferns_train(tmpl, np.zeros((2**11, 2), np.int32), np.zeros((1, 16, 4), np.int32),
                          warps, patch_radius=4)  # fmt: skip


def test_coersu_region_moments_n_is_bounded():
    labels = np.zeros((4, 5), np.int32)
    rgb = np.zeros((4, 5, 3), np.uint8)
    with pytest.raises(ValueError, match="n: must be in"):  # was a 290 GB allocation
        _core.coersu_region_moments(labels, 2**31 - 1, rgb)
    assert _core.coersu_region_moments(labels, 20, rgb).shape == (20, 17)
