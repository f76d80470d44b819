"""The p_π of an object seen in part behind a nearer one (perception/occlusion.py)."""

from __future__ import annotations

import numpy as np

from camproj.perception.detect import DetectedObject
from camproj.perception.occlusion import OcclusionParams, complete_occluded

F, C = 500.0, 100.0
K = np.array([[F, 0.0, C], [0.0, F, C], [0.0, 0.0, 1.0]])
PLANE = np.array([0.0, 0.0, -1.0, 1.0])  # the table 1 m below the camera: n·X + d = height


def _box(label, x0, x1, y0, y1, height):
    """A box's object as the detector gives it: its footprint on the table, its height."""
    foot = np.array([[x0, y0, 1.0], [x1, y0, 1.0], [x1, y1, 1.0], [x0, y1, 1.0]])
    c = foot.mean(axis=0)
    return DetectedObject(
        number=label, p_pi_w=c, w_w=np.array([-1.0, 0.0, 0.0]), w_prime_w=np.array([0, 1.0, 0]),
        axes_w=np.eye(3), mean_w=c - [0, 0, height / 2],
        extent_m=np.array([x1 - x0, y1 - y0, height]),
        eigenvalues_m2=np.ones(3), pixels=1000, bbox_px=(0, 0, 1, 1), label=label,
        footprint_w=foot, footprint_area_m2=(x1 - x0) * (y1 - y0), median_height_m=height,
    )  # fmt: skip


def _scene(far_depth_of_near=0.7):
    """A 30 cm box B (top 0.7 m from the camera, x 0–8.4 cm) hides the near part of a 3 cm
    box A whose true footprint is x 9–13 cm: A is seen from x 11.6 cm (image column 160, B's
    edge) to 13 cm, so its seen footprint's centre lies 1.3 cm off its own."""
    H = W = 200
    depth = np.full((H, W), 1.0)
    labels = np.zeros((H, W), np.int32)
    u = np.arange(W)[None, :].repeat(H, 0)
    v = np.arange(H)[:, None].repeat(W, 1)
    z_a = 0.97
    xa, ya = (u - C) / F * z_a, (v - C) / F * z_a
    a = (xa >= 0.09) & (xa <= 0.13) & (np.abs(ya) <= 0.03)
    depth[a], labels[a] = z_a, 1
    b = (u >= 100) & (u < 160) & (np.abs(v - C) <= 60)
    depth[b], labels[b] = far_depth_of_near, 2
    seen_x0 = (160 - C) / F * z_a
    objects = [_box(1, seen_x0, 0.13, -0.03, 0.03, 0.03), _box(2, 0.0, 0.084, -0.084, 0.084, 0.3)]
    return objects, labels, depth


def test_a_box_cut_by_a_nearer_one_is_centred_on_its_hidden_part_too():
    objects, labels, depth = _scene()
    before = objects[0].p_pi_w[0]
    complete_occluded(objects, labels, depth, K, PLANE, OcclusionParams())
    assert abs(before - 0.11) > 0.012  # the seen part's centre
    assert abs(objects[0].p_pi_w[0] - 0.11) < 0.005  # the seen part and what B hides of it
    assert abs(objects[0].p_pi_w[1]) < 1e-6 and abs(objects[0].p_pi_w[2] - 1.0) < 1e-9
    assert objects[1].p_pi_w[0] == 0.042  # the occluder itself does not move


def test_no_move_without_a_nearer_neighbour_or_with_a_small_shared_edge():
    objects, labels, depth = _scene(far_depth_of_near=0.97)  # B as far as A: beside it
    complete_occluded(objects, labels, depth, K, PLANE, OcclusionParams())
    assert objects[0].p_pi_w[0] == objects[0].footprint_w[:, 0].mean()
    objects, labels, depth = _scene()
    complete_occluded(objects, labels, depth, K, PLANE, OcclusionParams(edge_fraction=0.9))
    assert objects[0].p_pi_w[0] == objects[0].footprint_w[:, 0].mean()
