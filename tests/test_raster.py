"""Pattern kernels (seed §3.4): C++ core vs numpy twin, properties, and bad input.

project_to_projector maps Kinect-frame vertices into the projector, M_pi = [R_p T_p; 0 1]
M_ci, m_pi = M_pi / Z_pi, then K_p; draw_segments draws "a bitmap ... with a black
background and white line segments" (anti-aliased capsules). The C++ bitmap must equal the
twin's bit for bit; the projection agrees to rounding (the twin's matmul goes through BLAS).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from camproj import _core
from camproj.feedback.design import DIGIT_SEGMENTS, SEVEN_SEGMENTS
from camproj.reference import raster as ref

K_P = np.array([[1500.0, 0.0, 639.5], [0.0, 1480.0, 399.5], [0.0, 0.0, 1.0]])
H, W = 120, 160


def rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    a, b, c, d = q
    return np.array(
        [
            [a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
            [2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
            [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d],
        ]
    )


def pose(rng) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation(rng)
    T[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return T


def both(bitmap: np.ndarray, segs, widths) -> tuple[np.ndarray, np.ndarray]:
    """(twin, C++) bitmaps, each drawn on its own copy of ``bitmap``."""
    segs = np.ascontiguousarray(segs, dtype=np.float64).reshape(-1, 2, 2)
    widths = np.ascontiguousarray(widths, dtype=np.float64).reshape(-1)
    want = ref.draw_segments(bitmap.copy(), segs, widths)
    got = _core.draw_segments(bitmap.copy(), segs, widths)
    return want, got


def assert_same(want: np.ndarray, got: np.ndarray) -> None:
    diff = np.argwhere(want != got)
    assert len(diff) == 0, (
        f"{len(diff)} pixels differ, first (v, u) = {diff[0]}: "
        f"twin {want[tuple(diff[0])]}, C++ {got[tuple(diff[0])]}"
    )


def seven_segment_numbers(rng, count: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Realistic patterns in pixels: two-digit numbers, segments 30-80 px, widths 8-15 px,
    each number rotated and sheared a little (a perspective seen locally)."""
    layout, digits = SEVEN_SEGMENTS, DIGIT_SEGMENTS
    segs, widths = [], []
    for _ in range(count):
        text = "".join(rng.choice(list(digits), 2))
        size = rng.uniform(30, 80)
        angle = rng.uniform(-0.6, 0.6)
        A = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        A = A @ np.array([[1.0, rng.uniform(-0.2, 0.2)], [0.0, rng.uniform(0.8, 1.2)]])
        centre = rng.uniform([100, 100], [1180, 700])
        stroke = rng.uniform(8, 15)
        for k, ch in enumerate(text):
            for name in digits[ch]:
                p = np.array(layout[name], float)
                p[:, 0] += 1.35 * k - 1.2
                p[:, 1] = 1.0 - p[:, 1]  # image v grows downward
                segs.append(centre + size * p @ A.T)
                widths.append(stroke)
    return np.array(segs), np.array(widths)


# (1) C++ equals twin ---------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(8))
def test_draw_equals_twin_random(seed):
    rng = np.random.default_rng(seed)
    m = 60
    segs = rng.uniform([-0.3 * W, -0.3 * H], [1.3 * W, 1.3 * H], (m, 2, 2))
    segs[: m // 6, 1] = segs[: m // 6, 0]  # zero-length: discs
    segs[m // 6 : m // 3] = np.round(segs[m // 6 : m // 3] * 2) / 2  # half-integers: ties
    segs[m // 3 : m // 2, :, 1] = np.round(segs[m // 3 : m // 2, :1, 1])  # horizontal
    segs[m // 2 : 2 * m // 3, :, 0] = np.round(segs[m // 2 : 2 * m // 3, :1, 0])  # vertical
    widths = np.concatenate(
        [rng.uniform(0, 2, m // 3), rng.uniform(2, 40, m - m // 3 - 4), [0.0, -3.0, 1.0, 60.0]]
    )
    rng.shuffle(widths)
    background = np.zeros((H, W), np.uint8)
    if seed % 2:  # drawing over an existing picture: max, not overwrite
        background = rng.integers(0, 256, (H, W), dtype=np.uint8)
    assert_same(*both(background, segs, widths))


@pytest.mark.parametrize("seed", range(4))
def test_draw_equals_twin_realistic(seed):
    rng = np.random.default_rng(100 + seed)
    segs, widths = seven_segment_numbers(rng)
    want, got = both(np.zeros((800, 1280), np.uint8), segs, widths)
    assert np.count_nonzero(want) > 20000
    assert_same(want, got)


def test_draw_equals_twin_one_by_one():
    """Each segment alone (no other segment can hide a wrong pixel under a larger value)."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        seg = rng.uniform([-20, -20], [W + 20, H + 20], (1, 2, 2))
        if rng.random() < 0.3:
            seg = np.round(seg)
        if rng.random() < 0.2:
            seg[0, 1] = seg[0, 0] + rng.normal(0, 1e-6, 2)  # nearly zero-length
        width = rng.choice([rng.uniform(0, 3), rng.uniform(3, 30), np.round(rng.uniform(1, 20))])
        assert_same(*both(np.zeros((H, W), np.uint8), seg, [width]))


@pytest.mark.parametrize(
    "segs, width",
    [
        ([[[-50, -50], [-10, -30]]], 8.0),  # entirely outside (up-left)
        ([[[W + 10, 5], [W + 60, 90]]], 8.0),  # entirely outside (right)
        ([[[-5, 60], [W + 5, 61]]], 8.0),  # crossing the whole bitmap
        ([[[20, -3], [20, -3]]], 9.0),  # a disc centred above the top edge
        ([[[40, 50], [80, 50]]], 0.0),  # width 0: the one-pixel ramp only
        ([[[40.5, 50.5], [80.5, 50.5]]], 3.0),  # half-integer: exact ties in dist
        ([[[40, 50], [40 + 1e-12, 50 + 1e-12]]], 6.0),  # tiny length
        ([[[-1e5, 30.2], [1e5, 70.9]]], 5.0),  # long, nearly horizontal
        ([[[-2e6, 30.2], [2e6, 70.9]]], 5.0),  # beyond the span limit: whole rows
        ([[[-1e12, 30.2], [1e12, 70.9]]], 5.0),
        ([[[10, 10], [30, 40]]], 1e7),  # a stroke wider than the bitmap
        ([[[10, 10], [30, 40]]], 1e300),
    ],
)
def test_draw_equals_twin_edge_cases(segs, width):
    assert_same(*both(np.zeros((H, W), np.uint8), segs, [width]))


def test_segment_entirely_outside_changes_nothing():
    bitmap = np.full((H, W), 7, np.uint8)
    segs = np.array([[[-40.0, -40.0], [-9.0, -9.0]], [[W + 9.0, 0.0], [W + 50.0, H]]])
    out = _core.draw_segments(bitmap, segs, np.array([10.0, 10.0]))
    assert np.all(out == 7)


def test_non_finite_segments_skipped():
    good = [[20.0, 30.0], [90.0, 60.0]]
    segs = np.array([good, [[np.nan, 1.0], [50.0, 50.0]], [[0.0, 0.0], [np.inf, 40.0]], good, good])
    widths = np.array([6.0, 6.0, 6.0, np.nan, np.inf])
    want = ref.draw_segments(np.zeros((H, W), np.uint8), np.array([good]), np.array([6.0]))
    assert_same(want, _core.draw_segments(np.zeros((H, W), np.uint8), segs, widths))
    assert_same(*both(np.zeros((H, W), np.uint8), segs, widths))


@pytest.mark.parametrize("seed", range(4))
def test_project_equals_twin(seed):
    rng = np.random.default_rng(seed)
    T = pose(rng)
    K = K_P.copy()
    if seed % 2:
        K[0, 1] = 3.5  # skew
    points = rng.normal(0, 1, (5000, 3))
    want = ref.project_to_projector(points, T, K)
    got = _core.project_to_projector(points, T, K)
    assert got.shape == (5000, 2) and got.dtype == np.float64
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert 1000 < np.isnan(want[:, 0]).sum() < 4000  # points on both sides of the projector
    # Both sides round R p + t (error about eps * (|p| + |t|) per coordinate) and then
    # divide by Z, so a pixel can differ by eps * f * (|p| + |t|) * (1 + |X/Z| + |Y/Z|) / Z:
    # the tolerance follows each point's conditioning (a point 1e-6 m in front of the
    # projector lands at 1e7 px and legitimately differs in the tenth digit).
    Pp = points @ T[:3, :3].T + T[:3, 3]
    ok = ~np.isnan(want[:, 0])
    z = Pp[ok, 2]
    size = np.linalg.norm(points[ok], axis=1) + np.linalg.norm(T[:3, 3])
    ratio = 1.0 + (np.abs(Pp[ok, 0]) + np.abs(Pp[ok, 1])) / z
    tol = 64 * np.finfo(float).eps * np.abs(K).max() * size * ratio / z
    err = np.abs(got[ok] - want[ok]).max(axis=1)
    assert np.all(err <= tol + 1e-9), (err / tol).max()


def test_project_behind_projector_is_nan():
    T = np.eye(4)
    points = np.array(
        [[0.1, 0.2, 1.0], [0.1, 0.2, 0.0], [0.1, 0.2, -1.0], [0.0, 0.0, 1e-9], [0, 0, 2e-9]]
    )
    points = np.vstack([points, [[np.nan, 0.0, 1.0], [0.0, 0.0, np.nan]]])
    got = _core.project_to_projector(points, T, K_P)
    isnan = np.isnan(got)
    assert np.array_equal(isnan[:, 0], isnan[:, 1])
    assert isnan[:, 0].tolist() == [False, True, True, True, False, True, True]
    np.testing.assert_allclose(got[0], [1500 * 0.1 + 639.5, 1480 * 0.2 + 399.5], rtol=1e-15)
    assert np.array_equal(np.isnan(ref.project_to_projector(points, T, K_P)), isnan)


def test_project_matches_the_seed_equations():
    """m_pi = M_pi / Z_pi with M_pi = [R_p T_p; 0 1] M_ci, then K_p (no distortion)."""
    rng = np.random.default_rng(3)
    T = pose(rng)
    M_c = np.column_stack([rng.uniform(-1, 1, (50, 3)), np.ones(50)])
    M_p = M_c @ T.T
    M_p[:, 2] = np.abs(M_p[:, 2]) + 0.5
    M_c = M_p @ np.linalg.inv(T).T  # points in front of the projector
    m_p = M_p[:, :3] / M_p[:, 2:3]
    uv = (m_p @ K_P.T)[:, :2]
    np.testing.assert_allclose(_core.project_to_projector(M_c[:, :3].copy(), T, K_P), uv, 1e-9)


def test_project_empty():
    out = _core.project_to_projector(np.zeros((0, 3)), np.eye(4), K_P)
    assert out.shape == (0, 2)


# (2) Properties ---------------------------------------------------------------------------


@pytest.mark.parametrize("width", [0.0, 0.5, 1.0, 2.0, 4.0, 5.0, 6.5, 11.0])
def test_horizontal_segment_covers_the_expected_band(width):
    v_c, u_a, u_b = 60, 30, 110
    bitmap = _core.draw_segments(
        np.zeros((H, W), np.uint8), np.array([[[u_a, v_c], [u_b, v_c]]], float), np.array([width])
    )
    r = width / 2 + 0.5
    v = np.arange(H)
    expected = np.floor(255 * np.clip(r - np.abs(v - v_c), 0, 1) + 0.5).astype(np.uint8)
    for u in (u_a, (u_a + u_b) // 2, u_b):  # every column between the ends: the same band
        assert np.array_equal(bitmap[:, u], expected)
    # each column holds `width` pixels of ink (the ramp's two halves add up to the missing
    # pixel), or w/2 + 0.5 for a width under 1; two partial rows round by <= 1/510 each
    ink = width if width >= 1 else width / 2 + 0.5
    np.testing.assert_allclose(bitmap[:, u_a:u_b].sum(axis=0) / 255, ink, atol=1 / 255)
    # beyond the ends: round caps of radius r
    assert bitmap[v_c, u_b + int(np.ceil(r))] == 0 and bitmap[v_c, u_a - int(np.ceil(r))] == 0
    assert (
        not bitmap[v_c + int(np.ceil(r)) :].any() and not bitmap[: v_c - int(np.ceil(r)) + 1].any()
    )


@pytest.mark.parametrize("seed", range(3))
def test_edge_values_monotone_in_distance(seed):
    """Brighter pixels are never farther from the segment than darker ones."""
    rng = np.random.default_rng(seed)
    p0, p1 = rng.uniform([10, 10], [W - 10, H - 10], (2, 2))
    width = rng.uniform(2, 12)
    bitmap = _core.draw_segments(
        np.zeros((H, W), np.uint8), np.array([[p0, p1]]), np.array([width])
    )
    vv, uu = np.mgrid[0:H, 0:W]
    d = p1 - p0
    t = np.clip(((uu - p0[0]) * d[0] + (vv - p0[1]) * d[1]) / (d @ d), 0, 1)
    dist = np.hypot(uu - p0[0] - t * d[0], vv - p0[1] - t * d[1]).ravel()
    order = np.argsort(dist, kind="stable")
    values = bitmap.ravel()[order].astype(int)
    dist = dist[order]
    drops = np.diff(values) > 0  # a brighter pixel after a darker one ...
    assert np.all(np.diff(dist)[drops] < 1e-9)  # ... only at an equal distance
    r = width / 2 + 0.5
    assert np.all(values[dist <= r - 1] == 255) and np.all(values[dist >= r] == 0)
    assert ((values > 0) & (values < 255)).any()  # an anti-aliased edge exists


def test_drawing_twice_is_idempotent_and_order_free():
    rng = np.random.default_rng(11)
    segs, widths = seven_segment_numbers(rng)
    once = _core.draw_segments(np.zeros((800, 1280), np.uint8), segs, widths)
    twice = _core.draw_segments(once.copy(), segs, widths)
    assert np.array_equal(once, twice)
    reverse = _core.draw_segments(
        np.zeros((800, 1280), np.uint8), segs[::-1].copy(), widths[::-1].copy()
    )
    assert np.array_equal(once, reverse)


def test_draw_in_place_returns_the_bitmap():
    bitmap = np.zeros((H, W), np.uint8)
    out = _core.draw_segments(bitmap, np.array([[[10.0, 10.0], [50.0, 40.0]]]), np.array([4.0]))
    assert out is bitmap and bitmap.any()


def test_zero_length_segment_is_a_symmetric_disc():
    bitmap = _core.draw_segments(
        np.zeros((H, W), np.uint8), np.array([[[60.0, 50.0], [60.0, 50.0]]]), np.array([9.0])
    )
    patch = bitmap[50 - 8 : 50 + 9, 60 - 8 : 60 + 9]
    assert np.array_equal(patch, patch.T) and np.array_equal(patch, patch[::-1])
    assert patch[8, 8] == 255 and bitmap.sum() == patch.sum()


def test_empty_inputs():
    segs, widths = np.zeros((0, 2, 2)), np.zeros(0)
    bitmap = np.full((H, W), 3, np.uint8)
    assert np.all(_core.draw_segments(bitmap, segs, widths) == 3)
    empty = np.zeros((0, W), np.uint8)
    _core.draw_segments(empty, np.array([[[0.0, 0.0], [10.0, 10.0]]]), np.array([3.0]))


# (3) Bad input: TypeError for a dtype, ValueError for the rest, never a crash -------------

SEG = np.array([[[10.0, 10.0], [50.0, 40.0]]])
WID = np.array([4.0])


@pytest.mark.parametrize(
    "key, args",
    [
        ("bitmap", (np.zeros((H, W), np.float32), SEG, WID)),
        ("bitmap", (np.zeros((H, W), np.int8), SEG, WID)),
        ("bitmap", ([[0, 0], [0, 0]], SEG, WID)),
        ("segments_px", (np.zeros((H, W), np.uint8), SEG.astype(np.float32), WID)),
        ("segments_px", (np.zeros((H, W), np.uint8), SEG.astype(np.int64), WID)),
        ("segments_px", (np.zeros((H, W), np.uint8), SEG.tolist(), WID)),
        ("widths_px", (np.zeros((H, W), np.uint8), SEG, WID.astype(np.float32))),
        ("widths_px", (np.zeros((H, W), np.uint8), SEG, 4.0)),
    ],
)
def test_draw_wrong_dtype_raises_type_error(key, args):
    with pytest.raises(TypeError, match=key):
        _core.draw_segments(*args)


def read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@pytest.mark.parametrize(
    "key, args",
    [
        ("bitmap", (np.zeros((H, W, 3), np.uint8), SEG, WID)),
        ("bitmap", (np.zeros(H * W, np.uint8), SEG, WID)),
        ("bitmap", (read_only(np.zeros((H, W), np.uint8)), SEG, WID)),
        ("bitmap", (np.zeros((H, 2 * W), np.uint8)[:, ::2], SEG, WID)),
        ("bitmap", (np.zeros((W, H), np.uint8).T, SEG, WID)),
        ("segments_px", (np.zeros((H, W), np.uint8), SEG.reshape(1, 4), WID)),
        ("segments_px", (np.zeros((H, W), np.uint8), np.zeros((1, 2, 3)), WID)),
        ("segments_px", (np.zeros((H, W), np.uint8), np.zeros((1, 2, 4))[:, :, ::2], WID)),
        ("widths_px", (np.zeros((H, W), np.uint8), SEG, np.array([4.0, 5.0]))),
        ("widths_px", (np.zeros((H, W), np.uint8), SEG, np.array([[4.0]]))),
    ],
)
def test_draw_bad_value_raises_value_error(key, args):
    with pytest.raises(ValueError, match=key):
        _core.draw_segments(*args)


def bad_K(i: int, j: int, value: float) -> np.ndarray:
    K = K_P.copy()
    K[i, j] = value
    return K


def bad_T(i: int, j: int, value: float) -> np.ndarray:
    T = np.eye(4)
    T[i, j] = value
    return T


P3 = np.array([[0.0, 0.0, 1.0]])


@pytest.mark.parametrize(
    "key, args",
    [
        ("points_w", (P3.astype(np.float32), np.eye(4), K_P)),
        ("points_w", (P3.tolist(), np.eye(4), K_P)),
        ("T_p_w", (P3, np.eye(4, dtype=np.float32), K_P)),
        ("K_p", (P3, np.eye(4), K_P.astype(np.int64))),
    ],
)
def test_project_wrong_dtype_raises_type_error(key, args):
    with pytest.raises(TypeError, match=key):
        _core.project_to_projector(*args)


@pytest.mark.parametrize(
    "key, args",
    [
        ("points_w", (np.zeros((4, 2)), np.eye(4), K_P)),
        ("points_w", (np.zeros(3), np.eye(4), K_P)),
        ("points_w", (np.zeros((3, 4)).T, np.eye(4), K_P)),
        ("T_p_w", (P3, np.eye(3), K_P)),
        ("T_p_w", (P3, np.eye(4).T.copy()[:, :3], K_P)),
        ("T_p_w", (P3, bad_T(0, 3, np.nan), K_P)),
        ("T_p_w", (P3, bad_T(1, 1, np.inf), K_P)),
        ("T_p_w", (P3, bad_T(3, 0, 0.1), K_P)),
        ("T_p_w", (P3, bad_T(3, 3, 2.0), K_P)),
        ("T_p_w", (P3, np.asfortranarray(bad_T(0, 1, 0.5)), K_P)),
        ("K_p", (P3, np.eye(4), bad_K(2, 2, 2.0))),
        ("K_p", (P3, np.eye(4), bad_K(2, 0, 0.1))),
        ("K_p", (P3, np.eye(4), bad_K(2, 1, 1.0))),
        ("K_p", (P3, np.eye(4), bad_K(1, 0, 1.0))),
        ("K_p", (P3, np.eye(4), bad_K(0, 0, -1500.0))),
        ("K_p", (P3, np.eye(4), bad_K(1, 1, 0.0))),
        ("K_p", (P3, np.eye(4), bad_K(0, 2, np.nan))),
        ("K_p", (P3, np.eye(4), np.eye(4))),
    ],
)
def test_project_bad_value_raises_value_error(key, args):
    with pytest.raises(ValueError, match=key):
        _core.project_to_projector(*args)


@pytest.mark.parametrize(
    "segs, widths",
    [
        ([[[-1e300, 5.0], [1e300, 5.0]]], [3.0]),
        ([[[-1e300, -1e300], [1e300, 1e300]]], [3.0]),
        ([[[1e300, 1e300], [1e300, 1e300]]], [3.0]),
        ([[[-1e154, 5.3], [1e154, 20.7]]], [3.0]),
        ([[[-1.7e308, 5.0], [1.7e308, 5.0]]], [1.7e308]),
        ([[[10.0, 5.0], [10.0 + 1e-300, 5.0 + 1e-155]]], [6.0]),
        ([[[10.0, 5.0], [20.0, 5.0]]], [np.nan]),
        ([[[10.0, 5.0], [20.0, 5.0]]], [-np.inf]),
        ([[[10.0, 5.0], [20.0, 5.0]]], [-1e300]),
    ],
)
def test_never_a_crash(segs, widths):
    segs, widths = np.array(segs, float), np.array(widths, float)
    with warnings.catch_warnings():  # the twin's overflows
        warnings.simplefilter("ignore", RuntimeWarning)
        want, got = both(np.zeros((H, W), np.uint8), segs, widths)
    assert_same(want, got)


def test_project_never_a_crash():
    points = np.array([[1e300, -1e300, 1e300], [np.inf, 0, 1], [0, 0, np.inf], [1e-300, 0, 1e-300]])
    got = _core.project_to_projector(points, np.eye(4), K_P)
    assert got.shape == (4, 2)
