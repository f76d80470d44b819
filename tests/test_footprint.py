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
