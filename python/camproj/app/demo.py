"""``camproj demo`` / ``make demo``: the whole system on the default scene."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from camproj.app.detect import save_detection
from camproj.app.grasp import GraspOptions, run_grasp
from camproj.app.render import render_scene, write_png
from camproj.app.setup import rig_setup
from camproj.eval.calibration import hand_eye_errors
from camproj.perception.live import detect_live
from camproj.scenes import default_scene_path
from camproj.sim.rig import SimRig
from camproj.sim.scene import load_scene


def run_demo(out: Path, scene_path: str | None, select: int, sensors: str | None = None) -> int:
    """The main job on the built-in default scene: the rig rendered with patterns,
    calibration (system and hand-eye), detection, numbers projected, object 4 (or
    ``--select``) chosen, grasped by SIPVS and handed over, with all the pictures; the
    rig in sensor mode ``sensors`` (None: the scene's, by default realistic)."""
    views = {}
    for pattern in ("none", "checkerboard", "white"):
        meta = render_scene(scene_path, out / pattern, pattern, sensors=sensors)
        views[pattern] = cv2.cvtColor(cv2.imread(str(out / pattern / "rgb.png")), cv2.COLOR_BGR2RGB)
        print(f"demo: rendered with {pattern:12s} ({meta['renderer']} renderer, "
              f"{meta['sensors']} sensors)")  # fmt: skip
    montage = np.concatenate([views["none"], views["checkerboard"], views["white"]], axis=1)
    write_png(out / "demo.png", montage)
    scene = load_scene(scene_path or default_scene_path())
    setup = rig_setup(scene, sensors=sensors)  # the rig's cache: calibrated once, empty table
    cal, he = setup.calibration, setup.hand_eye
    cal.save(out / "calibration.json")
    print(f"demo: rig set-up from {setup.folder} (reprojection {cal.rms_kinect_px:.2f} px Kinect, "
          f"{cal.rms_projector_px:.2f} px projector)")  # fmt: skip
    with SimRig(scene, sensors=sensors) as rig:
        frame, det = detect_live(rig, cal)
        save_detection(out / "detect", scene.name, rig.truth, frame, det, sensors=rig.sensors)
        err = hand_eye_errors(he, rig.truth)  # against the simulator's mount
    print(f"demo: detected {len(det.objects)} objects in {det.timing_ms['total']:.1f} ms "
          f"-> {out / 'detect'}")  # fmt: skip
    print(f"demo: hand-eye calibrated from {he.views} views ({err['translation_mm']:.1f} mm, "
          f"{err['rotation_deg']:.2f} deg from the true mount)")  # fmt: skip
    res = run_grasp(scene, cal, he, out / "grasp", select, GraspOptions("sipvs"), sensors=sensors)
    print(f"demo: numbers projected, object {select} selected -> {out / 'grasp' / 'select'}")
    if res is None:
        return 1
    if res["refusal"]:
        print(f"demo: refused: {res['refusal']}")
        return 1
    print(f"demo: SIPVS {res['steps']} steps, final {res['final_image_error_px']} px, "
          f"{1e3 * (res['final_translation_error_m'] or 0):.1f} mm, "
          f"{res['final_rotation_error_deg']} deg; grasped {res['grasped']}, delivered "
          f"{res['delivered']}, failure {res['failure']} -> {out / 'grasp'}")  # fmt: skip
    if not res["success"]:
        print("demo: the servo's final errors are above the grasping goals "
              f"({res['goals']}): success is false in grasp.json")  # fmt: skip
    # make demo fails when the object is not grasped and handed over
    return 0 if res["failure"] is None and res["grasped"] and res["delivered"] else 1
