"""Clutter: a tall neighbour between the wrist camera and the arrow is seen as hiding it."""

from types import SimpleNamespace

import numpy as np

from camproj.frames import make_T
from camproj.servo.viewpoint import hidden


def _box(xy, size):
    return SimpleNamespace(p_pi_w=np.array([xy[0], xy[1], 0.0]), axes_w=np.eye(3),
                           extent_m=np.array(size, dtype=float))  # fmt: skip


def test_a_tall_box_between_an_oblique_camera_and_the_arrow_hides_it_not_from_above():
    """Table z = 0, normal +z; the arrow's vertices around (0, 0); a 15 cm box at x = 0.1.
    A camera 0.5 m up at x = 0.4 looking down at the arrow sees through the box; one
    straight above the arrow does not; a 2 cm box there hides nothing; the box moved
    aside hides nothing."""
    plane = np.array([0.0, 0.0, 1.0, 0.0])
    pts = np.array([[-0.04, 0.0, 0.0], [0.04, 0.0, 0.0], [0.02, 0.015, 0.0], [0.02, -0.015, 0.0]])
    box = _box((0.1, 0.0), (0.05, 0.12, 0.15))
    oblique = make_T(np.eye(3), [0.4, 0.0, 0.5])  # only the centre matters
    above = make_T(np.eye(3), [0.0, 0.0, 0.5])
    assert hidden(oblique, pts, [box], plane)
    assert not hidden(above, pts, [box], plane)
    assert not hidden(oblique, pts, [_box((0.1, 0.0), (0.05, 0.12, 0.02))], plane)
    assert not hidden(oblique, pts, [_box((0.1, 0.3), (0.05, 0.12, 0.15))], plane)
    assert not hidden(oblique, pts, [], plane)
