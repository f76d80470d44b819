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
import logging
from pathlib import Path
from typing import Iterator

from camproj.app.recording import Recording
from camproj.errors import InputError
from camproj.feedback.tracking import NumberKeeper
from camproj.perception.detect import Detection
from camproj.perception.figures import detections_dict, write_figures
from camproj.perception.support import SupportParams, detect_depth_only
from camproj.recorded import io
from camproj.rig.protocols import RGBDFrame

log = logging.getLogger("camproj.detect")


def load_input(mode: str, args: argparse.Namespace) -> list[tuple[str, RGBDFrame]]:
    """The named frames of a recorded input (``pair``, ``pcd`` or ``frames``)."""
    if mode == "pair":
        return [(Path(args.rgb).stem, io.load_png_pair(args.rgb, args.depth, args.intrinsics))]
    if mode == "pcd":
        return [(Path(args.pcd).stem, io.load_pcd(args.pcd))]
    if mode in ("bag", "realsense"):
        from camproj.recorded import realsense

        if args.count < 1:
            raise InputError("--count", f"must be >= 1, got {args.count}")
        frames = (realsense.read_bag(args.bag, args.count) if mode == "bag"
                  else realsense.capture_live(args.serial, args.count))  # fmt: skip
        return [(f"{k:04d}", f) for k, f in enumerate(frames)]
    return [(f"{k:04d}", f) for k, f in io.load_frames(args.frames)]


def detect_frames(
    frames: list[tuple[str, RGBDFrame]], sp: SupportParams | None = None,
    supports: list | None = None,
) -> list[tuple[str, RGBDFrame, Detection]]:  # fmt: skip
    """Depth-only detection of each frame in order, numbers kept stable across them
    (each frame's :class:`~camproj.perception.support.Support` appended to ``supports``
    when given)."""
    keeper = NumberKeeper()
    out = []
    for name, frame in frames:
        det, support = detect_depth_only(frame, sp=sp)
        log.info("%s: plane from %d inliers (rms %.1f mm), %d objects in %.1f ms", name,
                 support.inliers, 1e3 * support.rms_m, len(det.objects),
                 det.timing_ms.get("total", float("nan")))  # fmt: skip
        det.objects = keeper.assign(det.objects, frame.rgb, det.labels)
        out.append((name, frame, det))
        if supports is not None:
            supports.append(support)
    return out


def write_detection(out: Path, name: str, frame: RGBDFrame, det: Detection) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    dets = detections_dict(det, name)
    (out / "detections.json").write_text(json.dumps(dets, indent=1) + "\n")
    write_figures(det, frame.rgb, frame.intrinsics, out)
    return dets


def detect_recorded(
    mode: str, args: argparse.Namespace, out: Path, sp: SupportParams | None = None,
    rerun: str | None = None,
) -> Iterator[tuple[str, Detection, dict]]:  # fmt: skip
    """Run ``detect`` on a recorded input; yields (name, detection, detections.json).
    ``rerun``: also record every frame into that FILE.rrd (:mod:`camproj.app.recording`)."""
    from camproj.app.detect import record_detection

    supports: list = []
    results = detect_frames(load_input(mode, args), sp, supports)
    with Recording(rerun, "detect") as rec:
        for (name, frame, det), support in zip(results, supports):
            folder = out / name if mode == "frames" or len(results) > 1 else out
            record_detection(rec, frame, det, support.table.T_w_table)
            yield name, det, write_detection(folder, name, frame, det)
