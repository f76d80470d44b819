"""The footprint rectangle of perception/footprint.py: exact on boxes, the axis of
symmetry on rounded footprints where the minimum-area rectangle tilts."""

import cv2
import numpy as np
import pytest

from camproj.perception.footprint import footprint_rectangle


def _rot(deg):
    t = np.radians(deg)
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


def _mod90(deg):
    return (deg + 45.0) % 90.0 - 45.0


@pytest.mark.parametrize("deg", [0.0, 15.0, 33.0, 60.0, 89.0])
def test_box_is_exact(deg):
    box = np.array([[-0.05, -0.02], [0.05, -0.02], [0.05, 0.02], [-0.05, 0.02]])
    uv = box @ _rot(deg).T + [0.1, 0.2]
    (cu, cv), (a, b), angle = footprint_rectangle(uv)
    assert np.allclose([cu, cv], [0.1, 0.2], atol=1e-9)
    assert sorted([a, b]) == pytest.approx([0.04, 0.10], abs=1e-6)
    assert abs(_mod90(angle - deg)) < 0.3


@pytest.mark.parametrize("deg", [10.0, 40.0, 75.0])
def test_teardrop_gets_its_axis(deg):
    """A mug seen from above: a 4 cm disc with a handle tip 6.5 cm from its centre."""
    t = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    disc = 0.04 * np.column_stack([np.cos(t), np.sin(t)])
    uv = np.vstack([disc, [[0.065, 0.0]]]) @ _rot(deg).T
    hull = cv2.convexHull(uv.astype(np.float32)).reshape(-1, 2)
    _, _, angle = footprint_rectangle(hull)
    assert abs(_mod90(angle - deg)) < 2.0
    # the minimum-area rectangle lies flush with a tangent instead
    _, _, cv_angle = cv2.minAreaRect(hull)
    assert abs(_mod90(cv_angle - deg)) > 10.0


def _normals_of(azimuths_deg, up_component=0.0):
    t = np.radians(np.asarray(azimuths_deg, float))
    h = np.sqrt(1.0 - up_component**2)
    return np.column_stack([h * np.cos(t), h * np.sin(t), np.full(len(t), up_component)])


def test_side_direction_reads_a_box_from_its_seen_faces_and_refuses_a_cylinder():
    """Two faces of a box turned 25° (normals at 25° and 115°, noise 8°) give 25° with
    either face alone; a cylinder's side normals over every azimuth give None, as do too few
    side pixels or tops only (|n·N| above the bound)."""
    from camproj.perception.footprint import side_direction

    rng = np.random.default_rng(3)
    up, e1, e2 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    faces = np.r_[np.full(300, 25.0), np.full(100, 115.0)] + rng.normal(0, 8, 400)
    got = side_direction(_normals_of(faces), up, e1, e2, 0.5, 60, 0.5)
    assert abs(_mod90(got - 25.0)) < 2.0
    one = side_direction(_normals_of(115.0 + rng.normal(0, 8, 200)), up, e1, e2, 0.5, 60, 0.5)
    assert abs(_mod90(one - 25.0)) < 2.0
    cyl = rng.uniform(0, 360, 400)
    assert side_direction(_normals_of(cyl), up, e1, e2, 0.5, 60, 0.5) is None
    assert side_direction(_normals_of(faces[:50]), up, e1, e2, 0.5, 60, 0.5) is None
    tops = _normals_of(faces, up_component=0.9)
    assert side_direction(tops, up, e1, e2, 0.5, 60, 0.5) is None
    # zero rows (pixels without a normal) are not side pixels
    padded = np.r_[_normals_of(faces[:50]), np.zeros((500, 3))]
    assert side_direction(padded, up, e1, e2, 0.5, 60, 0.5) is None


def test_surface_normals_of_a_tilted_plane_and_region_borders():
    """A plane z = 1 + 0.5 x seen by a pinhole camera: every normal ∥ (−0.5, 0, 1) inside the
    region, zero on its border (a neighbour in another region) and where depth is missing."""
    from camproj.perception.detect import _points_map
    from camproj.perception.footprint import surface_normals

    K = np.array([[500.0, 0, 40], [0, 500.0, 30], [0, 0, 1]])
    H, W = 60, 80
    u = (np.arange(W) - 40) / 500.0
    x_over_z = np.broadcast_to(u, (H, W))
    depth = 1.0 / (1.0 - 0.5 * x_over_z)  # z = 1 + 0.5 x with x = z u
    labels = np.zeros((H, W), np.int32)
    labels[10:50, 10:70] = 1
    n = surface_normals(_points_map(depth, K), labels, 3)
    inner = n[20:40, 20:60].reshape(-1, 3)
    want = np.array([-0.5, 0.0, 1.0]) / np.linalg.norm([-0.5, 0.0, 1.0])
    assert np.allclose(np.abs(inner @ want), 1.0, atol=1e-6)
    assert not n[10:12, 30].any() and not n[0:5].any()
