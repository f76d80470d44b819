"""Bench entries of the light family (cpp/include/camproj/light.hpp)."""

from __future__ import annotations

import numpy as np
from harness import Case, entry

from camproj import _core


@entry("composite_projector_640x480")
def _composite_projector() -> Case:
    """Projector light on a 640x480 camera frame: the synthetic table + box scene, an
    800x600 RGB bitmap, a 400x300 shadow map; outputs preallocated (the per-frame use)."""
    from camproj.reference import light as ref
    from camproj.reference import synthetic as syn

    sc = syn.make_scene(shadow_size=(400, 300))
    bitmap = syn.pattern_bitmap(sc.proj.width, sc.proj.height, rgb=True, seed=0)
    args = sc.args(bitmap)
    out = np.empty_like(sc.room)
    irr = np.empty(sc.room.shape, np.float32)
    return Case(
        cpp=lambda: _core.composite_projector(*args, out=out, irradiance_out=irr),
        reference=lambda: ref.composite_projector(*args, out=out, irradiance_out=irr),
        peer=None,  # OpenCV has no projector-light / shadow-map compositing
        note="no OpenCV equivalent (peer null)",
        input_bytes=sum(a.nbytes for a in args if isinstance(a, np.ndarray)) + bitmap.nbytes,
    )
