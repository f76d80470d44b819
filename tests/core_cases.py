"""Calls of every ``camproj._core`` binding, valid and broken, from a stream of choices.

Shared by the Hypothesis suite (tests/test_bindings_fuzz.py, choices drawn by Hypothesis)
and the Atheris targets (fuzz/, choices consumed from libFuzzer's bytes): both describe a
call the same way, so a crash found by one is replayed by the other.

A case is built in two steps: :func:`valid_call` makes arguments the binding should accept
(right dtypes and shapes, a pinhole K, a unit plane normal, a rigid transform, random
content), then :func:`mutate` breaks zero or more of them the ways callers get them wrong:
another dtype, rank or extent, a non-contiguous or read-only view, an empty array,
NaN / inf / 1e300 values, a non-array, an integer or float parameter out of range. The
property (:func:`check_call`): the binding returns a result of the documented structure,
or raises ValueError / TypeError, and nothing else: no other exception, no crash, no hang.
"""

from __future__ import annotations

import atexit
import math
import shutil
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from camproj import _core

HUGE = (1e300, -1e300, 1e38, 3.5e38, 2.0**31, -(2.0**31), 1e15, 1e9)
SPECIAL = (math.nan, math.inf, -math.inf, *HUGE, 0.0, -0.0, 1e-300, -1.0)
BAD_INTS = (-1, 0, -(2**31), 2**31 - 1, 2**31, 2**63, -(2**63) - 1, 10**6, 127, 128, 3601)


class Source:
    """A stream of choices; subclasses draw them from Hypothesis, libFuzzer or numpy."""

    def int(self, lo: int, hi: int) -> int:
        raise NotImplementedError

    def pick(self, seq: tuple | list) -> object:
        return seq[self.int(0, len(seq) - 1)]

    def chance(self, percent: int) -> bool:
        return self.int(0, 99) < percent

    def float_in(self, lo: float, hi: float) -> float:
        return lo + (hi - lo) * self.int(0, 1000) / 1000.0


class RandomSource(Source):
    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def int(self, lo: int, hi: int) -> int:
        return int(self.rng.integers(lo, hi, endpoint=True))


@dataclass
class Arg:
    """One argument: ``kind`` is 'array', 'int', 'float', 'pair', 'object' or 'file' (the
    path of a file the binding reads)."""

    value: object
    kind: str
    writable: bool = False  # an output the binding writes into


@dataclass
class Call:
    name: str  # what the report prints: the binding's name
    fn: Callable
    args: dict[str, Arg]  # in positional order; ``positional`` of them go by position
    positional: int
    check: Callable[[object, dict], None]  # asserts the structure of a result
    mutated: list[str] = field(default_factory=list)

    def invoke(self) -> object:
        items = list(self.args.items())
        pos = [a.value for _, a in items[: self.positional]]
        kw = {k: a.value for k, a in items[self.positional :]}
        return self.fn(*pos, **kw)


# ---------------------------------------------------------------------------------------
# valid inputs


def _rng(s: Source) -> np.random.Generator:
    return np.random.default_rng(s.int(0, 2**32 - 1))


def _K(s: Source, W: int, H: int, skew: bool = False) -> np.ndarray:
    f = s.float_in(0.5, 3.0) * max(W, H)
    K = np.array([[f, 0.0, W / 2.0], [0.0, f * s.float_in(0.9, 1.1), H / 2.0], [0.0, 0.0, 1.0]])
    if skew:
        K[0, 1] = s.float_in(-0.1, 0.1)
    return K


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _plane(s: Source, rng: np.random.Generator) -> np.ndarray:
    n = np.array([0.0, -0.3, -1.0]) + 0.2 * rng.normal(size=3)
    n /= np.linalg.norm(n)
    return np.array([*n, s.float_in(0.3, 2.0)])


def _T_table(plane: np.ndarray) -> np.ndarray:
    """A table frame in the camera frame: z = the plane normal, origin on the plane."""
    n = plane[:3]
    x = np.cross([0.0, 1.0, 0.0], n)
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, n
    T[:3, 3] = -plane[3] * n
    return T


def _rigid(rng: np.random.Generator, dist: float = 0.3) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rotation(rng) if rng.random() < 0.3 else np.eye(3)
    T[:3, 3] = rng.normal(scale=dist, size=3)
    return T


def _image(rng: np.random.Generator, shape: tuple) -> np.ndarray:
    return rng.integers(0, 256, size=shape, dtype=np.uint8)


def _depth(s: Source, rng: np.random.Generator, H: int, W: int) -> np.ndarray:
    z = rng.uniform(0.4, 1.6, size=(H, W)).astype(np.float32)
    z[rng.random((H, W)) < 0.1] = 0.0
    if s.chance(20):  # holes as NaN, as a Kinect driver may give them
        z[rng.random((H, W)) < 0.05] = np.nan
    return z


def _size(s: Source, lo: int = 1, hi: int = 40) -> tuple[int, int]:
    return s.int(lo, hi), s.int(lo, hi)


def _arr(kind: str = "array", **kw: object) -> Callable:
    return lambda v: Arg(v, kind, **kw)


A = _arr()


def _is(result: object, shape: tuple, dtype: object) -> None:
    assert isinstance(result, np.ndarray), type(result)
    assert result.shape == shape, (result.shape, shape)
    assert result.dtype == np.dtype(dtype), (result.dtype, dtype)


def _composite(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 1, 24)
    Hp, Wp = _size(s, 1, 24)
    Hs, Ws = _size(s, 1, 24)
    rgb_bitmap = s.chance(50)
    args = {
        "room": A(_image(rng, (H, W, 3))),
        "albedo": A(_image(rng, (H, W, 3))),
        "depth_m": A(_depth(s, rng, H, W)),
        "K_cam": A(_K(s, W, H)),
        "T_p_c": A(_rigid(rng, 0.1)),
        "shadow_depth_m": A(_depth(s, rng, Hs, Ws)),
        "K_shadow": A(_K(s, Ws, Hs)),
        "bitmap": A(_image(rng, (Hp, Wp, 3) if rgb_bitmap else (Hp, Wp))),
        "K_proj": A(_K(s, Wp, Hp)),
        "room_gain": Arg(s.float_in(0.0, 2.0), "float"),
        "projector_irradiance": Arg(s.float_in(0.0, 3.0), "float"),
        "black_level": Arg(s.float_in(0.0, 0.1), "float"),
        "shadow_bias_m": Arg(s.float_in(0.0, 0.01), "float"),
        "shadow_bias_rel": Arg(s.float_in(0.0, 0.01), "float"),
        "out": Arg(np.zeros((H, W, 3), np.uint8) if s.chance(50) else None, "array", True),
        "irradiance_out": Arg(
            np.zeros((H, W, 3), np.float32) if s.chance(50) else None, "array", True
        ),
    }

    def check(r: object, a: dict) -> None:
        H, W = a["room"].shape[:2]
        assert isinstance(r, tuple) and len(r) == 2
        _is(r[0], (H, W, 3), np.uint8)
        _is(r[1], (H, W, 3), np.float32)

    return Call("composite_projector", _core.composite_projector, args, 9, check)


def _saliency(s: Source) -> Call:
    rng = _rng(s)
    H, W = 4 * s.int(16, 20), 4 * s.int(16, 20)
    disp = np.zeros((H, W), np.float32)
    disp[H // 4 : H // 2, W // 3 : W // 2] = rng.uniform(0.5, 2.0)
    args = {
        "rgb": A(_image(rng, (H, W, 3))),
        "disparity": A(disp),
        "weight_tau": Arg(s.float_in(0.0, 0.9), "float"),
    }

    def check(r: object, a: dict) -> None:
        h, w = a["rgb"].shape[0] // 4, a["rgb"].shape[1] // 4
        assert isinstance(r, tuple) and len(r) == 3
        _is(r[0], (h, w), np.float32)
        _is(r[1], (4, h, w), np.float32)
        _is(r[2], (4,), np.float32)

    return Call("saliency", _core.saliency, args, 2, check)


def _normalize(s: Source) -> Call:
    rng = _rng(s)
    h, w = _size(s, 1, 30)
    args = {
        "map": A(rng.uniform(0, 5, size=(h, w)).astype(np.float32)),
        "floor": Arg(s.float_in(0.0, 1.0), "float"),
    }

    def check(r: object, a: dict) -> None:
        _is(r, a["map"].shape, np.float32)

    return Call("saliency_normalize", _core.saliency_normalize, args, 1, check)


def _feature_weight(s: Source) -> Call:
    rng = _rng(s)
    h, w = _size(s, 1, 30)
    args = {
        "map": A(rng.uniform(0, 5, size=(h, w)).astype(np.float32)),
        "weight_tau": Arg(s.float_in(0.0, 0.9), "float"),
    }

    def check(r: object, a: dict) -> None:
        assert isinstance(r, float)

    return Call("saliency_feature_weight", _core.saliency_feature_weight, args, 1, check)


def _preprocess(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 1, 32)
    plane = _plane(s, rng)
    args = {
        "depth_m": A(_depth(s, rng, H, W)),
        "K": A(_K(s, W, H)),
        "plane": A(plane),
        "T_w_table": A(_T_table(plane)),
        "table_margin_m": Arg(s.float_in(0.0, 0.02), "float"),
        "max_height_m": Arg(s.float_in(0.1, 0.5), "float"),
        "workspace_x_m": Arg((-0.3, 0.3), "pair"),
        "workspace_y_m": Arg((-0.2, 0.2), "pair"),
        "histogram_bins": Arg(s.int(1, 256), "int"),
    }

    def check(r: object, a: dict) -> None:
        assert isinstance(r, tuple) and len(r) == 3
        for m in r:
            _is(m, a["depth_m"].shape, np.float32)

    return Call("preprocess_disparity", _core.preprocess_disparity, args, 4, check)


def _segment(s: Source) -> Call:
    rng = _rng(s)
    h, w = _size(s, 1, 12)
    k = s.int(1, 4)
    disp = rng.uniform(0.5, 2.0, size=(h * k, w * k)).astype(np.float32)
    disp[rng.random(disp.shape) < 0.3] = 0.0
    args = {
        "saliency_mask": A((rng.random((h, w)) < 0.5).astype(np.uint8)),
        "disparity": A(disp),
        "min_area_px": Arg(s.int(0, 20), "int"),
    }

    def check(r: object, a: dict) -> None:
        assert isinstance(r, tuple) and len(r) == 2
        _is(r[0], a["disparity"].shape, np.int32)
        assert isinstance(r[1], int) and 0 <= r[1] <= int(r[0].max(initial=0))

    return Call("segment_regions", _core.segment_regions, args, 2, check)


def _region_points(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 1, 32)
    n = s.int(0, min(5, H * W))  # n <= H * W
    args = {
        "depth_m": A(_depth(s, rng, H, W)),
        "K": A(_K(s, W, H)),
        "labels": A(rng.integers(0, n + 1, size=(H, W)).astype(np.int32)),
        "n": Arg(n, "int"),
    }

    def check(r: object, a: dict) -> None:
        assert isinstance(r, tuple) and len(r) == 2
        points, offsets = r
        _is(offsets, (int(a["n"]) + 1,), np.int64)
        _is(points, (int(offsets[-1]), 3), np.float32)

    return Call("region_points", _core.region_points, args, 4, check)


def _object_frames(s: Source) -> Call:
    rng = _rng(s)
    n = s.int(0, 4)
    counts = [s.int(0, 60) for _ in range(n)]
    pts = rng.normal(scale=0.05, size=(sum(counts), 3)) + [0.0, 0.0, 1.0]
    args = {
        "points": A(pts.astype(np.float32)),
        "offsets": A(np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)),
        "plane": A(_plane(s, rng)),
        "mahalanobis_T": Arg(s.float_in(0.5, 4.0), "float"),
        "min_points": Arg(s.int(1, 40), "int"),
    }

    def check(r: object, a: dict) -> None:
        n = len(a["offsets"]) - 1
        assert isinstance(r, dict)
        for k in ("mean", "eigenvalues", "p_pi", "x_pi1", "x_pi2", "w", "w_prime", "extent_m"):
            _is(r[k], (n, 3), np.float64)
        _is(r["axes"], (n, 3, 3), np.float64)
        _is(r["inliers"], (n,), np.int64)
        _is(r["valid"], (n,), np.bool_)

    return Call("object_frames", _core.object_frames, args, 3, check)


def _project(s: Source) -> Call:
    rng = _rng(s)
    N = s.int(0, 50)
    args = {
        "points_w": A(rng.normal(scale=0.5, size=(N, 3)) + [0.0, 0.0, 1.0]),
        "T_p_w": A(_rigid(rng)),
        "K_p": A(_K(s, 800, 600, skew=s.chance(30))),
    }

    def check(r: object, a: dict) -> None:
        _is(r, (len(a["points_w"]), 2), np.float64)

    return Call("project_to_projector", _core.project_to_projector, args, 3, check)


def _draw(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 0, 40)
    M = s.int(0, 6)
    args = {
        "bitmap": Arg(np.zeros((H, W), np.uint8), "array", True),
        "segments_px": A(rng.uniform(-10, 50, size=(M, 2, 2))),
        "widths_px": A(rng.uniform(-1, 8, size=M)),
    }

    def check(r: object, a: dict) -> None:
        assert r is a["bitmap"]

    return Call("draw_segments", _core.draw_segments, args, 3, check)


def _arrow(s: Source) -> Call:
    from camproj.reference.raster import draw_segments

    rng = _rng(s)
    H, W = _size(s, 1, 64)
    diff = np.zeros((H, W), np.uint8)
    if s.chance(70):  # an arrow: three segments from one vertex
        a = rng.uniform(0.3, 0.7, size=2) * [W, H]
        ends = [a + rng.uniform(-0.5, 0.5, size=2) * [W, H] for _ in range(3)]
        segs = np.array([[a, e] for e in ends])
        diff = draw_segments(diff, segs, np.full(3, 3.0))
    diff = np.maximum(diff, _image(rng, (H, W)) // s.pick((255, 8, 2))).astype(np.uint8)
    args = {
        "diff": A(diff),
        "threshold": Arg(s.int(1, 255), "int"),
        "band": Arg(s.float_in(0.5, 6.0), "float"),
        "min_votes": Arg(s.int(2, 40), "int"),
        "min_length": Arg(s.float_in(2.0, 20.0), "float"),
        "max_gap": Arg(s.int(0, 5), "int"),
        "theta_bins": Arg(s.int(8, 360), "int"),
    }

    def check(r: object, a: dict) -> None:
        assert isinstance(r, dict) and isinstance(r["ok"], bool) and isinstance(r["reason"], str)
        for k in "abcd":
            _is(r[k], (2,), np.float64)
        _is(r["segments"], (3, 2, 2), np.float64)

    return Call("arrow_features", _core.arrow_features, args, 1, check)


def _klt(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 1, 48)
    prev = _image(rng, (H, W))
    shift = s.int(-2, 2)
    nxt = np.roll(prev, shift, axis=1)
    N = s.int(0, 8)
    pts = rng.uniform(-5, 1.1, size=(N, 2)) * [W, H]
    args = {
        "prev": A(prev),
        "next": A(nxt),
        "points": A(pts),
        "window": Arg(s.pick((3, 5, 7, 11, 21)), "int"),
        "levels": Arg(s.int(0, 4), "int"),
        "iterations": Arg(s.int(1, 30), "int"),
        "epsilon": Arg(s.float_in(0.001, 0.1), "float"),
        "min_eigen": Arg(s.float_in(0.0, 0.01), "float"),
    }

    def check(r: object, a: dict) -> None:
        N = len(a["points"])
        assert isinstance(r, tuple) and len(r) == 3
        _is(r[0], (N, 2), np.float64)
        _is(r[1], (N,), np.bool_)
        _is(r[2], (N,), np.float64)

    return Call("klt_track", _core.klt_track, args, 3, check)


def _gains_kw(s: Source) -> dict:
    return {
        "gain": Arg(s.float_in(0.1, 2.0), "float"),
        "alpha_image": Arg(s.float_in(0.0, 1.0), "float"),
        "alpha_pose": Arg(s.float_in(0.1, 1.0), "float"),
        "depth_gain": Arg(s.float_in(0.0, 1.9), "float"),
        "depth_reg": Arg(s.float_in(0.01, 1.0), "float"),
        "z_min": Arg(s.float_in(0.05, 0.2), "float"),
        "z_max": Arg(s.float_in(1.0, 3.0), "float"),
    }


def _sipvs_gains(s: Source) -> Call:
    def check(r: object, a: dict) -> None:
        assert isinstance(r, _core.SipvsGains)

    return Call("SipvsGains", _core.SipvsGains, _gains_kw(s), 0, check)


def _points4(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-0.3, 0.3, size=(4, 2))


def _sipvs_step(s: Source) -> Call:
    rng = _rng(s)
    gains = None
    if s.chance(50):
        gains = _core.SipvsGains(**{k: a.value for k, a in _gains_kw(s).items()})
    args = {
        "points": A(_points4(rng)),
        "goal_points": A(_points4(rng)),
        "pose_error": A(rng.normal(scale=0.1, size=6)),
        "depths": A(rng.uniform(0.2, 1.0, size=4)),
        "v_prev": A(rng.normal(scale=0.05, size=6)),
        "points_velocity": A(rng.normal(scale=0.01, size=(4, 2))),
        "gains": Arg(gains, "object"),
    }

    def check(r: object, a: dict) -> None:
        assert isinstance(r, tuple) and len(r) == 2
        _is(r[0], (6,), np.float64)
        _is(r[1], (4,), np.float64)

    return Call("sipvs_step", _core.sipvs_step, args, 6, check)


def _ibvs(s: Source) -> Call:
    rng = _rng(s)

    def step(gain: float, points: object, goal_points: object, depths: object) -> object:
        return _core.IbvsVisp(gain).step(points, goal_points, depths)

    args = {
        "gain": Arg(s.float_in(0.1, 2.0), "float"),
        "points": A(_points4(rng)),
        "goal_points": A(_points4(rng)),
        "depths": A(rng.uniform(0.2, 1.0, size=4)),
    }
    return Call("IbvsVisp.step", step, args, 4, lambda r, a: _is(r, (6,), np.float64))


def _pbvs(s: Source) -> Call:
    rng = _rng(s)

    def step(gain: float, pose_error: object) -> object:
        return _core.PbvsVisp(gain).step(pose_error)

    args = {
        "gain": Arg(s.float_in(0.1, 2.0), "float"),
        "pose_error": A(rng.normal(scale=0.1, size=6)),
    }
    return Call("PbvsVisp.step", step, args, 2, lambda r, a: _is(r, (6,), np.float64))


def _plane_fit(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 1, 40)
    args = {
        "depth_m": A(_depth(s, rng, H, W)),
        "K": A(_K(s, W, H)),
        "stride_px": Arg(s.int(1, 8), "int"),
        "iterations": Arg(s.int(1, 100), "int"),
        "inlier_m": Arg(s.float_in(0.001, 0.05), "float"),
        "max_normal_y": Arg(s.float_in(-1.0, 1.0), "float"),
        "refine_iterations": Arg(s.int(0, 3), "int"),
        "seed": Arg(s.int(0, 2**32), "int"),
        "confidence": Arg(s.float_in(0.5, 1.0), "float"),
    }

    def check(r: object, a: dict) -> None:
        assert isinstance(r, dict) and isinstance(r["found"], bool)
        _is(r["plane"], (4,), np.float64)
        assert isinstance(r["inliers"], int) and isinstance(r["rms_m"], float)

    return Call("fit_support_plane", _core.fit_support_plane, args, 2, check)


def _flying(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 1, 40)
    args = {
        "depth_m": A(_depth(s, rng, H, W)),
        "support_abs_m": Arg(s.float_in(0.0, 0.05), "float"),
        "support_rel": Arg(s.float_in(0.0, 0.1), "float"),
        "min_support": Arg(s.int(0, 8), "int"),
    }
    return Call("remove_flying_pixels", _core.remove_flying_pixels, args, 1,
                lambda r, a: _is(r, a["depth_m"].shape, np.float32))  # fmt: skip


def _holes(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 1, 40)
    args = {
        "depth_m": A(_depth(s, rng, H, W)),
        "max_hole_px": Arg(s.int(0, 2500), "int"),
        "hole_fit_rms_m": Arg(s.float_in(0.0, 0.05), "float"),
    }
    return Call("fill_surface_holes", _core.fill_surface_holes, args, 1,
                lambda r, a: _is(r, a["depth_m"].shape, np.float32))  # fmt: skip


def _recentre(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 1, 40)
    N = s.int(0, 5)
    args = {
        "img": A(_image(rng, (H, W))),
        "px": A(rng.uniform(-5, max(H, W) + 5, size=(N, 2))),
        "radius_px": A(rng.integers(0, 12, size=N).astype(np.int32)),
        "min_peak": Arg(s.float_in(0.0, 100.0), "float"),
    }
    return Call("recentre_on_dots", _core.recentre_on_dots, args, 3,
                lambda r, a: _is(r, (len(a["px"]), 2), np.float64))  # fmt: skip


def _refine_pose(s: Source) -> Call:
    rng = _rng(s)
    N = s.int(3, 8)
    X = np.column_stack([rng.uniform(-0.1, 0.1, (N, 2)), np.zeros(N)])
    R0, t0 = _rotation(rng) if s.chance(30) else np.eye(3), np.array([0.0, 0.0, 0.6])
    K = _K(s, 640, 480)
    Y = X @ R0.T + t0
    px = Y[:, :2] / Y[:, 2:] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    args = {
        "points": A(X),
        "px": A(px + rng.normal(0, 0.5, px.shape)),
        "K": A(K),
        "dist": A(rng.normal(0, 0.05, 5)),
        "R0": A(R0),
        "t0": A(t0 + rng.normal(0, 0.01, 3)),
        "max_iterations": Arg(s.int(1, 60), "int"),
        "step_tol": Arg(s.float_in(0.0, 1e-6), "float"),
    }

    def check(r: object, a: dict) -> None:
        assert isinstance(r, tuple) and len(r) == 5 and isinstance(r[0], bool)
        _is(r[1], (3, 3), np.float64)
        _is(r[2], (3,), np.float64)
        assert isinstance(r[3], int) and isinstance(r[4], float)

    return Call("refine_pose", _core.refine_pose, args, 6, check)


def _pose_step(s: Source) -> Call:
    call = _refine_pose(s)
    rng = _rng(s)
    R_sum = _rotation(rng) * s.float_in(0.0, 5.0)
    args = {k: call.args[k] for k in ("points", "px", "K", "dist", "R0", "t0")}
    args.update(
        refine=Arg(s.chance(70), "object"),
        T_a_c=A(_rigid(rng)),
        W=Arg(s.float_in(0.0, 5.0), "float"),
        R_sum=A(R_sum),
        t_sum=A(rng.normal(0, 0.5, 3)),
        forget=Arg(s.float_in(0.0, 1.0), "float"),
    )

    def check(r: object, a: dict) -> None:
        assert isinstance(r, tuple) and len(r) == 7 and isinstance(r[0], bool)
        for i in (1, 2, 6):
            _is(r[i], (4, 4), np.float64)
        assert isinstance(r[3], float)
        _is(r[4], (3, 3), np.float64)
        _is(r[5], (3,), np.float64)

    return Call("pose_step", _core.pose_step, args, 12, check)


def _separate(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 1, 32)
    n = s.int(0, min(4, H * W))  # n <= H * W
    args = {
        "depth_m": A(_depth(s, rng, H, W)),
        "K": A(_K(s, W, H)),
        "plane": A(_plane(s, rng)),
        "labels": A(rng.integers(0, n + 1, size=(H, W)).astype(np.int32)),
        "n": Arg(n, "int"),
        "cell_m": Arg(s.float_in(0.004, 0.05), "float"),
        "min_cell_points": Arg(s.int(1, 3), "int"),
        "min_core_cells": Arg(s.int(0, 8), "int"),
        "min_points": Arg(s.int(0, 50), "int"),
        "merge_height_m": Arg(s.float_in(-0.01, 0.03), "float"),
        "depth_margin_m": Arg(s.float_in(0.0, 0.03), "float"),
    }

    def check(r: object, a: dict) -> None:
        assert isinstance(r, tuple) and len(r) == 2
        _is(r[0], a["depth_m"].shape, np.int32)
        assert isinstance(r[1], int) and 0 <= r[1] <= max(int(r[0].max(initial=0)), 0)

    return Call("separate_regions", _core.separate_regions, args, 5, check)


# ---- seed 003: vocabulary tree and ferns ----------------------------------------------

_TMP: list[Path] = []  # one scratch folder per process, for the vocabulary files


def _scratch() -> Path:
    if not _TMP:
        _TMP.append(Path(tempfile.mkdtemp(prefix="camproj-cases-")))
        atexit.register(shutil.rmtree, _TMP[0], True)
    return _TMP[0]


def _descriptors(rng: np.random.Generator, n: int, dim: int) -> np.ndarray:
    """Descriptors around three cluster centres (duplicates among them), float32."""
    centres = rng.normal(scale=4.0, size=(3, dim))
    X = centres[rng.integers(0, 3, size=n)] + rng.normal(size=(n, dim))
    if n > 2:
        X[rng.integers(0, n)] = X[0]
    return X.astype(np.float32)


def _check_tree(t: object, dim: int) -> None:
    assert isinstance(t, _core.VocabTree)
    n = t.n_nodes
    assert t.dim == dim and n >= 1
    _is(t.centres, (n, dim), np.float64)
    for arr in (t.first, t.count, t.depth):
        _is(arr, (n,), np.int32)


def _vocab_tree(s: Source) -> Call:
    rng = _rng(s)
    dim = s.int(1, 8)

    def build_and_quantize(
        descriptors: object, queries: object, branching: int, levels: int, iterations: int,
        seed: int,
    ) -> object:  # fmt: skip
        t = _core.VocabTree.build(
            descriptors, branching=branching, levels=levels, iterations=iterations, seed=seed
        )
        return t, t.quantize(queries)

    args = {
        "descriptors": A(_descriptors(rng, s.int(1, 80), dim)),
        "queries": A(_descriptors(rng, s.int(0, 10), dim)),
        "branching": Arg(s.int(2, 5), "int"),
        "levels": Arg(s.int(1, 4), "int"),
        "iterations": Arg(s.int(0, 5), "int"),
        "seed": Arg(s.int(0, 2**32), "int"),
    }

    def check(r: object, a: dict) -> None:
        t, path = r
        _check_tree(t, a["descriptors"].shape[1])
        _is(path, (len(a["queries"]), t.levels), np.int32)
        assert path.size == 0 or (path.min() >= -1 and path.max() < t.n_nodes)

    return Call("VocabTree", build_and_quantize, args, 6, check)


def _small_tree(rng: np.random.Generator, dim: int) -> object:
    X = _descriptors(rng, 60, dim)
    return _core.VocabTree.build(X, branching=3, levels=3, iterations=3, seed=int(rng.integers(9)))


def _vocab_database(s: Source) -> Call:
    rng = _rng(s)
    dim = s.int(1, 6)

    def add_finalize_query(
        tree: object, doc_a: object, doc_b: object, doc_c: object, descriptors: object,
        top_k: int, doc: int,
    ) -> object:  # fmt: skip
        db = _core.VocabDatabase(tree)
        for d in (doc_a, doc_b, doc_c):
            db.add(d)
        db.finalize()
        return db, db.query(descriptors, top_k=top_k), db.vector(descriptors), db.doc_vector(doc)

    args = {
        "tree": Arg(_small_tree(rng, dim), "object"),
        "doc_a": A(_descriptors(rng, s.int(0, 30), dim)),
        "doc_b": A(_descriptors(rng, s.int(0, 30), dim)),
        "doc_c": A(_descriptors(rng, s.int(0, 30), dim)),
        "descriptors": A(_descriptors(rng, s.int(0, 30), dim)),
        "top_k": Arg(s.int(1, 5), "int"),
        "doc": Arg(s.int(0, 2), "int"),
    }

    def check(r: object, a: dict) -> None:
        db, (docs, dist), (nodes, vals), v = r
        assert isinstance(db, _core.VocabDatabase) and db.n_docs == 3 and db.finalized
        k = min(int(a["top_k"]), 3)
        _is(docs, (k,), np.int32)
        _is(dist, (k,), np.float64)
        assert np.all((dist >= -1e-9) & (dist <= 2 + 1e-9)), dist
        _is(nodes, (len(vals),), np.int32)
        _is(vals, (len(nodes),), np.float64)
        _is(v, (a["tree"].n_nodes,), np.float64)

    return Call("VocabDatabase", add_finalize_query, args, 7, check)


def _vocab_load(s: Source) -> Call:
    rng = _rng(s)
    dim = s.int(1, 6)
    db = _core.VocabDatabase(_small_tree(rng, dim))
    for _ in range(s.int(0, 3)):
        db.add(_descriptors(rng, s.int(0, 20), dim))
    db.finalize()
    path = _scratch() / "valid.cpvocab"
    db.save(str(path))

    def load_and_query(path: object, descriptors: object) -> object:
        loaded = _core.VocabDatabase.load(path)
        return loaded, loaded.query(descriptors, top_k=3)

    args = {"path": Arg(str(path), "file"), "descriptors": A(_descriptors(rng, 5, dim))}

    def check(r: object, a: dict) -> None:
        loaded, (docs, dist) = r
        assert isinstance(loaded, _core.VocabDatabase) and loaded.finalized
        _check_tree(loaded.tree, loaded.tree.dim)
        _is(docs, (min(3, loaded.n_docs),), np.int32)
        _is(dist, docs.shape, np.float64)

    return Call("VocabDatabase.load", load_and_query, args, 2, check)


def _template(rng: np.random.Generator, H: int, W: int) -> np.ndarray:
    """Blocks of 4 x 4 grey levels with some noise: a texture ferns can tell apart."""
    blocks = rng.integers(0, 256, size=(H // 4 + 1, W // 4 + 1))
    im = np.kron(blocks, np.ones((4, 4)))[:H, :W] + rng.normal(scale=8.0, size=(H, W))
    return np.clip(im, 0, 255).astype(np.uint8)


def _ferns_args(s: Source, rng: np.random.Generator) -> dict:
    H, W = _size(s, 8, 40)
    r = s.int(1, 6)
    C = s.int(1, 12)
    warps = np.tile(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), (s.int(1, 5), 1, 1))
    warps[1:, :, :2] += rng.uniform(-0.15, 0.15, size=(len(warps) - 1, 2, 2))
    warps[1:, :, 2] += rng.uniform(-3.0, 3.0, size=(len(warps) - 1, 2))
    return {
        "template": A(_template(rng, H, W)),
        "keypoints": A(rng.integers(0, [W, H], size=(C, 2)).astype(np.int32)),
        "pairs": A(rng.integers(-r, r + 1, size=(s.int(1, 8), s.int(1, 8), 4)).astype(np.int32)),
        "warps": A(warps),
        "patch_radius": Arg(r, "int"),
        "box_radius": Arg(s.int(0, 2), "int"),
        "prior": Arg(s.float_in(0.1, 2.0), "float"),
        "background": Arg(s.int(0, 255), "int"),
    }


def _ferns_train(s: Source) -> Call:
    args = _ferns_args(s, _rng(s))

    def check(r: object, a: dict) -> None:  # every property of the FernsModel
        M, S = a["pairs"].shape[:2]
        C = len(a["keypoints"])
        assert isinstance(r, _core.FernsModel)
        assert (r.n_ferns, r.depth, r.n_classes) == (M, S, C)
        assert (r.patch_radius, r.box_radius) == (int(a["patch_radius"]), int(a["box_radius"]))
        _is(r.counts, (M, 2**S, C), np.int32)
        _is(r.log_prob, (M, 2**S, C), np.float32)
        _is(r.class_samples, (C,), np.int64)
        _is(r.keypoints, (C, 2), np.int32)
        assert np.all(r.counts.sum(axis=1) == r.class_samples[None, :])

    return Call("ferns_train", _core.ferns_train, args, 4, check)


def _ferns_classify(s: Source) -> Call:
    rng = _rng(s)
    a = {k: v.value for k, v in _ferns_args(s, rng).items()}
    model = _core.ferns_train(a.pop("template"), a.pop("keypoints"), a.pop("pairs"),
                              a.pop("warps"), **a)  # fmt: skip
    H, W = _size(s, 1, 48)
    Q = s.int(0, 10)
    args = {
        "model": Arg(model, "object"),
        "image": A(_template(rng, H, W)),
        "keypoints": A(rng.integers(-5, [W + 5, H + 5], size=(Q, 2)).astype(np.int32)),
    }

    def check(r: object, a: dict) -> None:
        Q = len(a["keypoints"])
        assert isinstance(r, dict)
        _is(r["cls"], (Q,), np.int32)
        _is(r["score"], (Q,), np.float32)
        _is(r["margin"], (Q,), np.float32)
        assert np.all((r["cls"] >= -1) & (r["cls"] < a["model"].n_classes))

    return Call("ferns_classify", _core.ferns_classify, args, 3, check)


def _ferns_warp(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 0, 40)
    A_ = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    A_[:, :2] += rng.uniform(-0.3, 0.3, size=(2, 2))
    A_[:, 2] = rng.uniform(-5.0, 5.0, size=2)
    args = {
        "template": A(_template(rng, H, W)),
        "A": A(A_),
        "background": Arg(s.int(0, 255), "int"),
    }
    return Call("ferns_warp", _core.ferns_warp, args, 3,
                lambda r, a: _is(r, a["template"].shape, np.uint8))  # fmt: skip


# ---- seed 002: COERSU ---------------------------------------------------------------------


def _coloured_scene(s: Source, rng: np.random.Generator, H: int, W: int) -> np.ndarray:
    """A background colour with up to three coloured rectangles and some noise."""
    im = np.empty((H, W, 3), np.float64)
    im[:] = rng.integers(0, 256, size=3)
    for _ in range(s.int(0, 3)):
        y0, x0 = rng.integers(0, H), rng.integers(0, W)
        im[y0 : y0 + rng.integers(1, H + 1), x0 : x0 + rng.integers(1, W + 1)] = rng.integers(
            0, 256, size=3
        )
    im += rng.normal(scale=s.pick((0.0, 2.0, 10.0)), size=im.shape)
    return np.clip(im, 0, 255).astype(np.uint8)


def _coersu_segment(s: Source) -> Call:
    rng = _rng(s)
    zoom = s.int(1, 3)
    H, W = _size(s, zoom, 40)
    args = {
        "rgb": A(_coloured_scene(s, rng, H, W)),
        "zoom": Arg(zoom, "int"),
        "sigma_px": Arg(s.float_in(0.0, 2.0), "float"),
        "edge_low": Arg(s.float_in(0.0, 50.0), "float"),
        "edge_high": Arg(s.float_in(0.0, 100.0), "float"),
        "color_tol": Arg(s.float_in(0.0, 30.0), "float"),
        "min_area_px": Arg(s.int(1, 60), "int"),
        "bg_tol": Arg(s.float_in(0.0, 60.0), "float"),
        "sat_gate": Arg(s.float_in(0.0, 1.0), "float"),
        "grow_px": Arg(s.int(0, 4), "int"),
    }

    def check(r: object, a: dict) -> None:
        H, W = a["rgb"].shape[:2]
        assert isinstance(r, tuple) and len(r) == 3
        labels, n, edges = r
        _is(labels, (H, W), np.int32)
        _is(edges, (H, W), np.uint8)
        assert isinstance(n, int) and n >= 0
        assert labels.min() >= 0 and labels.max() <= n

    return Call("coersu_segment", _core.coersu_segment, args, 1, check)


def _coersu_label_edges(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 0, 40)
    args = {"labels": A(rng.integers(0, s.int(1, 5), size=(H, W)).astype(np.int32))}
    return Call("coersu_label_edges", _core.coersu_label_edges, args, 1,
                lambda r, a: _is(r, a["labels"].shape, np.uint8))  # fmt: skip


def _coersu_edge_mismatch(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 0, 40)
    args = {
        "edges": A((rng.random((H, W)) < 0.2).astype(np.uint8)),
        "truth": A((rng.random((H, W)) < 0.2).astype(np.uint8)),
        "tol_px": Arg(s.int(0, 5), "int"),
    }

    def check(r: object, a: dict) -> None:
        assert isinstance(r, int) and 0 <= r <= 2 * a["edges"].size

    return Call("coersu_edge_mismatch", _core.coersu_edge_mismatch, args, 2, check)


def _coersu_region_moments(s: Source) -> Call:
    rng = _rng(s)
    H, W = _size(s, 1, 40)
    n = s.int(0, min(5, H * W))  # n <= H * W
    args = {
        "labels": A(rng.integers(0, n + 1, size=(H, W)).astype(np.int32)),
        "n": Arg(n, "int"),
        "rgb": A(_image(rng, (H, W, 3))),
    }
    return Call("coersu_region_moments", _core.coersu_region_moments, args, 3,
                lambda r, a: _is(r, (int(a["n"]), 17), np.float64))  # fmt: skip


BUILDERS: dict[str, Callable[[Source], Call]] = {
    "composite_projector": _composite,
    "saliency": _saliency,
    "saliency_normalize": _normalize,
    "saliency_feature_weight": _feature_weight,
    "preprocess_disparity": _preprocess,
    "segment_regions": _segment,
    "region_points": _region_points,
    "object_frames": _object_frames,
    "project_to_projector": _project,
    "draw_segments": _draw,
    "arrow_features": _arrow,
    "klt_track": _klt,
    "SipvsGains": _sipvs_gains,
    "sipvs_step": _sipvs_step,
    "IbvsVisp": _ibvs,
    "PbvsVisp": _pbvs,
    "fit_support_plane": _plane_fit,
    "remove_flying_pixels": _flying,
    "fill_surface_holes": _holes,
    "recentre_on_dots": _recentre,
    "refine_pose": _refine_pose,
    "pose_step": _pose_step,
    "separate_regions": _separate,
    "VocabTree": _vocab_tree,
    "VocabDatabase": _vocab_database,
    "VocabDatabase.load": _vocab_load,
    "ferns_train": _ferns_train,
    "ferns_classify": _ferns_classify,
    "ferns_warp": _ferns_warp,
    "coersu_segment": _coersu_segment,
    "coersu_label_edges": _coersu_label_edges,
    "coersu_edge_mismatch": _coersu_edge_mismatch,
    "coersu_region_moments": _coersu_region_moments,
}

# the public names of camproj._core that the builders cover (build_info is a dict): a
# builder "Class.method" covers its class; FernsModel is made by ferns_train, whose check
# reads every one of its properties
COVERED = {name.split(".")[0] for name in BUILDERS} | {"FernsModel"}


# ---------------------------------------------------------------------------------------
# breaking them


def _mutate_array(s: Source, a: object, writable: bool) -> object:
    if not isinstance(a, np.ndarray):  # None (an optional output) or mutated already
        a = np.zeros((3, 3), np.float64 if a is None else np.uint8)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _mutate_ndarray(s, a)


def _mutate_ndarray(s: Source, a: np.ndarray) -> object:
    op = s.int(0, 12)
    if op == 0:  # another dtype
        return a.astype(s.pick((np.float32, np.float64, np.uint8, np.int32, np.int64, bool,
                                np.complex64, ">f8", np.uint16, object)))  # fmt: skip
    if op == 1:  # another rank
        return a[..., None] if s.chance(50) or a.ndim == 0 else a.reshape(-1)
    if op == 2:  # another extent of one axis
        if a.ndim == 0:
            return a.reshape(1)
        axis = s.int(0, a.ndim - 1)
        n = s.pick((0, 1, 2, 3, 5, a.shape[axis] + 1, max(a.shape[axis] - 1, 0)))
        shape = list(a.shape)
        shape[axis] = n
        if math.prod(shape) > 2**24:  # an empty (0, 2**40) mutated again: keep it empty
            shape[axis] = 0
        reps = np.resize(a, shape) if a.size else np.zeros(shape, a.dtype)
        return np.ascontiguousarray(reps)
    if op == 3:  # a non-contiguous view of the same shape
        big = np.repeat(a, 2, axis=-1) if a.ndim else a
        return big[..., ::2] if a.ndim else big
    if op == 4:  # a transposed (Fortran-order) view
        return np.asfortranarray(a) if a.ndim >= 2 else a[::-1]
    if op == 5:  # read-only
        b = a.copy()
        b.flags.writeable = False
        return b
    if op == 6:  # empty, any extent elsewhere
        shape = list(a.shape) or [0]
        shape[s.int(0, len(shape) - 1)] = 0
        if s.chance(30) and len(shape) > 1:
            shape[s.int(0, len(shape) - 1)] = s.pick((2**31, 2**40, 7))
            shape[0] = 0
        return np.empty(shape, a.dtype)
    if op in (7, 8, 9):  # special values in a float array (or written as float into it)
        if a.dtype.kind not in "biuf":
            return a
        b = a.astype(np.float64) if a.dtype.kind not in "f" else a.copy()
        if b.size:
            flat = b.reshape(-1)
            for _ in range(s.int(1, 3)):
                flat[s.int(0, flat.size - 1)] = s.pick(SPECIAL)
        return b.astype(a.dtype) if a.dtype.kind == "f" else b
    if op == 10:  # not an array
        return s.pick((None, 3, 2.5, "abc", [[1.0, 2.0]], a.tolist(), b"x", {"a": 1}))
    if op == 11:  # an integer array with extreme values
        b = a.copy()
        if b.size and b.dtype.kind in "iu":
            info = np.iinfo(b.dtype)
            flat = b.reshape(-1)
            flat[s.int(0, flat.size - 1)] = s.pick((info.min, info.max, 1, 0))
        return b
    return np.asarray(a).copy()


def _mutate_scalar(s: Source, kind: str, v: object) -> object:
    op = s.int(0, 5)
    if op == 0:
        return s.pick(BAD_INTS)
    if op == 1:
        return s.pick(SPECIAL)
    if op == 2:
        return s.pick((None, "1", [1], np.float32(1.5), np.int64(2), True, 1 + 2j))
    if op == 3 and kind == "int" and isinstance(v, int):
        return -v - 1
    if op == 4 and kind == "pair":
        return s.pick(((1.0,), (0.3, -0.3), (math.nan, 1.0), (1e300, -1e300), "ab", (1, 2, 3)))
    if op == 5 and kind == "float" and isinstance(v, float):
        return -v
    return s.pick(HUGE)


def _mutate_file(s: Source, path: object) -> object:
    """A vocabulary file (tests/core_cases.py's kind 'file') damaged the ways files get
    damaged or forged: truncated, bytes overwritten, a header or node-table field set to an
    extreme value, bytes appended; or a path that is no such file."""
    if not isinstance(path, str) or not Path(path).is_file():
        return s.pick((str(_scratch()), str(_scratch() / "missing.cpvocab"), None, 3))
    data = bytearray(Path(path).read_bytes())
    if len(data) < 32:  # damaged already (a second mutation): damage it once more
        return s.pick((str(_scratch()), str(_scratch() / "missing.cpvocab"), None, 3))
    op = s.int(0, 5)
    if op == 0:
        data = data[: s.int(0, len(data) - 1)]
    elif op == 1:
        for _ in range(s.int(1, 4)):
            data[s.int(0, len(data) - 1)] = s.int(0, 255)
    elif op in (2, 3):  # a field: header (version, dim, branching, levels, n_nodes), table
        dim = int.from_bytes(data[12:16], "little")
        n_nodes = min(max(int.from_bytes(data[24:32], "little"), 1), len(data))  # damaged?
        table = 32 + 8 * n_nodes * dim
        fields = [(8, 4), (12, 4), (16, 4), (20, 4), (24, 8), (table + 12 * n_nodes, 8)]
        if op == 3:  # first / count / depth of a node, or a document term
            fields = [(table + 4 * s.int(0, 3 * n_nodes - 1), 4), (len(data) - 4, 4)]
        at, size = s.pick(fields)
        value = s.pick((0, 1, 2, 30, 31, 1000, 2**31 - 1, 2**31, 2**32 - 1, 2**63 - 1, 2**64 - 1))
        data[at : at + size] = (value % 2 ** (8 * size)).to_bytes(size, "little")
    elif op == 4:
        data += bytes(s.int(1, 16))
    else:
        data = bytearray(b"")
    bad = _scratch() / "damaged.cpvocab"
    bad.write_bytes(bytes(data))
    return str(bad)


def mutate(s: Source, call: Call, max_mutations: int = 2) -> Call:
    """Break up to ``max_mutations`` arguments of ``call`` (none with some probability)."""
    names = list(call.args)
    for _ in range(s.int(0, max_mutations)):
        name = s.pick(names)
        arg = call.args[name]
        if arg.kind == "array":
            v = _mutate_array(s, arg.value, arg.writable)
        elif arg.kind == "file":
            v = _mutate_file(s, arg.value)
        elif arg.kind == "object":
            v = s.pick((None, 1, "x", np.zeros(3), _core.SipvsGains()))
        else:
            v = _mutate_scalar(s, arg.kind, arg.value)
        call.args[name] = Arg(v, arg.kind, arg.writable)
        call.mutated.append(name)
    return call


def make_call(s: Source, name: str | None = None, max_mutations: int = 2) -> Call:
    name = name if name is not None else s.pick(sorted(BUILDERS))
    return mutate(s, BUILDERS[name](s), max_mutations)


def describe(call: Call) -> str:
    parts = []
    for k, a in call.args.items():
        v = a.value
        if isinstance(v, np.ndarray):
            ro = "" if v.flags.writeable else " ro"
            cc = "" if v.flags.c_contiguous else " non-contig"
            parts.append(f"{k}=ndarray{v.shape}{v.dtype}{ro}{cc}")
        else:
            parts.append(f"{k}={v!r}"[:80])
    return f"{call.name}({', '.join(parts)}) mutated={call.mutated}"


def check_call(call: Call) -> str:
    """Run the call: 'ok', 'ValueError' or 'TypeError'; anything else is raised as an
    AssertionError naming the call."""
    try:
        result = call.invoke()
    except (ValueError, TypeError) as e:
        msg = str(e)
        named = [k for k in call.args if k in msg]
        assert named, f"{describe(call)}: {type(e).__name__} naming no argument: {msg}"
        return type(e).__name__
    except Exception as e:  # noqa: BLE001 - what the property forbids
        raise AssertionError(f"{describe(call)} raised {type(e).__name__}: {e}") from e
    try:
        call.check(result, {k: a.value for k, a in call.args.items()})
    except AssertionError as e:
        raise AssertionError(f"{describe(call)} returned a wrong result: {e}") from e
    return "ok"
