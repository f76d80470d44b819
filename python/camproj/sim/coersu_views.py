"""Rendered COERSU views for the off-line tuner and the recognition study (seed 002,
Secs. 3.1-3.2): each view is a seeded scene of COERSU objects on the table under a
seeded lighting, seen by the COERSU rig's colour camera.

The tuner's ground-truth edge images come from here (the simulator's segmentation: the
seed's hand-labelled images of Fig. 5). Writing them to a folder keeps the tuner itself
(:mod:`camproj.coersu.tune`) free of the simulator::

    python -m camproj.sim.coersu_views --out DIR --seeds 0-9

writes ``DIR/view_<seed>_rgb.png``, ``DIR/view_<seed>_edges.png`` (0 / 255) and
``DIR/views.json`` (per view: its seed, objects and lighting).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

from camproj.sim import coersu_objects as co
from camproj.sim.world import SimWorld


def scene_objects(seed: int, n_min: int = 3, n_max: int = 5) -> list:
    """The seeded placements of one tuning view: 3-5 distinct objects of the twelve."""
    rng = np.random.default_rng([seed, 3])
    k = int(rng.integers(n_min, n_max + 1))
    names = [co.COERSU_OBJECTS[i] for i in rng.permutation(len(co.COERSU_OBJECTS))[:k]]
    return co.random_placements(names, seed)


def render_view(seed: int, world: SimWorld | None = None) -> dict:
    """One tuning view: dict rgb (H, W, 3) uint8, edges (H, W) uint8 (truth), names,
    placements, lighting seed."""
    placements = scene_objects(seed)
    own = world is None
    w = co.make_coersu_world(placements, seed=seed) if own else world
    try:
        cam = w.rig.kinect
        rgb, seg = co.render_colour(w, cam.T_table_view, cam.intrinsics, co.lighting(seed))
        edges = co.truth_edge_image(seg, w.object_uids)
    finally:
        if own:
            w.close()
    return {"seed": seed, "rgb": rgb, "edges": edges, "placements": placements}


def write_views(out: Path, seeds: list) -> list:
    """Render and write the views of ``seeds``; returns their index rows."""
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for s in seeds:
        v = render_view(s)
        rgb_name, edge_name = f"view_{s}_rgb.png", f"view_{s}_edges.png"
        cv2.imwrite(str(out / rgb_name), cv2.cvtColor(v["rgb"], cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(out / edge_name), (v["edges"] > 0).astype(np.uint8) * 255)
        rows.append(
            {
                "seed": s,
                "rgb": rgb_name,
                "edges": edge_name,
                "objects": [
                    {"name": n, "xy": [round(x, 4) for x in xy], "yaw_deg": round(yaw, 2)}
                    for n, xy, yaw in v["placements"]
                ],
            }
        )
    (out / "views.json").write_text(json.dumps({"views": rows}, indent=1) + "\n")
    return rows


def parse_seeds(text: str) -> list:
    """``"0-9"`` or ``"1,4,7"`` or a mix (``"0-4,10"``) -> the seeds."""
    seeds: list = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            seeds.extend(range(int(a), int(b) + 1))
        elif part:
            seeds.append(int(part))
    return seeds


def main(argv: list | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seeds", default="0-9", help="view seeds, e.g. 0-9 or 100-109")
    args = parser.parse_args(argv)
    rows = write_views(args.out, parse_seeds(args.seeds))
    print(f"{len(rows)} views in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
