"""The baseline detectors of perception/baselines.py on a synthetic frame."""

import numpy as np
import pytest

from camproj.perception.baselines import detect_open3d, detect_trivial
from camproj.perception.detect import TablePlane
from camproj.rig.protocols import Intrinsics, RGBDFrame

INTR = Intrinsics(640, 480, 570.0, 570.0, 319.5, 239.5)
TABLE_Z_M = 0.8


def scene(boxes):
    """Camera straight above a table at 0.8 m; ``boxes``: (cx, cy, lx, ly, h) in the
    camera's x, y (metres), axis-aligned."""
    K = INTR.K
    v, u = np.mgrid[0:480, 0:640]
    rx, ry = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    z = np.full((480, 640), TABLE_Z_M)
    for cx, cy, lx, ly, h in boxes:
        top = TABLE_Z_M - h
        inside = (np.abs(rx * top - cx) <= lx / 2) & (np.abs(ry * top - cy) <= ly / 2)
        z = np.where(inside, np.minimum(z, top), z)
    rgb = np.full((480, 640, 3), 180, np.uint8)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # table z up = toward the camera
    T[:3, 3] = [0.0, 0.0, TABLE_Z_M]
    table = TablePlane(K, np.array([0.0, 0.0, -1.0, TABLE_Z_M]), T)
    return RGBDFrame(rgb, z.astype(np.float32), INTR), table


def test_trivial_centroid_and_facing_the_camera():
    frame, table = scene([(0.05, 0.02, 0.10, 0.05, 0.06), (-0.12, -0.05, 0.05, 0.05, 0.04)])
    det = detect_trivial(frame, table)
    assert len(det.objects) == 2
    right = max(det.objects, key=lambda o: o.p_pi_w[0])
    assert np.allclose(right.p_pi_w, [0.05, 0.02, TABLE_Z_M], atol=3e-3)
    # from its p_π straight to the camera's foot on the table (the camera is above (0, 0))
    to_cam = -np.array([*right.p_pi_w[:2], 0.0]) / np.linalg.norm(right.p_pi_w[:2])
    assert np.allclose(right.w_w, to_cam, atol=1e-6)
    assert [o.number for o in sorted(det.objects, key=lambda o: o.p_pi_w[0])] == [1, 2]


def test_trivial_drops_blobs_below_its_area():
    frame, table = scene([(0.0, 0.0, 0.008, 0.008, 0.03)])  # ~80 px
    assert detect_trivial(frame, table).objects == []


def test_open3d_pipeline_finds_the_box_and_a_side():
    pytest.importorskip("open3d", reason="the [baselines] extra (make install adds it)")
    frame, table = scene([(0.05, 0.02, 0.10, 0.05, 0.06)])
    det = detect_open3d(frame, table)
    assert len(det.objects) == 1
    o = det.objects[0]
    assert np.linalg.norm(o.p_pi_w - [0.05, 0.02, TABLE_Z_M]) < 0.01
    # w along a side normal of the box (the camera's x or y), signed toward the camera
    side = max(abs(o.w_w[0]), abs(o.w_w[1]))
    assert side > np.cos(np.radians(8))
    assert o.w_w @ -np.array([0.05, 0.02, 0.0]) > 0
