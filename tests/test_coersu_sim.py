"""COERSU's objects in the simulator, their views and the tuner's truth edges."""

import numpy as np
import pytest

from camproj import _core
from camproj.sim import coersu_objects as co
from camproj.sim.coersu_views import parse_seeds, scene_objects


@pytest.fixture(scope="module")
def world_all():
    placements = co.random_placements(
        list(co.COERSU_OBJECTS), seed=3, x_m=(-0.45, 0.45), y_m=(-0.35, 0.3)
    )
    w = co.make_coersu_world(placements, seed=3)
    yield w, placements
    w.close()


def test_objects_and_flags():
    assert set(co.COERSU_OBJECTS) == set(co.OBJECTS)
    assert len(co.COERSU_PROTOTYPES) == 10
    assert {n for n, o in co.OBJECTS.items() if o.soft} == {"egg", "kiwi"}
    for o in co.OBJECTS.values():
        assert 0.004 <= o.height_m <= 0.1 and o.mass_kg > 0


def test_objects_settle_where_placed(world_all):
    w, placements = world_all
    truth = co.object_truth(w)
    assert len(truth) == 12
    for (name, xy, yaw), t in zip(placements, truth):
        p = t["position_table"]
        assert np.hypot(p[0] - xy[0], p[1] - xy[1]) < 0.01, name
        assert -0.005 < p[2] < 0.01, name
        if name not in ("kiwi", "capsicum", "plate", "egg", "lemon"):  # elongated ones
            d = (t["yaw_deg"] - yaw + 180) % 360 - 180
            assert abs(d) < 2.0, name


def test_view_sees_every_object_and_not_the_arm(world_all):
    w, _ = world_all
    cam = w.rig.kinect
    rgb, seg = co.render_colour(w, cam.T_table_view, cam.intrinsics, co.lighting(0))
    assert rgb.shape == (480, 640, 3) and rgb.dtype == np.uint8
    labels = co.object_label_image(seg, w.object_uids)
    sizes = np.bincount(labels.ravel(), minlength=13)
    assert np.all(sizes[1:] > 60)  # every object in view (the fork's tines are thin)
    uid = np.where(seg >= 0, seg & 0xFFFFFF, -1)
    assert not np.any(uid == w.arm_uid)  # parked out of view
    edges = co.truth_edge_image(seg, w.object_uids)
    np.testing.assert_array_equal(edges, _core.coersu_label_edges(labels))
    # the edges are the masks' boundaries: every object's outline, nothing inside
    inner = labels.copy()
    for dy, dx in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        inner = np.where(np.roll(labels, (dy, dx), axis=(0, 1)) == labels, inner, -1)
    assert not np.any(edges[1:-1, 1:-1][inner[1:-1, 1:-1] > 0])
    # the untuned default segmentation finds most objects (the cream egg on the beige
    # table is the hard one)
    seg_labels, n, _ = _core.coersu_segment(rgb)
    found = [i for i in range(1, 13) if np.any(seg_labels[labels == i] > 0)]
    assert n >= 10 and len(found) >= 10


def test_lighting_is_seeded():
    assert co.lighting(4) == co.lighting(4)
    assert co.lighting(4) != co.lighting(5)


def test_views_are_seeded():
    assert scene_objects(7) == scene_objects(7)
    assert 3 <= len(scene_objects(8)) <= 5
    assert parse_seeds("0-2,5") == [0, 1, 2, 5]


def test_unknown_object_raises(world_all):
    w, _ = world_all
    with pytest.raises(ValueError, match="name"):
        co.spawn_object(w, "teapot", (0, 0), 0)
