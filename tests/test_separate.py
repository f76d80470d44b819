"""The separation of touching objects (camproj/separate.hpp): the C++ kernel equals its
numpy twin, splits what stands apart on the table, merges the pieces of one object that a
nearer object cuts in two, drops fragments, and rejects bad input."""

import numpy as np
import pytest

from camproj import _core
from camproj.reference import cloud as ref
from camproj.reference import separate as rsep
from camproj.reference.cloud import SceneBox, SceneCylinder

IMPLS = {"cpp": _core.separate_regions, "reference": rsep.separate_regions}


_CACHE = {}


def _scene(objects, seed=0):
    """The synthetic table scene (cached: the tests only read it)."""
    key = (repr(objects), seed)
    if key not in _CACHE:
        _CACHE[key] = ref.make_table_scene(objects=objects, n_holes=10, seed=seed)
    return _CACHE[key]


def _one_region(sc, indices):
    """One label (1) over every pixel of the given objects: what a merged saliency
    region holds."""
    ids = [3 + i for i in indices]
    return np.isin(sc.ids, ids).astype(np.int32)


def _purity(sc, labels, m):
    """For each output label, the object id most of its pixels see and that share."""
    out = []
    for label in range(1, m + 1):
        ids, counts = np.unique(sc.ids[labels == label], return_counts=True)
        out.append((int(ids[np.argmax(counts)]), counts.max() / counts.sum()))
    return out


def _assert_two_objects(impl, sc, min_purity, **kw):
    """Separating the one region over objects 0 and 1 gives one label for each."""
    out, m = IMPLS[impl](sc.depth_m, sc.K, sc.plane, _one_region(sc, [0, 1]), 1, **kw)
    assert m == 2
    pure = _purity(sc, out, m)
    assert sorted(i for i, _ in pure) == [3, 4]
    assert all(p > min_purity for _, p in pure)
    return out


# a tall box in front, a box 3 cm behind it that it partly hides from the camera
NEAR_FAR = [
    SceneBox(0.0, -0.06, 0.0, (0.08, 0.06, 0.14)),
    SceneBox(0.03, 0.03, np.radians(20.0), (0.10, 0.06, 0.08)),
]
# a long low box cut in two, in the image, by a tall cylinder in front of it
CUT = [
    SceneBox(0.0, 0.06, 0.0, (0.26, 0.04, 0.04)),
    SceneCylinder(0.0, -0.04, 0.03, 0.16),
]
# two boxes whose footprints come within 3 mm of each other at one corner
CORNER = [
    SceneBox(-0.05, 0.0, np.radians(45.0), (0.07, 0.07, 0.05)),
    SceneBox(0.0503, 0.0, np.radians(45.0), (0.07, 0.07, 0.05)),
]
# two boxes of one height side by side, the table seen between them
SIDE_BY_SIDE = [
    SceneBox(-0.06, 0.0, 0.0, (0.06, 0.06, 0.05)),
    SceneBox(0.06, 0.0, 0.0, (0.06, 0.06, 0.05)),
]


@pytest.mark.parametrize("impl", IMPLS)
def test_objects_apart_on_the_table_are_split(impl):
    sc = _scene(NEAR_FAR)
    # they touch in the image: one 8-connected region
    mask = ref.coarse_saliency(sc.ids, [3, 4], k=4)
    _, _, bg = _core.preprocess_disparity(sc.depth_m, sc.K, sc.plane, sc.T_w_table)
    assert _core.segment_regions(mask, bg)[1] == 1
    _assert_two_objects(impl, sc, 0.99)


@pytest.mark.parametrize("impl", IMPLS)
def test_pieces_cut_apart_by_a_nearer_object_are_merged(impl):
    sc = _scene(CUT)
    labels = _one_region(sc, [0, 1])
    off, m_off = IMPLS[impl](sc.depth_m, sc.K, sc.plane, labels, 1, merge_height_m=-1.0)
    assert m_off == 3  # the box's two visible pieces and the cylinder
    assert sorted(i for i, _ in _purity(sc, off, m_off)) == [3, 3, 4]
    out = _assert_two_objects(impl, sc, 0.99)
    # the merge keeps every pixel of both pieces
    assert np.array_equal(out > 0, off > 0)


@pytest.mark.parametrize("impl", IMPLS)
def test_pieces_merged_where_the_nearer_object_s_edge_has_no_depth(impl):
    """The Kinect leaves no depth along a nearer object's outline (its shadow, mixed
    pixels): samples of the gap that land there tell nothing and are not counted, so the
    box cut in two by the cylinder is still one object (issue #14's fifth pass)."""
    import cv2

    sc = _scene(CUT)
    cyl = (sc.ids == 4).astype(np.uint8)
    # no depth in a band 15 px wide inside its outline: most of the gap's samples land there
    edge = cyl.astype(bool) & ~cv2.erode(cyl, np.ones((31, 31), np.uint8)).astype(bool)
    depth = sc.depth_m.copy()
    depth[edge] = 0.0
    labels = _one_region(sc, [0, 1])
    labels[edge] = 0
    out, m = IMPLS[impl](depth, sc.K, sc.plane, labels, 1)
    assert m == 2
    assert sorted(i for i, _ in _purity(sc, out, m)) == [3, 4]


@pytest.mark.parametrize("impl", IMPLS)
def test_a_bridge_at_a_corner_is_split(impl):
    sc = _scene(CORNER)
    labels = _one_region(sc, [0, 1])
    _, m_whole = IMPLS[impl](sc.depth_m, sc.K, sc.plane, labels, 1, min_core_cells=0)
    assert m_whole == 1  # one 8-connected cluster through the corner cells
    _assert_two_objects(impl, sc, 0.97)


@pytest.mark.parametrize("impl", IMPLS)
def test_thin_objects_are_not_split(impl):
    """A lying pen-like box two cells wide erodes away whole: it stays one object."""
    sc = _scene([SceneBox(0.0, 0.0, np.radians(30.0), (0.14, 0.016, 0.016))])
    out, m = IMPLS[impl](sc.depth_m, sc.K, sc.plane, _one_region(sc, [0]), 1)
    assert m == 1


@pytest.mark.parametrize("impl", IMPLS)
def test_objects_with_the_table_seen_between_stay_apart(impl):
    sc = _scene(SIDE_BY_SIDE)
    out, m = IMPLS[impl](sc.depth_m, sc.K, sc.plane, _one_region(sc, [0, 1]), 1)
    assert m == 2
    assert sorted(i for i, _ in _purity(sc, out, m)) == [3, 4]


@pytest.mark.parametrize("impl", IMPLS)
def test_fragments_too_small_are_dropped(impl):
    objs = [SceneBox(0.0, 0.0, 0.0, (0.08, 0.06, 0.05)), SceneBox(0.1, 0.0, 0.0, (0.01,) * 3)]
    sc = _scene(objs)
    labels = _one_region(sc, [0, 1])
    small = int((sc.ids == 4).sum())
    assert 0 < small < 150
    out, m = IMPLS[impl](sc.depth_m, sc.K, sc.plane, labels, 1, min_points=150)
    assert m == 1
    assert not (out[sc.ids == 4] > 0).any()
    out0, m0 = IMPLS[impl](sc.depth_m, sc.K, sc.plane, labels, 1, min_points=0)
    assert m0 == 2


@pytest.mark.parametrize("impl", IMPLS)
def test_labels_numbered_by_first_pixel_and_unlabelled_stay_zero(impl):
    sc = _scene(ref.default_objects()[:3])
    labels = np.where(sc.ids >= 3, sc.ids - 2, 0).astype(np.int32)
    labels[sc.holes] = np.where(labels[sc.holes] > 0, 1, 0)
    out, m = IMPLS[impl](sc.depth_m, sc.K, sc.plane, labels, 3)
    assert m == 3
    assert not (out[labels == 0] > 0).any()
    assert not (out[sc.holes] > 0).any()  # no depth, no point, no label
    firsts = [np.flatnonzero(out.ravel() == k)[0] for k in range(1, m + 1)]
    assert firsts == sorted(firsts)


SCENES = {
    "near_far": NEAR_FAR,
    "cut": CUT,
    "side_by_side": SIDE_BY_SIDE,
    "corner": CORNER,
    "default": ref.default_objects(),
}


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"cell_m": 0.002},
        {"cell_m": 0.01, "min_points": 20},
        {"min_cell_points": 3, "min_points": 0},
        {"min_core_cells": 0},
        {"min_core_cells": 1, "cell_m": 0.004},
        {"merge_height_m": -1.0},
        {"merge_height_m": 0.2, "depth_margin_m": 0.0},
    ],
)
def test_equals_twin(scene, kw):
    sc = _scene(SCENES[scene], seed=3)
    # noisy depth, and regions that cut objects anyhow: every label of a random partition
    rng = np.random.default_rng(7)
    depth = sc.depth_m + rng.normal(0, 0.002, sc.depth_m.shape).astype(np.float32)
    block = rng.integers(1, 4, (sc.ids.shape[0] // 40 + 1, sc.ids.shape[1] // 40 + 1))
    block = np.repeat(np.repeat(block, 40, axis=0), 40, axis=1)[
        : sc.ids.shape[0], : sc.ids.shape[1]
    ]
    labels = np.where(sc.ids >= 3, block, 0).astype(np.int32)
    a = _core.separate_regions(depth, sc.K, sc.plane, labels, 3, **kw)
    b = rsep.separate_regions(depth, sc.K, sc.plane, labels, 3, **kw)
    assert a[1] == b[1]
    assert np.array_equal(a[0], b[0])


def test_empty_labels():
    sc = _scene(SIDE_BY_SIDE)
    for f in IMPLS.values():
        out, m = f(sc.depth_m, sc.K, sc.plane, np.zeros(sc.ids.shape, np.int32), 0)
        assert m == 0 and not out.any()


def _args(sc):
    return [sc.depth_m, sc.K, sc.plane, _one_region(sc, [0, 1]), 1]


@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize(
    "pos, value, exc",
    [
        (0, lambda a: a.astype(np.float64), TypeError),
        (1, lambda a: a.astype(np.float32), TypeError),
        (2, lambda a: a[:3].copy(), ValueError),
        (3, lambda a: a.astype(np.int64), TypeError),
        (3, lambda a: a[:-1].copy(), ValueError),
        (3, lambda a: a * 5, ValueError),  # a label above n
        (0, lambda a: np.asfortranarray(a), ValueError),
        (1, lambda a: a * 0, ValueError),  # not a pinhole K
        (2, lambda a: a * 2, ValueError),  # not a unit normal
    ],
)
def test_bad_input_raises(impl, pos, value, exc):
    args = _args(_scene(SIDE_BY_SIDE))
    args[pos] = value(args[pos])
    with pytest.raises(exc):
        IMPLS[impl](*args)


@pytest.mark.parametrize("impl", IMPLS)
@pytest.mark.parametrize(
    "kw",
    [
        {"cell_m": 0.0},
        {"cell_m": float("nan")},
        {"min_cell_points": 0},
        {"min_core_cells": -1},
        {"min_points": -1},
        {"merge_height_m": float("inf")},
        {"depth_margin_m": -0.01},
        {"cell_m": 1e-7},  # a grid too large
    ],
)
def test_bad_parameters_raise(impl, kw):
    with pytest.raises(ValueError):
        IMPLS[impl](*_args(_scene(SIDE_BY_SIDE)), **kw)


@pytest.mark.parametrize("impl", IMPLS)
def test_negative_n_raises(impl):
    args = _args(_scene(SIDE_BY_SIDE))
    args[4] = -1
    with pytest.raises(ValueError):
        IMPLS[impl](*args)
