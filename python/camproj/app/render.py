"""``camproj render``: the rig's views of a scene with a pattern projected."""

from __future__ import annotations

import json
import time
from pathlib import Path

import cv2
import numpy as np

from camproj.calib import patterns
from camproj.errors import InputError
from camproj.recorded.io import depth_to_png_mm, write_frame
from camproj.rig.protocols import Intrinsics
from camproj.scenes import default_scene_path
from camproj.sim.rig import SimRig
from camproj.sim.scene import load_scene


def write_png(path: Path, image: np.ndarray) -> None:
    img = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"could not write {path}")


def load_pattern(spec: str, intr: Intrinsics) -> np.ndarray:
    if spec == "checkerboard":
        return patterns.checkerboard(intr)[0]
    if spec == "white":
        return patterns.white(intr)
    if spec == "none":
        return patterns.black(intr)
    path = Path(spec)
    img = cv2.imread(str(path), cv2.IMREAD_COLOR) if path.is_file() else None
    if img is None:
        raise InputError(
            "--pattern", f"not checkerboard|white|none and not a readable image: {spec}"
        )
    img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if img.shape[:2] != (intr.height, intr.width):
        img = cv2.resize(img, (intr.width, intr.height), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(img)


def render_scene(
    scene_path: str | None,
    out: Path,
    pattern: str,
    renderer: str | None = None,
    record: str | None = None,
    sensors: str | None = None,
) -> dict:
    """Render the Kinect and wrist views of a scene with ``pattern`` projected.

    Writes ``rgb.png``, ``depth.png`` (16-bit mm, 0 = no reading), ``projector.png``,
    ``wrist_rgb.png`` and ``render.json`` into ``out``; returns the metadata written.
    ``record``: also write the Kinect frame as frame 0000 of a recorded-frame directory
    (``0000_rgb.png``, ``0000_depth.png``, ``intrinsics.json``; docs/recorded.md).
    ``sensors``: ``"realistic"`` or ``"ideal"`` (None: the scene's, by default
    realistic); recorded in ``render.json``.
    """
    scene = load_scene(scene_path or default_scene_path())
    t0 = time.perf_counter()
    with SimRig(scene, sensors=sensors) as rig:
        bitmap = load_pattern(pattern, rig.projector.intrinsics)
        t_build = time.perf_counter() - t0
        rig.projector.show(bitmap)
        t1 = time.perf_counter()
        frame = rig.kinect.capture()
        t2 = time.perf_counter()
        wrist = rig.wrist.capture()
        t3 = time.perf_counter()
        out.mkdir(parents=True, exist_ok=True)
        write_png(out / "rgb.png", frame.rgb)
        write_png(out / "depth.png", depth_to_png_mm(frame.depth_m))
        write_png(out / "projector.png", rig.projector.bitmap)
        write_png(out / "wrist_rgb.png", wrist)
        meta = {
            "scene": scene.name,
            "pattern": pattern,
            "renderer": rig.renderer_name,
            "sensors": rig.sensors,
            "kinect_intrinsics": frame.intrinsics.to_dict(),
            "wrist_intrinsics": rig.wrist.intrinsics.to_dict(),
            "projector_intrinsics": rig.projector.intrinsics.to_dict(),
            "timing_ms": {
                "build_and_settle": round(1000 * t_build, 1),
                "kinect_frame": round(1000 * (t2 - t1), 1),
                "wrist_frame": round(1000 * (t3 - t2), 1),
            },
        }
    (out / "render.json").write_text(json.dumps(meta, indent=2) + "\n")
    if record:
        write_frame(record, 0, frame)
    return meta
