"""The ``camproj`` command.

Bad input (a malformed scene file, an unreadable pattern) prints one line naming the
field at fault and exits with status 2; nothing is written in that case.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from camproj.errors import InputError

EXIT_INPUT = 2


def _write_png(path: Path, image: np.ndarray) -> None:
    img = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"could not write {path}")


def _load_pattern(spec: str, intr: object) -> np.ndarray:
    from camproj.calib import patterns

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
    scene_path: str | None, out: Path, pattern: str, renderer: str | None = None
) -> dict:
    """Render the Kinect and wrist views of a scene with ``pattern`` projected.

    Writes ``rgb.png``, ``depth.png`` (16-bit mm, 0 = no reading), ``projector.png``,
    ``wrist_rgb.png`` and ``render.json`` into ``out``; returns the metadata written.
    """
    from camproj.scenes import default_scene_path
    from camproj.sim.depth_model import depth_to_png_mm
    from camproj.sim.rig import SimRig
    from camproj.sim.scene import load_scene

    scene = load_scene(scene_path or default_scene_path())
    t0 = time.perf_counter()
    with SimRig(scene) as rig:
        bitmap = _load_pattern(pattern, rig.projector.intrinsics)
        t_build = time.perf_counter() - t0
        rig.projector.show(bitmap)
        t1 = time.perf_counter()
        frame = rig.kinect.capture()
        t2 = time.perf_counter()
        wrist = rig.wrist.capture()
        t3 = time.perf_counter()
        out.mkdir(parents=True, exist_ok=True)
        _write_png(out / "rgb.png", frame.rgb)
        _write_png(out / "depth.png", depth_to_png_mm(frame.depth_m))
        _write_png(out / "projector.png", rig.projector.bitmap)
        _write_png(out / "wrist_rgb.png", wrist)
        meta = {
            "scene": scene.name,
            "pattern": pattern,
            "renderer": rig.renderer_name,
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
    return meta


def cmd_render(args: argparse.Namespace) -> int:
    meta = render_scene(args.scene, Path(args.out), args.pattern)
    print(f"rendered {meta['scene']} with {meta['renderer']} renderer into {args.out}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job on the built-in default scene (grows with the pipeline)."""
    out = Path(args.out)
    views = {}
    for pattern in ("none", "checkerboard", "white"):
        meta = render_scene(args.scene, out / pattern, pattern)
        views[pattern] = cv2.cvtColor(cv2.imread(str(out / pattern / "rgb.png")), cv2.COLOR_BGR2RGB)
        print(f"demo: {pattern:12s} kinect {meta['timing_ms']['kinect_frame']:7.1f} ms "
              f"({meta['renderer']})")  # fmt: skip
    montage = np.concatenate([views["none"], views["checkerboard"], views["white"]], axis=1)
    _write_png(out / "demo.png", montage)
    print(
        f"demo: wrote {out / 'demo.png'} (room light | checkerboard | white) and per-pattern views"
    )
    return 0


def cmd_scene(args: argparse.Namespace) -> int:
    from camproj.sim.generator import generate_scene
    from camproj.sim.scene import save_scene

    scene = generate_scene(args.seed, kind=args.kind, occlusion=args.occlusion)
    if args.out == "-":
        from camproj.sim.scene import scene_to_dict

        print(json.dumps(scene_to_dict(scene), indent=1))
    else:
        save_scene(scene, args.out)
        print(f"wrote {args.out}: {scene.name}, {len(scene.objects)} objects")
    return 0


def cmd_check_scene(args: argparse.Namespace) -> int:
    from camproj.sim.scene import load_scene

    scene = load_scene(args.scene)
    print(f"{args.scene}: ok ({scene.name}, {len(scene.objects)} objects)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="camproj",
        description="RGB-D camera-projector feedback and SIPVS grasping on a simulated rig.",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log what runs (renderer, timings)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "render", help="render a scene's Kinect and wrist views with a projected pattern"
    )
    r.add_argument("--scene", help="scene JSON file (default: the built-in default scene)")
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument(
        "--pattern", default="checkerboard",
        help="checkerboard | white | none | FILE.png (resized to the projector) [checkerboard]",
    )  # fmt: skip
    r.set_defaults(func=cmd_render)

    d = sub.add_parser("demo", help="run the main job on the built-in default scene")
    d.add_argument("--out", default="out/demo", help="output directory [out/demo]")
    d.add_argument("--scene", help="another scene file instead of the default")
    d.set_defaults(func=cmd_demo)

    s = sub.add_parser("scene", help="generate a valid scene file from an integer seed")
    s.add_argument("--seed", type=int, required=True, help="integer seed")
    s.add_argument("--kind", choices=["single", "multi"], default="multi", help="[multi]")
    occ = s.add_mutually_exclusive_group()
    occ.add_argument("--occlusion", dest="occlusion", action="store_true", default=None,
                     help="multi: at least one pair of objects hides one another")  # fmt: skip
    occ.add_argument("--no-occlusion", dest="occlusion", action="store_false",
                     help="multi: objects kept apart")  # fmt: skip
    s.add_argument("--out", default="-", help="output file, - for standard output [-]")
    s.set_defaults(func=cmd_scene)

    c = sub.add_parser("check-scene", help="validate a scene file (exit 2 with the field at fault)")
    c.add_argument("scene", help="scene JSON file")
    c.set_defaults(func=cmd_check_scene)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(name)s: %(message)s"
    )
    try:
        return int(args.func(args) or 0)
    except InputError as e:
        print(f"camproj {args.command}: error: {e}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())
