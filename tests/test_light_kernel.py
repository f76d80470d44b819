"""Projector-light compositing kernel: C++ core vs numpy twin, physics, and bad input.

The scenes are analytic (camproj.reference.synthetic): a table plane seen obliquely by a
640x480 camera, an optional box on it, an 800x600 projector offset from the camera. No
PyBullet here.
"""

from __future__ import annotations

import numpy as np
import pytest

from camproj import _core
from camproj.reference import light as ref
from camproj.reference import synthetic as syn
from camproj.rig.protocols import Intrinsics

IMPLS = {"cpp": _core.composite_projector, "ref": ref.composite_projector}
impl_params = pytest.mark.parametrize("impl", list(IMPLS), ids=list(IMPLS))
P = 1.6  # the default projector_irradiance
MARGIN = 2  # camera pixels ignored on each side of an analytic boundary


def erode(mask: np.ndarray, k: int = MARGIN) -> np.ndarray:
    """Pixels whose (2k+1)^2 neighbourhood lies in ``mask`` (outside the image counts out)."""
    H, W = mask.shape
    pad = np.zeros((H + 2 * k, W + 2 * k), bool)
    pad[k : k + H, k : k + W] = mask
    out = np.ones_like(mask)
    for dv in range(2 * k + 1):
        for du in range(2 * k + 1):
            out &= pad[dv : dv + H, du : du + W]
    return out


def dilate(mask: np.ndarray, k: int = MARGIN) -> np.ndarray:
    return ~erode(~mask, k)


def room_only(room: np.ndarray, room_gain: float = 1.0) -> np.ndarray:
    """encode(room_gain * lin(room)): what a pixel without projector light shows."""
    return ref.encode(np.float32(room_gain) * ref.linear_lut()[room])


def in_bitmap(sc: syn.SyntheticScene, lo_u: float, hi_u: float, lo_v: float, hi_v: float):
    u, v = sc.proj_uv[..., 0], sc.proj_uv[..., 1]
    with np.errstate(invalid="ignore"):
        return (
            (sc.hit > 0) & (sc.proj_z > 0) & (u >= lo_u) & (u <= hi_u) & (v >= lo_v) & (v <= hi_v)
        )


def frustum(sc: syn.SyntheticScene) -> np.ndarray:
    return in_bitmap(sc, -0.5, sc.proj.width - 0.5, -0.5, sc.proj.height - 0.5)


@pytest.fixture(scope="module")
def box_scene():
    # shadow map at half the projector's resolution: the same frustum, another sampling
    return syn.make_scene(shadow_size=(400, 300))


@pytest.fixture(scope="module")
def box_scene_full_shadow():
    return syn.make_scene()


@pytest.fixture(scope="module")
def plane_scene():
    return syn.make_scene(box=None)


def white(sc, rgb=True):
    shape = (sc.proj.height, sc.proj.width) + ((3,) if rgb else ())
    return np.full(shape, 255, np.uint8)


# ---------------------------------------------------------------------------------------
# (1) C++ equals the twin


def assert_twins_agree(a, b):
    (out_a, irr_a), (out_b, irr_b) = a, b
    assert out_a.dtype == np.uint8 and out_a.shape == out_b.shape
    assert irr_a.dtype == np.float32 and irr_a.shape == irr_b.shape
    level = np.abs(out_a.astype(int) - out_b.astype(int))
    assert np.mean(level <= 1) >= 0.999, f"uint8 within 1 level on {np.mean(level <= 1):.5f}"
    close = np.isclose(irr_a, irr_b, rtol=1e-4, atol=1e-7)
    assert np.mean(~close) <= 0.001, f"irradiance differs on {np.mean(~close):.5f}"


@pytest.mark.parametrize("rgb", [True, False], ids=["rgb", "grey"])
def test_cpp_equals_twin_box_scene(box_scene, rgb):
    sc = box_scene
    bitmap = syn.pattern_bitmap(sc.proj.width, sc.proj.height, rgb=rgb, seed=3)
    kw = dict(room_gain=0.9, projector_irradiance=1.3, black_level=0.004)
    c = IMPLS["cpp"](*sc.args(bitmap), **kw)
    r = IMPLS["ref"](*sc.args(bitmap), **kw)
    assert_twins_agree(c, r)
    # the scene exercises every branch: lit, shadowed, outside the frustum, no surface
    lit = c[1][..., 0] > 0
    assert 0.2 < lit.mean() < 0.6
    assert (sc.shadowed & frustum(sc)).sum() > 1000
    assert (sc.hit == 0).sum() > 1000


def test_cpp_equals_twin_other_resolutions():
    # bitmap and shadow map at other resolutions than the projector's calibration
    sc = syn.make_scene(shadow_size=(256, 192))
    K_proj = sc.proj.scaled(1024, 768).K
    bitmap = syn.pattern_bitmap(1024, 768, rgb=True, seed=5)
    args = list(sc.args(bitmap))
    args[8] = K_proj
    assert_twins_agree(IMPLS["cpp"](*args), IMPLS["ref"](*args))


@pytest.mark.parametrize("W", [1, 2, 3, 4, 5, 6, 7, 9, 13])
def test_cpp_equals_twin_narrow_images(W):
    # every split between the 4-lane and the scalar code paths of the C++ core
    rng = np.random.default_rng(W)
    H = 7
    cam = Intrinsics(W, H, 20.0, 20.0, (W - 1) / 2, (H - 1) / 2)
    depth = (1.0 + 0.2 * rng.random((H, W))).astype(np.float32)
    depth[rng.random((H, W)) < 0.15] = 0.0
    room = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    albedo = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    T = np.eye(4)
    T[0, 3] = 0.05
    bitmap = rng.integers(0, 256, (5, 6, 3), dtype=np.uint8)
    K_proj = Intrinsics(6, 5, 8.0, 8.0, 2.5, 2.0).K
    shadow = (1.0 + 0.3 * rng.random((4, 5))).astype(np.float32)
    K_sh = Intrinsics(6, 5, 8.0, 8.0, 2.5, 2.0).scaled(5, 4).K
    args = (room, albedo, depth, cam.K, T, shadow, K_sh, bitmap, K_proj)
    c = IMPLS["cpp"](*args)
    r = IMPLS["ref"](*args)
    np.testing.assert_array_equal(c[0], r[0])
    np.testing.assert_allclose(c[1], r[1], rtol=1e-5, atol=1e-7)


def test_outputs_in_place(box_scene):
    sc = box_scene
    bitmap = syn.pattern_bitmap(sc.proj.width, sc.proj.height, seed=1)
    for impl in IMPLS.values():
        expected = impl(*sc.args(bitmap))
        out = np.zeros_like(sc.room)
        irr = np.zeros(sc.room.shape, np.float32)
        got = impl(*sc.args(bitmap), out=out, irradiance_out=irr)
        assert got[0] is out and got[1] is irr
        np.testing.assert_array_equal(out, expected[0])
        np.testing.assert_array_equal(irr, expected[1])
        # out may be the room image itself
        room = sc.room.copy()
        args = list(sc.args(bitmap))
        args[0] = room
        got = impl(*args, out=room)
        assert got[0] is room
        np.testing.assert_array_equal(room, expected[0])


def test_cpp_runs_in_threads(box_scene):
    # the GIL is released during the computation: concurrent calls, each with its outputs
    from concurrent.futures import ThreadPoolExecutor

    sc = box_scene
    bitmaps = [syn.pattern_bitmap(sc.proj.width, sc.proj.height, seed=s) for s in range(4)]
    serial = [IMPLS["cpp"](*sc.args(b)) for b in bitmaps]
    with ThreadPoolExecutor(4) as pool:
        threaded = list(pool.map(lambda b: IMPLS["cpp"](*sc.args(b)), bitmaps))
    for (o1, e1), (o2, e2) in zip(serial, threaded):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(e1, e2)


# ---------------------------------------------------------------------------------------
# (2) physics, on both implementations


@impl_params
def test_white_square_lights_its_footprint(impl, plane_scene):
    sc = plane_scene
    u0, u1, v0, v1 = 300, 459, 200, 329  # inclusive texel ranges of the white square
    bitmap = np.zeros((sc.proj.height, sc.proj.width), np.uint8)
    bitmap[v0 : v1 + 1, u0 : u1 + 1] = 255
    out, irr = IMPLS[impl](*sc.args(bitmap))
    footprint = in_bitmap(sc, u0 - 0.5, u1 + 0.5, v0 - 0.5, v1 + 0.5)
    inside = erode(footprint)
    outside = ~dilate(footprint) & erode(frustum(sc))
    assert inside.sum() > 2000 and outside.sum() > 20000
    E_white = sc.analytic_irradiance(1.0, P)
    np.testing.assert_allclose(irr[inside], np.repeat(E_white[inside, None], 3, 1), rtol=1e-4)
    black = np.float32(0.002)
    np.testing.assert_allclose(
        irr[outside], np.repeat(black * E_white[outside, None], 3, 1), rtol=1e-4
    )
    # the camera sees it: brighter than room light inside the footprint
    assert np.all(out[inside] > room_only(sc.room)[inside])


@impl_params
def test_nothing_outside_the_frustum_is_lit(impl, plane_scene):
    sc = plane_scene
    out, irr = IMPLS[impl](*sc.args(white(sc)))
    f = frustum(sc)
    outside = ~dilate(f)
    assert outside.sum() > 20000
    assert np.all(irr[outside] == 0)
    np.testing.assert_array_equal(out[outside], room_only(sc.room)[outside])
    inside = erode(f)
    E = sc.analytic_irradiance(1.0, P)
    np.testing.assert_allclose(irr[inside], np.repeat(E[inside, None], 3, 1), rtol=1e-4)
    assert np.all(irr[inside] > 0)


@impl_params
def test_box_casts_its_shadow(impl, box_scene_full_shadow):
    sc = box_scene_full_shadow
    out, irr = IMPLS[impl](*sc.args(white(sc)))
    plane = sc.hit == syn.HIT_PLANE
    # The shadow-map bias (4 mm + 0.5 %) lets points right at the box's foot escape the
    # shadow ("peter panning"): leave out the table within 2 cm of the box's footprint.
    box = sc.box
    ps = sc.points_s
    dx = np.maximum(np.maximum(box.lo[0] - ps[..., 0], ps[..., 0] - box.hi[0]), 0.0)
    dy = np.maximum(np.maximum(box.lo[1] - ps[..., 1], ps[..., 1] - box.hi[1]), 0.0)
    far_from_foot = np.hypot(dx, dy) > 0.02
    in_frustum = erode(frustum(sc))
    shadow = erode(sc.shadowed & plane) & far_from_foot & in_frustum
    lit = erode(~sc.shadowed & plane) & in_frustum
    assert shadow.sum() > 1500 and lit.sum() > 50000
    assert np.all(irr[shadow] == 0)
    np.testing.assert_array_equal(out[shadow], room_only(sc.room)[shadow])
    E = sc.analytic_irradiance(1.0, P)
    np.testing.assert_allclose(irr[lit], np.repeat(E[lit, None], 3, 1), rtol=1e-4)


def fronto_parallel(z: float, n: int = 65, tilt_deg: float = 0.0):
    """Camera and projector at the same pose and intrinsics, a plane through (0, 0, z)
    rotated by ``tilt_deg`` about the camera's y axis; returns the args and the normal."""
    cam = Intrinsics(n, n, 400.0, 400.0, (n - 1) / 2, (n - 1) / 2)
    t = np.radians(tilt_deg)
    normal = np.array([np.sin(t), 0.0, -np.cos(t)])  # faces the camera
    a = (np.arange(n) - cam.cx) / cam.fx
    b = (np.arange(n) - cam.cy) / cam.fy
    rays = np.stack(np.broadcast_arrays(a[None, :], b[:, None], 1.0), axis=-1)
    depth = (normal @ np.array([0.0, 0.0, z])) / (rays @ normal)
    room = np.full((n, n, 3), 40, np.uint8)
    albedo = np.full((n, n, 3), 200, np.uint8)
    bitmap = np.full((n, n), 255, np.uint8)
    shadow = np.zeros((n, n), np.float32)
    args = (room, albedo, depth.astype(np.float32), cam.K, np.eye(4), shadow, cam.K, bitmap, cam.K)
    return args, rays * depth[..., None], normal


@impl_params
def test_irradiance_falls_off_with_distance_squared(impl):
    E = {}
    for z in (0.5, 1.0, 2.0):
        args, X, normal = fronto_parallel(z)
        E[z] = IMPLS[impl](*args)[1]
        r = np.linalg.norm(X, axis=-1)
        expected = P * (X @ -normal) / r / r**2  # cos = n . (-X) / r, centre at the camera
        np.testing.assert_allclose(E[z][..., 1], expected, rtol=1e-4)
    # the same pixel (same ray) at twice the distance gets a quarter of the light
    np.testing.assert_allclose(E[1.0], 4.0 * E[2.0], rtol=1e-4)
    np.testing.assert_allclose(E[0.5], 4.0 * E[1.0], rtol=1e-4)
    assert E[1.0][32, 32, 0] == pytest.approx(P, rel=1e-5)


@impl_params
def test_irradiance_follows_incidence_cosine(impl):
    centre = {}
    for tilt in (0.0, 30.0, 60.0, 80.0):
        args, X, normal = fronto_parallel(1.0, tilt_deg=tilt)
        irr = IMPLS[impl](*args)[1]
        r = np.linalg.norm(X, axis=-1)
        expected = P * (X @ -normal) / r / r**2
        np.testing.assert_allclose(irr[..., 0], expected, rtol=1e-4)
        centre[tilt] = irr[32, 32, 0]
    for tilt in (30.0, 60.0, 80.0):
        assert centre[tilt] / centre[0.0] == pytest.approx(np.cos(np.radians(tilt)), rel=1e-4)


@impl_params
def test_output_saturates_and_never_wraps(impl, box_scene):
    sc = box_scene
    base = room_only(sc.room)
    for power in (1.6, 50.0, 1e3, 1e30):
        out, irr = IMPLS[impl](*sc.args(white(sc)), projector_irradiance=power)
        assert np.all(out >= base)  # light only adds: no wrap-around below the room image
        lit = (irr > 0).all(axis=-1) & (sc.albedo > 0).all(axis=-1)
        assert lit.sum() > 50000
        if power == 1e3:
            assert np.mean(out[lit] == 255) > 0.99
        if power == 1e30:
            assert np.all(out[lit] == 255)
    # a white room under strong light stays at 255
    args = list(sc.args(white(sc)))
    args[0] = np.full_like(sc.room, 255)
    args[1] = np.full_like(sc.albedo, 255)
    out, _ = IMPLS[impl](*args, projector_irradiance=100.0)
    assert np.all(out == 255)


@impl_params
def test_black_bitmap_leaves_room_image(impl, box_scene):
    sc = box_scene
    black = np.zeros((sc.proj.height, sc.proj.width), np.uint8)
    out, irr = IMPLS[impl](*sc.args(black), black_level=0.0)
    assert np.all(irr == 0)
    np.testing.assert_array_equal(out, room_only(sc.room))
    # encode(lin(v)) round-trips 8-bit values within 1 level above the darkest codes (the
    # 4096-entry linear table cannot resolve codes below ~8 after the 2.2 gamma)
    bright = sc.room >= 8
    assert np.all(np.abs(out.astype(int) - sc.room)[bright] <= 1)
    # with a black level, a black texel emits exactly black_level times a white one
    _, irr_b = IMPLS[impl](*sc.args(black), black_level=0.01)
    _, irr_w = IMPLS[impl](*sc.args(white(sc, rgb=False)), black_level=0.01)
    lit = irr_w > 0
    assert lit.sum() > 100000
    np.testing.assert_allclose(irr_b[lit], np.float32(0.01) * irr_w[lit], rtol=1e-6)
    assert np.all(irr_b[~lit] == 0)


@impl_params
def test_room_gain_scales_room_light(impl):
    args, _, _ = fronto_parallel(1.0)
    black = np.zeros_like(args[7])
    args = list(args)
    args[7] = black
    out, _ = IMPLS[impl](*args, room_gain=0.0, black_level=0.0)
    assert np.all(out == 0)
    out, _ = IMPLS[impl](*args, room_gain=2.0, black_level=0.0)
    assert np.all(out == room_only(args[0], 2.0))
    assert np.all(out > args[0])


# ---------------------------------------------------------------------------------------
# (3) bad input: TypeError / ValueError, never a crash


def small_args():
    H, W = 12, 16
    cam = Intrinsics(W, H, 15.0, 15.0, 7.5, 5.5)
    proj = Intrinsics(10, 8, 10.0, 10.0, 4.5, 3.5)
    T = np.eye(4)
    T[0, 3] = 0.1
    return {
        "room": np.full((H, W, 3), 50, np.uint8),
        "albedo": np.full((H, W, 3), 150, np.uint8),
        "depth_m": np.ones((H, W), np.float32),
        "K_cam": cam.K,
        "T_p_c": T,
        "shadow_depth_m": np.zeros((8, 10), np.float32),
        "K_shadow": proj.K,
        "bitmap": np.full((8, 10, 3), 255, np.uint8),
        "K_proj": proj.K,
    }


ORDER = ["room", "albedo", "depth_m", "K_cam", "T_p_c", "shadow_depth_m", "K_shadow", "bitmap"]
ORDER.append("K_proj")


def call(impl, args, **kw):
    return IMPLS[impl](*[args[k] for k in ORDER], **kw)


def _ro(shape, dtype):
    a = np.zeros(shape, dtype)
    a.flags.writeable = False
    return a


BAD_TYPE = {
    "room float32": ("room", lambda a: a["room"].astype(np.float32)),
    "albedo int16": ("albedo", lambda a: a["albedo"].astype(np.int16)),
    "depth float64": ("depth_m", lambda a: a["depth_m"].astype(np.float64)),
    "K_cam float32": ("K_cam", lambda a: a["K_cam"].astype(np.float32)),
    "T int": ("T_p_c", lambda a: a["T_p_c"].astype(np.int64)),
    "shadow float64": ("shadow_depth_m", lambda a: a["shadow_depth_m"].astype(np.float64)),
    "bitmap uint16": ("bitmap", lambda a: a["bitmap"].astype(np.uint16)),
    "bitmap list": ("bitmap", lambda a: a["bitmap"].tolist()),
    "K_proj None": ("K_proj", lambda a: None),
    "room list": ("room", lambda a: a["room"].tolist()),
}

BAD_VALUE = {
    "room 4 channels": ("room", lambda a: np.zeros((12, 16, 4), np.uint8)),
    "room 2-D": ("room", lambda a: np.zeros((12, 16), np.uint8)),
    "albedo other shape": ("albedo", lambda a: np.zeros((12, 15, 3), np.uint8)),
    "depth other shape": ("depth_m", lambda a: np.ones((11, 16), np.float32)),
    "depth 3-D": ("depth_m", lambda a: np.ones((12, 16, 1), np.float32)),
    "room non-contiguous": ("room", lambda a: np.zeros((12, 32, 3), np.uint8)[:, ::2]),
    "depth Fortran": ("depth_m", lambda a: np.asfortranarray(np.ones((16, 12), np.float32).T)),
    "K_cam 4x4": ("K_cam", lambda a: np.eye(4)),
    "K_cam skew": ("K_cam", lambda a: a["K_cam"] + np.array([[0, 1.0, 0], [0, 0, 0], [0, 0, 0]])),
    "K_cam NaN": ("K_cam", lambda a: a["K_cam"] * np.nan),
    "K_proj negative f": ("K_proj", lambda a: a["K_proj"] * np.array([[-1.0], [1], [1]])),
    "T not rigid": ("T_p_c", lambda a: a["T_p_c"] * 2.0),
    "T NaN": ("T_p_c", lambda a: np.full((4, 4), np.nan)),
    "T reflection": ("T_p_c", lambda a: np.diag([1.0, 1.0, -1.0, 1.0])),
    "T shape": ("T_p_c", lambda a: np.eye(3)),
    "bitmap 4-D": ("bitmap", lambda a: np.zeros((8, 10, 3, 1), np.uint8)),
    "bitmap 2 channels": ("bitmap", lambda a: np.zeros((8, 10, 2), np.uint8)),
    "bitmap empty": ("bitmap", lambda a: np.zeros((0, 10), np.uint8)),
    "shadow empty": ("shadow_depth_m", lambda a: np.zeros((8, 0), np.float32)),
    "shadow non-contiguous": ("shadow_depth_m", lambda a: np.zeros((8, 20), np.float32)[:, ::2]),
}

BAD_KW = {
    "out read-only": dict(out=_ro((12, 16, 3), np.uint8)),
    "out other shape": dict(out=np.zeros((12, 16, 4), np.uint8)),
    "out non-contiguous": dict(out=np.zeros((12, 32, 3), np.uint8)[:, ::2]),
    "irradiance read-only": dict(irradiance_out=_ro((12, 16, 3), np.float32)),
    "irradiance other shape": dict(irradiance_out=np.zeros((16, 12, 3), np.float32)),
    "negative power": dict(projector_irradiance=-1.0),
    "infinite power": dict(projector_irradiance=np.inf),
    "NaN gain": dict(room_gain=np.nan),
    "black level > 1": dict(black_level=1.5),
    "NaN bias": dict(shadow_bias_m=np.nan),
}

BAD_KW_TYPE = {
    "out float32": dict(out=np.zeros((12, 16, 3), np.float32)),
    "irradiance float64": dict(irradiance_out=np.zeros((12, 16, 3), np.float64)),
    "out list": dict(out=[[0]]),
}


@impl_params
@pytest.mark.parametrize("case", list(BAD_TYPE))
def test_wrong_dtype_raises_type_error(impl, case):
    args = small_args()
    key, make = BAD_TYPE[case]
    args[key] = make(args)
    with pytest.raises(TypeError, match=key):
        call(impl, args)


@impl_params
@pytest.mark.parametrize("case", list(BAD_VALUE))
def test_bad_shape_or_value_raises_value_error(impl, case):
    args = small_args()
    key, make = BAD_VALUE[case]
    args[key] = make(args)
    with pytest.raises(ValueError, match=key):
        call(impl, args)


@impl_params
@pytest.mark.parametrize("case", list(BAD_KW))
def test_bad_keyword_raises_value_error(impl, case):
    kw = BAD_KW[case]
    with pytest.raises(ValueError, match=next(iter(kw))):
        call(impl, small_args(), **kw)


@impl_params
@pytest.mark.parametrize("case", list(BAD_KW_TYPE))
def test_bad_output_dtype_raises_type_error(impl, case):
    kw = BAD_KW_TYPE[case]
    with pytest.raises(TypeError, match=next(iter(kw))):
        call(impl, small_args(), **kw)


@impl_params
def test_outputs_must_not_alias_inputs(impl):
    args = small_args()
    buf = np.zeros((12, 16, 3), np.float32)
    args["depth_m"] = np.ascontiguousarray(buf[..., 0])  # a copy: fine
    call(impl, args, irradiance_out=buf)
    alias = np.zeros(12 * 16 * 4, np.float32)
    args["depth_m"] = alias[: 12 * 16].reshape(12, 16)
    with pytest.raises(ValueError, match="irradiance_out"):
        call(impl, args, irradiance_out=alias[: 12 * 16 * 3].reshape(12, 16, 3))
    args = small_args()
    buf = np.zeros(2 * 12 * 16 * 3, np.uint8)
    args["room"] = buf[: 12 * 16 * 3].reshape(12, 16, 3)
    with pytest.raises(ValueError, match="out"):
        call(impl, args, out=buf[10 : 10 + 12 * 16 * 3].reshape(12, 16, 3))
    call(impl, args, out=args["room"])  # exactly the room image: allowed


def test_empty_camera_image():
    args = small_args()
    args["room"] = np.zeros((0, 16, 3), np.uint8)
    args["albedo"] = np.zeros((0, 16, 3), np.uint8)
    args["depth_m"] = np.zeros((0, 16), np.float32)
    for impl in IMPLS:
        out, irr = call(impl, args)
        assert out.shape == (0, 16, 3) and irr.shape == (0, 16, 3)


def test_garbage_values_never_crash():
    """Non-finite, negative, huge and tiny depths, shadow depths and extreme poses and
    intrinsics: outputs stay well-formed, and C++ and the twin agree."""
    rng = np.random.default_rng(42)
    H, W = 31, 37
    specials = np.array(
        [0, -1, np.nan, np.inf, -np.inf, 1e-30, 1e-7, 1e30, 3e38, 0.5, 1.0, 2.0], np.float32
    )
    for trial in range(40):
        depth = specials[rng.integers(0, len(specials), (H, W))]
        if trial % 2:
            depth = (rng.random((H, W)) * 3).astype(np.float32)
        shadow = specials[rng.integers(0, len(specials), (rng.integers(1, 9), rng.integers(1, 9)))]
        f = float(10.0 ** rng.uniform(-3, 6))
        K = np.array([[f, 0, rng.normal() * 50], [0, f, rng.normal() * 50], [0, 0, 1.0]])
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        if np.linalg.det(q) < 0:
            q[:, 0] *= -1
        T = np.eye(4)
        T[:3, :3] = q
        T[:3, 3] = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 3)
        hp, wp = int(rng.integers(1, 6)), int(rng.integers(1, 6))
        bitmap = rng.integers(0, 256, (hp, wp, 3) if trial % 3 else (hp, wp), dtype=np.uint8)
        room = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
        albedo = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
        args = (room, albedo, depth, K, T, shadow, K, bitmap, K)
        kw = dict(projector_irradiance=float(10.0 ** rng.uniform(-3, 30)))
        res = [IMPLS[i](*args, **kw) for i in IMPLS]
        for out, irr in res:
            assert out.shape == (H, W, 3) and out.dtype == np.uint8
            assert irr.shape == (H, W, 3) and irr.dtype == np.float32
            assert not np.any(irr < 0)
        np.testing.assert_array_equal(res[0][0], res[1][0])
