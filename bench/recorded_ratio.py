"""Recorded frames against simulated ones, one run (issue #18, goal: recorded <= 1.5x).

    python bench/recorded_ratio.py [--repeat N] [--json FILE]

The default scene's blanked Kinect frame (projector dark), as the simulator gives it:
``simulated`` is ``detect()`` of it with the rig's calibration (8 board views), the
calibrated path. The same frame as a recording holds it (whole-millimetre depth,
``camproj.recorded.io.as_recorded``) through ``camproj.sim.defects.RealDefects`` (seeded
[0, 7]): ``recorded`` is ``detect_depth_only()`` of it, the path a recorded frame takes
(flying pixels, hole filling, support plane from depth, then ``detect()``). One thread;
both are timed in turn, round by round (``harness.time_interleaved_ms``), so the load of a
shared machine falls on both; medians. The recorded path's stages are the medians of its
``timing_ms`` over the rounds (``detections.json`` carries the same). ``recorded, numpy
holes`` is the same path with the hole filling of before issue #18's kernel (its numpy
twin, ``camproj.reference.holes``, put in place of the C++ kernel for that call only):
the before of the change, in the same rounds.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from entries_holes import kinect_frame_with_holes  # noqa: E402
from harness import time_interleaved_ms  # noqa: E402  (sets one thread before numpy)

STAGES = ("flying_pixels", "hole_filling", "support_plane", "total", "total_with_support")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="timed rounds")
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")
    from camproj.app.setup import calibrate_sim
    from camproj.perception.detect import detect
    from camproj.perception.live import capture_blanked
    from camproj.perception.support import detect_depth_only
    from camproj.scenes import default_scene_path
    from camproj.sim.rig import SimRig
    from camproj.sim.scene import load_scene, parse_scene

    with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
        cal = calibrate_sim(rig, views=8)
    with SimRig(load_scene(default_scene_path())) as rig:
        frame = capture_blanked(rig)
    _, recorded = kinect_frame_with_holes()
    stages: dict[str, list] = {k: [] for k in STAGES}

    def run_recorded() -> None:
        det, _ = detect_depth_only(recorded)
        for k in STAGES:
            stages[k].append(det.timing_ms[k])

    def run_recorded_numpy_holes() -> None:
        from camproj.perception import support
        from camproj.reference.holes import fill_surface_holes as twin

        kernel = support.fill_surface_holes
        support.fill_surface_holes = lambda z, sp=None: kernel(z, sp, kernel=twin)
        try:
            detect_depth_only(recorded)
        finally:
            support.fill_surface_holes = kernel

    fns = {"simulated": lambda: detect(frame, cal), "recorded": run_recorded}
    fns["recorded, numpy holes"] = run_recorded_numpy_holes
    ms = time_interleaved_ms(fns, args.repeat)
    n_sim = len(detect(frame, cal).objects)
    n_rec = len(detect_depth_only(recorded)[0].objects)
    med = {k: round(statistics.median(v[2:]), 3) for k, v in stages.items()}  # after warm-up
    ratio = ms["recorded"] / ms["simulated"]
    print(
        f"simulated frame, calibrated detect(): {ms['simulated']:.2f} ms ({n_sim} objects)\n"
        f"recorded frame (mm, RealDefects), detect_depth_only(): {ms['recorded']:.2f} ms "
        f"({n_rec} objects)\n"
        f"ratio recorded / simulated: {ratio:.2f} (goal <= 1.5); with the numpy hole filling "
        f"of before: {ms['recorded, numpy holes']:.2f} ms, "
        f"{ms['recorded, numpy holes'] / ms['simulated']:.2f}\n"
        "recorded stages, median ms: " + ", ".join(f"{k} {v}" for k, v in med.items())
    )
    if args.json:
        out = {
            "simulated_ms": round(ms["simulated"], 3),
            "recorded_ms": round(ms["recorded"], 3),
            "ratio": round(ratio, 3),
            "recorded_numpy_holes_ms": round(ms["recorded, numpy holes"], 3),
            "ratio_numpy_holes": round(ms["recorded, numpy holes"] / ms["simulated"], 3),
            "recorded_stages_ms": med,
            "repeat": args.repeat,
        }
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
