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

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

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
    """One argument: ``kind`` is 'array', 'int', 'float', 'pair' or 'object'."""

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
    "separate_regions": _separate,
}

# the public names of camproj._core that the builders cover (build_info is a dict)
COVERED = set(BUILDERS)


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


def mutate(s: Source, call: Call, max_mutations: int = 2) -> Call:
    """Break up to ``max_mutations`` arguments of ``call`` (none with some probability)."""
    names = list(call.args)
    for _ in range(s.int(0, max_mutations)):
        name = s.pick(names)
        arg = call.args[name]
        if arg.kind == "array":
            v = _mutate_array(s, arg.value, arg.writable)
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
