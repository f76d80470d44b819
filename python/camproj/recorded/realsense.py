"""Intel RealSense input through ``pyrealsense2`` (``camproj[realsense]``; docs/recorded.md).

A live camera (:func:`capture_live`) or a RealSense recording (:func:`read_bag`: ROS 1
``.bag`` or rosbag2 ``.db3``) gives :class:`~camproj.rig.protocols.RGBDFrame` s like the
other recorded inputs: depth aligned to colour by librealsense's ``rs.align`` (the
depth pixels reprojected into the colour camera), in metres from the stream's own
depth scale, with the colour stream's pinhole intrinsics. A stream whose colour has a
distortion model other than none / (inverse) Brown-Conrady with zero coefficients is
taken with its pinhole part only (the detection takes pinhole pixels).

:func:`write_recording` writes frames to a rosbag2 ``.db3`` with librealsense's own
recorder over a ``software_device`` (the recorder of pyrealsense2 2.59 writes only
``.db3``; it must wrap the device before the sensors are opened), so a simulated frame
can be read back through the same path as a camera's.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from camproj.errors import InputError
from camproj.rig.protocols import Intrinsics, RGBDFrame

WARMUP_FRAMES = 30  # a live camera's first frames, dropped while auto-exposure settles
WAIT_MS = 5000  # the longest wait for one frame set
COLOUR_FORMATS = ("rgb8", "bgr8", "rgba8", "bgra8")


def _rs(field: str) -> object:
    try:
        import pyrealsense2 as rs
    except ImportError as e:
        raise InputError(
            field, "needs Intel's pyrealsense2: pip install 'camproj[realsense]'"
        ) from e
    return rs


def _depth_scale(dev: object) -> float:
    """The depth unit in metres. librealsense keeps it as a float32: its value at float32
    precision (7 digits), so 0.001 reads 0.001 and not 0.0010000000474974513."""
    return float(f"{dev.first_depth_sensor().get_depth_scale():.7g}")


def _frame(rs: object, frames: object, align: object, scale_m: float, field: str) -> RGBDFrame:
    """One aligned RGBDFrame from a frame set."""
    fs = align.process(frames)
    depth, colour = fs.get_depth_frame(), fs.get_color_frame()
    if not depth or not colour:
        raise InputError(field, "a frame set without both a depth and a colour frame")
    prof = colour.profile.as_video_stream_profile()
    i = prof.get_intrinsics()
    intr = Intrinsics(int(i.width), int(i.height), float(i.fx), float(i.fy),
                      float(i.ppx), float(i.ppy))  # fmt: skip
    fmt = str(prof.format()).rsplit(".", 1)[-1]
    c = np.asanyarray(colour.get_data())
    if fmt not in COLOUR_FORMATS:
        raise InputError(field, f"colour format {fmt} (need one of {', '.join(COLOUR_FORMATS)})")
    c = c[..., :3]
    if fmt.startswith("bgr"):
        c = c[..., ::-1]
    raw = np.asanyarray(depth.get_data())
    per_m = round(1.0 / scale_m)
    if abs(1.0 / scale_m - per_m) < 1e-6 * per_m:  # 1 mm, 0.1 mm, ...: divide, as io does
        depth_m = raw.astype(np.float32) / np.float32(per_m)
    else:
        depth_m = raw.astype(np.float32) * np.float32(scale_m)
    return RGBDFrame(rgb=np.ascontiguousarray(c, dtype=np.uint8), depth_m=depth_m,
                     intrinsics=intr)  # fmt: skip


def read_bag(path: str | Path, count: int | None = None) -> list[RGBDFrame]:
    """The frames of a RealSense recording (``.bag`` or ``.db3``), in order, at most
    ``count`` (None: all), played back as fast as they can be read.

    A playback that ends before its pipeline delivers any frame set (seen once in six
    full test runs, a one-frame recording on a loaded machine) is played once more before
    the recording is called empty."""
    rs = _rs("--bag")
    src = Path(path)
    if not src.is_file():
        raise InputError("--bag", "no such file", str(src))
    for _ in range(2):
        out = _play_bag(rs, src, count)
        if out:
            return out
    raise InputError("--bag", "no frame set with both depth and colour", str(src))


def _play_bag(rs: object, src: Path, count: int | None) -> list[RGBDFrame]:
    """One playback of ``src``: its frame sets, in order (empty if none came through)."""
    pipe, cfg = rs.pipeline(), rs.config()
    try:
        cfg.enable_device_from_file(str(src), repeat_playback=False)
        profile = pipe.start(cfg)
    except RuntimeError as e:
        raise InputError("--bag", f"not a RealSense recording ({e})", str(src)) from e
    out: list[RGBDFrame] = []
    try:
        dev = profile.get_device()
        dev.as_playback().set_real_time(False)
        scale = _depth_scale(dev)
        align = rs.align(rs.stream.color)
        while count is None or len(out) < count:
            ok, frames = pipe.try_wait_for_frames(WAIT_MS)
            if not ok:
                break
            out.append(_frame(rs, frames, align, scale, "--bag"))
    except RuntimeError as e:
        raise InputError("--bag", f"cannot read the recording ({e})", str(src)) from e
    finally:
        pipe.stop()
    return out


def capture_live(serial: str | None = None, count: int = 1, width: int = 640,
                 height: int = 480, fps: int = 30) -> list[RGBDFrame]:  # fmt: skip
    """``count`` frames from a live RealSense (``serial``: which one; None: the first),
    after :data:`WARMUP_FRAMES` dropped while the exposure settles; depth z16 and colour
    rgb8 at ``width`` x ``height`` px."""
    rs = _rs("--realsense")
    devices = [d.get_info(rs.camera_info.serial_number) for d in rs.context().query_devices()]
    if not devices:
        raise InputError("--realsense", "no RealSense camera connected")
    if serial is not None and serial not in devices:
        raise InputError("--serial", f"no camera {serial!r} (connected: {', '.join(devices)})")
    pipe, cfg = rs.pipeline(), rs.config()
    if serial is not None:
        cfg.enable_device(serial)
    cfg.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
    cfg.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
    try:
        profile = pipe.start(cfg)
    except RuntimeError as e:
        raise InputError("--realsense", f"cannot start the camera ({e})") from e
    try:
        scale = _depth_scale(profile.get_device())
        align = rs.align(rs.stream.color)
        for _ in range(WARMUP_FRAMES):
            pipe.wait_for_frames(WAIT_MS)
        return [_frame(rs, pipe.wait_for_frames(WAIT_MS), align, scale, "--realsense")
                for _ in range(count)]  # fmt: skip
    finally:
        pipe.stop()


def write_recording(path: str | Path, frames: list[RGBDFrame], depth_scale_m: float = 0.001,
                    fps: int = 30) -> None:  # fmt: skip
    """Write ``frames`` (registered: one set of intrinsics for depth and colour, identity
    extrinsics) as a rosbag2 ``.db3`` RealSense recording, depth as z16 in units of
    ``depth_scale_m`` (0 = no reading) and colour as rgb8."""
    rs = _rs("--bag")
    dst = Path(path)
    if dst.suffix != ".db3":
        raise InputError("path", f"pyrealsense2 records rosbag2 .db3 files only, got {dst.name}")
    if not frames:
        raise InputError("frames", "nothing to record")
    intr = frames[0].intrinsics
    W, H = intr.width, intr.height
    dev = rs.software_device()
    sensors, profiles = [], []
    for uid, (name, kind, fmt, bpp) in enumerate(
        (
            ("Depth", rs.stream.depth, rs.format.z16, 2),
            ("Color", rs.stream.color, rs.format.rgb8, 3),
        )
    ):
        s = dev.add_sensor(name)
        i = rs.intrinsics()
        i.width, i.height, i.fx, i.fy, i.ppx, i.ppy = W, H, intr.fx, intr.fy, intr.cx, intr.cy
        i.model, i.coeffs = rs.distortion.none, [0.0] * 5
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid, vs.width, vs.height = kind, 0, uid, W, H
        vs.fps, vs.bpp, vs.fmt, vs.intrinsics = fps, bpp, fmt, i
        profiles.append(s.add_video_stream(vs))
        sensors.append(s)
    sensors[0].add_read_only_option(rs.option.depth_units, float(depth_scale_m))
    dev.create_matcher(rs.matchers.default)
    ext = rs.extrinsics()
    ext.rotation, ext.translation = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], [0.0, 0.0, 0.0]
    profiles[0].register_extrinsics_to(profiles[1], ext)
    dst.parent.mkdir(parents=True, exist_ok=True)
    recorder = rs.recorder(str(dst), dev)  # before the sensors open, or it records nothing
    for s, p in zip(sensors, profiles):
        s.open(p)
        s.start(lambda f: None)
    for k, fr in enumerate(frames):
        raw = np.round(np.nan_to_num(fr.depth_m, nan=0.0) / depth_scale_m)
        planes = (np.clip(raw, 0, 65535).astype(np.uint16), np.ascontiguousarray(fr.rgb))
        for s, p, data, bpp in zip(sensors, profiles, planes, (2, 3)):
            f = rs.software_video_frame()
            f.pixels, f.bpp, f.stride = np.ascontiguousarray(data), bpp, W * bpp
            f.timestamp, f.frame_number = k * 1000.0 / fps, k
            f.domain = rs.timestamp_domain.hardware_clock
            f.profile = p.as_video_stream_profile()
            s.on_video_frame(f)
        time.sleep(0.02)  # the recorder writes from its own thread
    for s in sensors:
        s.stop()
        s.close()
    del recorder  # closes the file
