"""``camproj detect`` on recordings: a PNG pair, a PCD cloud or a frame directory.

Every input is read and validated, and every frame detected, before anything is
written, so bad input (or a frame without a support plane) leaves ``out`` untouched.
Frames of a directory run in the order of their number; object numbers are kept from
frame to frame by :class:`camproj.feedback.tracking.NumberKeeper`, as ``select`` does.
Each frame writes ``detections.json`` (camera-frame fields only: without a rig there is
no table frame to report in) and the Fig. 3 pictures with ``overlay.png``; a directory
writes them under ``out/NNNN/``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Iterator

from camproj.feedback.tracking import NumberKeeper
from camproj.perception.detect import Detection
from camproj.perception.figures import detections_dict, write_figures
from camproj.perception.support import SupportParams, detect_depth_only
from camproj.recorded import io
from camproj.rig.protocols import RGBDFrame


def load_input(mode: str, args: argparse.Namespace) -> list[tuple[str, RGBDFrame]]:
    """The named frames of a recorded input (``pair``, ``pcd`` or ``frames``)."""
    if mode == "pair":
        return [(Path(args.rgb).stem, io.load_png_pair(args.rgb, args.depth, args.intrinsics))]
    if mode == "pcd":
        return [(Path(args.pcd).stem, io.load_pcd(args.pcd))]
    return [(f"{k:04d}", f) for k, f in io.load_frames(args.frames)]


def detect_frames(
    frames: list[tuple[str, RGBDFrame]], sp: SupportParams | None = None
) -> list[tuple[str, RGBDFrame, Detection]]:
    """Depth-only detection of each frame in order, numbers kept stable across them."""
    keeper = NumberKeeper()
    out = []
    for name, frame in frames:
        det, _ = detect_depth_only(frame, sp=sp)
        det.objects = keeper.assign(det.objects, frame.rgb, det.labels)
        out.append((name, frame, det))
    return out


def write_detection(out: Path, name: str, frame: RGBDFrame, det: Detection) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    dets = detections_dict(det, name)
    (out / "detections.json").write_text(json.dumps(dets, indent=1) + "\n")
    write_figures(det, frame.rgb, frame.intrinsics, out)
    return dets


def detect_recorded(
    mode: str, args: argparse.Namespace, out: Path, sp: SupportParams | None = None
) -> Iterator[tuple[str, Detection, dict]]:
    """Run ``detect`` on a recorded input; yields (name, detection, detections.json)."""
    results = detect_frames(load_input(mode, args), sp)
    for name, frame, det in results:
        folder = out / name if mode == "frames" else out
        yield name, det, write_detection(folder, name, frame, det)
