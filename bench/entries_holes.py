"""Bench entry of the holes family (cpp/include/camproj/holes.hpp): hole filling of the
depth-only path on a simulated Kinect frame with a recorded frame's defects (the default
scene, blanked projector, whole-millimetre depth, ``camproj.sim.defects.RealDefects``,
flying pixels removed: the input the path gives it).

The peer a user would pick is OpenCV's ``cv2.inpaint`` over the hole mask (radius 3 px),
Telea's fast marching (``opencv``) and Navier-Stokes (``opencv-ns``). It is not the same
rule: it fills every hole, the border ones and those beside depth jumps included, by
diffusing the depths around it, where ours fills only holes whose rim fits one plane and
leaves the rest unknown; it is what one would call to fill holes in a depth map.
"""

from __future__ import annotations

import numpy as np
from harness import Case, cv2, entry

from camproj import _core


def kinect_frame_with_holes() -> tuple[np.ndarray, object]:
    """(depth the hole filler gets, the recorded frame with defects) of the default scene."""
    from camproj.perception.live import capture_blanked
    from camproj.recorded.io import as_recorded
    from camproj.scenes import default_scene_path
    from camproj.sim.defects import RealDefects
    from camproj.sim.rig import SimRig
    from camproj.sim.scene import load_scene

    with SimRig(load_scene(default_scene_path())) as rig:
        frame = as_recorded(capture_blanked(rig))
    bad = RealDefects().apply(frame, np.random.default_rng([0, 7]))
    z = _core.remove_flying_pixels(np.ascontiguousarray(bad.depth_m, dtype=np.float32))
    return z, bad


@entry("fill_surface_holes_640x480")
def _fill_surface_holes() -> Case:
    """fill_surface_holes on the default scene's Kinect frame with RealDefects."""
    from camproj.reference import holes as ref

    z, _ = kinect_frame_with_holes()
    a, b = _core.fill_surface_holes(z), ref.fill_surface_holes(z)
    hole = z <= 0
    assert np.array_equal(a[hole] > 0, b[hole] > 0), "twin fills other holes than C++"
    assert np.allclose(a, b, rtol=0, atol=1e-6, equal_nan=True), "twin disagrees with C++"
    note = (
        f"{int(np.count_nonzero(hole & (a > 0)))} of {int(np.count_nonzero(hole))} hole px "
        "filled (holes inside one surface)"
    )
    peers = {}
    peer = None
    if cv2 is not None:
        mask = hole.astype(np.uint8)
        peer = lambda: cv2.inpaint(z, mask, 3, cv2.INPAINT_TELEA)  # noqa: E731
        peers["opencv-ns"] = lambda: cv2.inpaint(z, mask, 3, cv2.INPAINT_NS)
        note += "; cv2.inpaint fills every hole px (another rule)"
    return Case(
        cpp=lambda: _core.fill_surface_holes(z),
        reference=lambda: ref.fill_surface_holes(z),
        peer=peer,
        peers=peers,
        note=note,
        input_bytes=z.nbytes,
    )
