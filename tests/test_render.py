"""The renderer reproduces the pinhole model exactly (seed Sec. 2.1, p = K m)."""

import numpy as np
import pybullet as pb
import pytest

from camproj.frames import inv_T, look_at, transform_points
from camproj.rig.protocols import Intrinsics
from camproj.sim.render import Renderer


@pytest.fixture(params=["tiny", "auto"])
def client_and_renderer(request):
    c = pb.connect(pb.DIRECT)
    r = Renderer(c, request.param)
    yield c, r
    r.close()
    pb.disconnect(c)


def _sphere(c, pos, radius):
    vis = pb.createVisualShape(
        pb.GEOM_SPHERE, radius=radius, rgbaColor=[1, 0, 0, 1], physicsClientId=c
    )
    return pb.createMultiBody(0, -1, vis, basePosition=pos, physicsClientId=c)


def test_point_lands_on_its_opencv_pixel(client_and_renderer):
    c, renderer = client_and_renderer
    # off-centre principal point and non-square pixels exercise every term of K
    intr = Intrinsics(320, 240, fx=300.0, fy=310.0, cx=150.3, cy=130.7)
    T_w_cam = look_at([0.1, -1.0, 0.6], [0.0, 0.0, 0.0])
    centres = np.array([[0.0, 0.0, 0.0], [0.25, 0.1, 0.05], [-0.2, -0.15, 0.1]])
    uids = [_sphere(c, p.tolist(), 0.02) for p in centres]
    view = renderer.render(T_w_cam, intr)
    p_cam = transform_points(inv_T(T_w_cam), centres)
    for uid, pc in zip(uids, p_cam):
        mask = view.segmentation == uid
        assert mask.sum() > 20
        v, u = np.nonzero(mask)
        expected_u = intr.fx * pc[0] / pc[2] + intr.cx
        expected_v = intr.fy * pc[1] / pc[2] + intr.cy
        assert abs(u.mean() - expected_u) < 0.35
        assert abs(v.mean() - expected_v) < 0.35
        # metric z-depth: the sphere's front is about one radius nearer than its centre
        z_front = view.depth_m[mask].min()
        assert abs(z_front - (np.linalg.norm(pc) - 0.02) * pc[2] / np.linalg.norm(pc)) < 0.003
    assert np.all(view.depth_m[view.segmentation < 0] == 0)
