"""Pattern design (seed Sec. 3.4): the arrow's geometry, digits, conflicts resolved."""

import io

import numpy as np
import pytest

from camproj.feedback.choice import PENDING, FixedChoice, TerminalChoice
from camproj.feedback.design import (
    DesignLimits,
    TableCoords,
    arrow_segments,
    design,
    number_segments,
    pattern_hull,
)
from camproj.feedback.tracking import NumberKeeper
from camproj.geometry import convex_polygons_overlap
from camproj.perception.detect import DetectedObject

# a table frame that is the camera frame itself, for simple numbers: the "camera" sits
# at (0, -0.7, 0.5) above the table; w of each object points at it in the plane
CAM = np.array([0.0, -0.7, 0.5])
PLANE = TableCoords(np.eye(4))
LIMITS = DesignLimits(np.array([[-0.45, -0.45], [0.45, -0.45], [0.45, 0.45], [-0.45, 0.45]]))


def obj(number, x, y, ext=(0.10, 0.05, 0.05), yaw_deg=0.0):
    p = np.array([x, y, 0.0])
    to_cam = CAM[:2] - p[:2]
    w = np.array([*to_cam / np.linalg.norm(to_cam), 0.0])
    wp = np.cross([0, 0, 1.0], w)
    a = np.radians(yaw_deg)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.array(ext[:2]) / 2 @ R.T
    fp = np.column_stack([corners + p[:2], np.zeros(4)])
    axes = np.eye(3)
    return DetectedObject(
        number=number, p_pi_w=p, w_w=w, w_prime_w=wp, axes_w=axes, mean_w=p + [0, 0, 0.02],
        extent_m=np.array(ext), eigenvalues_m2=np.ones(3), pixels=1000, bbox_px=(0, 0, 1, 1),
        label=number, footprint_w=fp,
    )  # fmt: skip


def test_arrow_geometry_follows_the_seed():
    L, d = 0.10, 0.05
    segs = arrow_segments(L, d)
    a, b = segs[0]
    assert np.allclose(a, [d, 0]) and np.allclose(b, [d + L, 0])
    for head in segs[1:]:
        v = head[1] - head[0]
        assert np.isclose(np.linalg.norm(v), L / 2)
        assert np.isclose(np.degrees(np.arccos(v[0] / np.linalg.norm(v))), 30.0)
    assert np.isclose(segs[1][1][1], -segs[2][1][1])  # symmetric about the shaft


@pytest.mark.parametrize("n, count", [(1, 2), (8, 7), (10, 8), (23, 10)])
def test_digits_have_their_segments(n, count):
    assert len(number_segments(n, 0.04, 0.1)) == count


def test_number_reads_upright_from_the_camera_side():
    # digit "7": its top bar (segment a) lies nearer the object (smaller a) than its foot
    segs = number_segments(7, 0.04, 0.1)
    top = segs[0]
    assert np.allclose(top[:, 0], 0.1 - 0.02)
    assert segs[:, :, 0].max() == pytest.approx(0.1 + 0.02)


def test_single_object_gets_an_arrow_that_points_at_it_and_clears_it():
    (p,) = design([obj(1, 0.0, 0.0)], PLANE, LIMITS)
    assert p.kind == "arrow" and p.shown and p.adjustment is None
    tip = p.segments_w[0][0]
    fp = PLANE.to_2d(obj(1, 0, 0).footprint_w)
    assert not convex_polygons_overlap(pattern_hull(p, PLANE), fp, tol_m=0.0)
    assert np.dot(tip[:2], CAM[:2]) > 0  # in front of the object, on the camera side


def test_crowded_numbers_never_overlap_nor_cover_objects():
    rng = np.random.default_rng(0)
    for _ in range(20):
        objs = []
        while len(objs) < 5:
            x, y = rng.uniform(-0.25, 0.25), rng.uniform(-0.15, 0.15)
            if all(np.hypot(x - o.p_pi_w[0], y - o.p_pi_w[1]) > 0.11 for o in objs):
                objs.append(obj(len(objs) + 1, x, y, yaw_deg=rng.uniform(0, 180)))
        pats = design(objs, PLANE, LIMITS)
        hulls = [pattern_hull(p, PLANE) for p in pats if p.shown]
        feet = [PLANE.to_2d(o.footprint_w) for o in objs]
        for i, h in enumerate(hulls):
            for g in hulls[i + 1 :]:
                assert not convex_polygons_overlap(h, g, tol_m=0.0)
            for f in feet:
                assert not convex_polygons_overlap(h, f, tol_m=0.0)
        for p in pats:
            assert p.shown or p.adjustment.startswith("not shown")


def test_a_blocked_pattern_is_moved_and_says_why():
    # object 2 sits right where object 1's number would go
    pats = design([obj(1, 0.0, 0.05), obj(2, 0.0, -0.05)], PLANE, LIMITS)
    first = pats[0]
    assert first.shown and first.adjustment is not None and "clear" in first.adjustment


def test_pattern_with_no_room_is_not_shown():
    # the allowed table is hardly larger than object 1 itself
    tiny = DesignLimits(np.array([[-0.06, -0.035], [0.06, -0.035], [0.06, 0.035], [-0.06, 0.035]]))
    pats = design([obj(1, 0.0, 0.0), obj(2, 0.2, 0.0)], PLANE, tiny)
    assert not pats[0].shown and "not shown" in pats[0].adjustment


def test_terminal_choice_asks_again_then_accepts():
    out = io.StringIO()
    src = TerminalChoice(io.StringIO("x\n7\n2\n"), out, wait=lambda s, t: True)
    assert src.poll([1, 2], 0.1) == PENDING
    assert src.poll([1, 2], 0.1) == PENDING
    assert src.poll([1, 2], 0.1) == 2
    text = out.getvalue()
    assert "'x' is not a number" in text and "7 is not shown" in text


def test_terminal_choice_quits_on_q_or_end_of_input():
    assert (
        TerminalChoice(io.StringIO("q\n"), io.StringIO(), wait=lambda s, t: True).poll([1], 0)
        is None
    )
    assert (
        TerminalChoice(io.StringIO(""), io.StringIO(), wait=lambda s, t: True).poll([1], 0) is None
    )
    assert (
        TerminalChoice(io.StringIO(""), io.StringIO(), wait=lambda s, t: False).poll([1], 0)
        == PENDING
    )


def test_fixed_choice_must_be_shown():
    from camproj.errors import InputError

    assert FixedChoice(2).poll([1, 2], 0) == 2
    with pytest.raises(InputError, match="not shown"):
        FixedChoice(3).poll([1, 2], 0)


def test_numbers_follow_the_scene():
    rgb = np.zeros((10, 10, 3), np.uint8)
    labels = np.zeros((10, 10), np.int32)
    keeper = NumberKeeper()
    a, b = obj(1, -0.1, 0.0), obj(2, 0.1, 0.0, ext=(0.05, 0.05, 0.1))
    keeper.assign([a, b], rgb, labels)
    # the first object moved (and is now to the right), the second stayed: numbers kept
    moved = obj(2, 0.2, 0.05)  # the detector numbers it 2 (left to right)
    stayed = obj(1, 0.1, 0.001, ext=(0.05, 0.05, 0.1))
    out = keeper.assign([stayed, moved], rgb, labels)
    assert {o.number: tuple(np.round(o.p_pi_w[:2], 3)) for o in out} == {
        2: (0.1, 0.001),
        1: (0.2, 0.05),
    }
    # a new object gets the lowest free number; removing one frees its number
    out = keeper.assign(
        [obj(1, 0.1, 0.0, ext=(0.05, 0.05, 0.1)), obj(2, -0.2, -0.1, ext=(0.2, 0.02, 0.02))],
        rgb,
        labels,
    )
    assert sorted(o.number for o in out) == [1, 2]
    assert [o.number for o in out if abs(o.p_pi_w[0] - 0.1) < 1e-6] == [2]
