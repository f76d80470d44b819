"""Reading and writing recorded RGB-D frames (docs/recorded.md).

Three inputs, each validated so that bad input raises :class:`camproj.errors.InputError`
naming the file and field before anything is written:

- a PNG pair: colour (8-bit, RGB or RGBA) and registered depth (16-bit millimetres,
  0 = no reading), with ``intrinsics.json``
  ``{"width", "height", "fx", "fy", "cx", "cy"}`` (pixels);
- an organized Point Cloud Library cloud (``.pcd``: fields x, y, z in metres and rgb or
  rgba; ascii, binary or binary_compressed), read with pypcd4; NaN points are holes and
  the pinhole intrinsics are fitted to the organized points (:func:`fit_intrinsics`);
- a frame directory: ``NNNN_rgb.png`` / ``NNNN_depth.png`` and one ``intrinsics.json``,
  in the order of NNNN (the layout :func:`write_frame` records).
"""

from __future__ import annotations

import json
import math
import re
import zlib
from pathlib import Path

import cv2
import numpy as np

from camproj.errors import InputError
from camproj.rig.protocols import Intrinsics, RGBDFrame

INTRINSICS_KEYS = ("width", "height", "fx", "fy", "cx", "cy")
INTRINSICS_FIT_MAX_RMS_PX = 0.5  # an organized cloud farther than this from a pinhole is refused
MIN_FIT_POINTS = 100
FRAME_RE = re.compile(r"^(\d+)_rgb\.png$")
MAX_SIDE_PX = 1 << 15  # a larger image side in intrinsics.json is a corrupt file
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _finite(v: int | float) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond the float range
        return False


def check_png(path: str | Path, field: str) -> None:
    """Refuse a file that is not a whole PNG (its signature, every chunk's length and
    CRC, an IEND at the end) before the decoder sees it: libpng would otherwise print
    its own complaint on standard error beside ours, or decode part of an image."""
    src = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise InputError(field, f"cannot read: {e.strerror or e}", src) from e
    if not data.startswith(PNG_SIGNATURE):
        raise InputError(field, "not a PNG file (no PNG signature)", src)
    at = len(PNG_SIGNATURE)
    while True:
        if at + 12 > len(data):
            raise InputError(field, f"truncated PNG (ends at byte {len(data)}, no IEND)", src)
        n = int.from_bytes(data[at : at + 4], "big")
        kind = data[at + 4 : at + 8]
        end = at + 8 + n
        if end + 4 > len(data):
            name = kind.decode("latin-1")
            raise InputError(field, f"truncated PNG (its {name!r} chunk runs past the end)", src)
        if zlib.crc32(data[at + 4 : end]) != int.from_bytes(data[end : end + 4], "big"):
            name = kind.decode("latin-1")
            raise InputError(field, f"corrupt PNG (CRC error in its {name!r} chunk)", src)
        if kind == b"IEND":
            return
        at = end + 4


def load_intrinsics(path: str | Path) -> Intrinsics:
    """``intrinsics.json``: every key of :data:`INTRINSICS_KEYS`, numbers, sizes > 0."""
    src = str(path)
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("intrinsics", f"cannot read the file ({e.__class__.__name__})", src) from e
    except json.JSONDecodeError as e:
        raise InputError("intrinsics", f"not valid JSON ({e.msg}, line {e.lineno})", src) from e
    if not isinstance(data, dict):
        raise InputError("intrinsics", "expected a JSON object", src)
    for key in INTRINSICS_KEYS:
        if key not in data:
            raise InputError(key, "missing key", src)
        v = data[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
            raise InputError(key, f"expected a finite number, got {v!r}", src)
    for key in ("width", "height"):
        if int(data[key]) != data[key] or not 0 < data[key] <= MAX_SIDE_PX:
            raise InputError(
                key, f"expected a positive integer <= {MAX_SIDE_PX}, got {data[key]!r}", src
            )
    for key in ("fx", "fy"):
        if data[key] <= 0:
            raise InputError(key, f"must be > 0, got {data[key]!r}", src)
    return Intrinsics(
        int(data["width"]), int(data["height"]),
        float(data["fx"]), float(data["fy"]), float(data["cx"]), float(data["cy"]),
    )  # fmt: skip


def _check_size(width: int, height: int, field: str, src: str) -> None:
    """The saliency pyramid needs sides that are multiples of 4, at least 64 px."""
    if width % 4 or height % 4 or width < 64 or height < 64:
        raise InputError(
            field, f"size {width}x{height}: width and height must be multiples of 4, >= 64", src
        )


def _read_png(path: str | Path, field: str) -> np.ndarray:
    """The PNG at path as stored (no conversion); InputError naming field when it is missing,
    not a PNG or not readable."""
    if not Path(path).is_file():
        raise InputError(field, "no such file", str(path))
    check_png(path, field)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(field, "not a readable image", str(path))
    return img


def read_rgb(path: str | Path, field: str = "--rgb") -> np.ndarray:
    """An 8-bit colour PNG (RGB or RGBA; alpha dropped) as (H, W, 3) uint8 RGB."""
    img = _read_png(path, field)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] not in (3, 4):
        raise InputError(
            field, f"expected an 8-bit colour image, got {img.dtype} {img.shape}", str(path)
        )
    code = cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB
    return np.ascontiguousarray(cv2.cvtColor(img, code))


def read_depth_mm(path: str | Path, field: str = "--depth") -> np.ndarray:
    """A 16-bit single-channel millimetre PNG as (H, W) float32 metres (0 = no reading)."""
    img = _read_png(path, field)
    if img.dtype != np.uint16 or img.ndim != 2:
        raise InputError(
            field,
            f"expected a 16-bit single-channel depth image (mm), got {img.dtype} {img.shape}",
            str(path),
        )
    return mm_to_m(img)


def depth_to_png_mm(depth_m: np.ndarray) -> np.ndarray:
    """Depth in metres to the 16-bit millimetre image format (0 = no reading)."""
    mm = np.round(np.nan_to_num(depth_m, nan=0.0) * 1000.0)
    return np.clip(mm, 0, 65535).astype(np.uint16)


def mm_to_m(mm: np.ndarray) -> np.ndarray:
    """A 16-bit millimetre depth image as float32 metres (0 stays 0)."""
    return (mm.astype(np.float32) / np.float32(1000.0)).astype(np.float32)


def load_png_pair(rgb: str | Path, depth: str | Path, intrinsics: str | Path) -> RGBDFrame:
    """A registered colour + depth PNG pair with its intrinsics, sizes checked."""
    intr = load_intrinsics(intrinsics)
    colour = read_rgb(rgb)
    depth_m = read_depth_mm(depth)
    _check_size(intr.width, intr.height, "width", str(intrinsics))
    want = (intr.height, intr.width)
    if colour.shape[:2] != want:
        raise InputError(
            "--rgb", f"size {colour.shape[1]}x{colour.shape[0]} is not the intrinsics' "
            f"{intr.width}x{intr.height}", str(rgb),
        )  # fmt: skip
    if depth_m.shape != want:
        raise InputError(
            "--depth", f"size {depth_m.shape[1]}x{depth_m.shape[0]} is not the intrinsics' "
            f"{intr.width}x{intr.height}", str(depth),
        )  # fmt: skip
    return RGBDFrame(rgb=colour, depth_m=depth_m, intrinsics=intr)


def frame_paths(folder: str | Path) -> list[tuple[int, Path, Path]]:
    """The (number, rgb, depth) files of a frame directory, in the order of their number."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("--frames", "not a directory", str(folder))
    found = []
    for p in folder.iterdir():
        m = FRAME_RE.match(p.name)
        if m:
            depth = folder / f"{m.group(1)}_depth.png"
            if not depth.is_file():
                raise InputError("--frames", f"{p.name} has no {depth.name}", str(folder))
            found.append((int(m.group(1)), p, depth))
    if not found:
        raise InputError("--frames", "no NNNN_rgb.png / NNNN_depth.png frames", str(folder))
    if not (folder / "intrinsics.json").is_file():
        raise InputError("--frames", "no intrinsics.json", str(folder))
    return sorted(found)


def load_frames(folder: str | Path) -> list[tuple[int, RGBDFrame]]:
    """Every frame of a frame directory, validated before any is used."""
    intr_path = Path(folder) / "intrinsics.json"
    return [(k, load_png_pair(r, d, intr_path)) for k, r, d in frame_paths(folder)]


def as_recorded(frame: RGBDFrame) -> RGBDFrame:
    """``frame`` as a recording holds it: depth in whole millimetres (the 16-bit PNG), read
    back as :func:`read_depth_mm` reads it, so a simulated frame detected directly and
    its recording read back see the same depth."""
    depth = mm_to_m(depth_to_png_mm(frame.depth_m))
    return RGBDFrame(rgb=frame.rgb, depth_m=depth, intrinsics=frame.intrinsics)


def write_frame(folder: str | Path, number: int, frame: RGBDFrame) -> None:
    """Record ``frame`` as ``NNNN_rgb.png`` / ``NNNN_depth.png`` (+ ``intrinsics.json``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "intrinsics.json").write_text(json.dumps(frame.intrinsics.to_dict(), indent=1) + "\n")
    ok = cv2.imwrite(
        str(folder / f"{number:04d}_rgb.png"), cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)
    )
    ok &= cv2.imwrite(str(folder / f"{number:04d}_depth.png"), depth_to_png_mm(frame.depth_m))
    if not ok:
        raise OSError(f"could not write frame {number} into {folder}")


# ---------------------------------------------------------------------------------------
# PCD


def fit_intrinsics(points: np.ndarray) -> tuple[Intrinsics, float]:
    """Pinhole intrinsics of an organized cloud (H, W, 3): least squares of
    ``u = fx x/z + cx`` over the columns and ``v = fy y/z + cy`` over the rows of the
    valid points (finite, z > 0). Returns the intrinsics and the RMS residual (px)."""
    H, W = points.shape[:2]
    P = points.reshape(-1, 3).astype(np.float64)
    valid = np.all(np.isfinite(P), axis=1) & (P[:, 2] > 0)
    if valid.sum() < MIN_FIT_POINTS:
        raise InputError("points", f"{int(valid.sum())} valid points: too few to fit intrinsics")
    vv, uu = np.divmod(np.flatnonzero(valid), W)
    x, y = P[valid, 0] / P[valid, 2], P[valid, 1] / P[valid, 2]
    res = []
    params = []
    for ratio, pix in ((x, uu), (y, vv)):
        A = np.column_stack([ratio, np.ones_like(ratio)])
        sol, *_ = np.linalg.lstsq(A, pix.astype(np.float64), rcond=None)
        res.append(pix - A @ sol)
        params.append(sol)
    (fx, cx), (fy, cy) = params
    rms = float(np.sqrt(np.mean(np.concatenate(res) ** 2)))
    if not (fx > 0 and fy > 0):
        raise InputError("points", "the organized points do not fit a forward-looking pinhole")
    return Intrinsics(W, H, float(fx), float(fy), float(cx), float(cy)), rms


PCD_KEYS = ("FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "POINTS", "DATA")
PCD_ENCODINGS = ("ascii", "binary", "binary_compressed")


def _check_pcd_header(path: str | Path) -> int:
    """The PCD header's own consistency, which pypcd4 does not check (it defaults a
    missing DATA, zips FIELDS with SIZE/TYPE/COUNT of other lengths and ignores
    POINTS): each key once, as many SIZE, TYPE and COUNT entries as FIELDS, WIDTH x
    HEIGHT = POINTS, a known DATA. Returns POINTS."""
    src = str(path)
    with open(path, "rb") as fh:
        head = fh.read(4096)
    lines = head.split(b"\n")
    header: dict[str, list[str]] = {}
    for raw in lines[:-1]:
        line = raw.decode("ascii", "replace").strip()
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        if key in header:
            raise InputError("--pcd", f"header: {key} appears twice", src)
        header[key] = vals
        if key == "DATA":
            break
    else:
        raise InputError("--pcd", "header: no DATA line (not a PCD file?)", src)
    for key in PCD_KEYS:
        if key not in header:
            raise InputError("--pcd", f"header: no {key} line", src)
    n = len(header["FIELDS"])
    for key in ("SIZE", "TYPE", "COUNT"):
        if len(header[key]) != n:
            raise InputError(
                "--pcd", f"header: {len(header[key])} {key} entries for {n} FIELDS", src
            )
    dims = {}
    for key in ("WIDTH", "HEIGHT", "POINTS"):
        v = header[key]
        if len(v) != 1 or not v[0].isdigit():
            raise InputError("--pcd", f"header: {key} must be one integer >= 0, got {v}", src)
        dims[key] = int(v[0])
    if dims["WIDTH"] * dims["HEIGHT"] != dims["POINTS"]:
        raise InputError(
            "--pcd", f"header: WIDTH {dims['WIDTH']} x HEIGHT {dims['HEIGHT']} is not "
            f"POINTS {dims['POINTS']}", src,
        )  # fmt: skip
    if header["DATA"] not in ([e] for e in PCD_ENCODINGS):
        raise InputError("--pcd", f"header: DATA must be one of {PCD_ENCODINGS}", src)
    return dims["POINTS"]


def load_pcd(path: str | Path) -> RGBDFrame:
    """An organized PCD cloud with colour as a frame: depth = z (NaN or z <= 0: hole)."""
    from pypcd4 import PointCloud

    src = str(path)
    if not Path(path).is_file():
        raise InputError("--pcd", "no such file", src)
    points = _check_pcd_header(path)
    try:
        pc = PointCloud.from_path(path)
        data = pc.pc_data
        meta = pc.metadata
    except Exception as e:  # noqa: BLE001 - any parse failure of the reader is bad input
        raise InputError("--pcd", f"unreadable PCD ({e.__class__.__name__})", src) from e
    fields = tuple(meta.fields)
    for f in ("x", "y", "z"):
        if f not in fields:
            raise InputError("--pcd", f"no field {f!r} (fields: {' '.join(fields)})", src)
    colour = next((f for f in ("rgb", "rgba") if f in fields), None)
    if colour is None:
        raise InputError("--pcd", f"no rgb or rgba field (fields: {' '.join(fields)})", src)
    if len(data) != points:
        raise InputError("--pcd", f"POINTS {points} but {len(data)} points of data", src)
    for f in ("x", "y", "z", colour):
        if data[f].ndim != 1:
            raise InputError("--pcd", f"COUNT of {f!r} must be 1", src)
    H, W = int(meta.height), int(meta.width)
    if H < 2 or W < 2 or H * W != len(data):
        raise InputError("--pcd", f"not an organized cloud (width {W}, height {H})", src)
    _check_size(W, H, "--pcd", src)
    xyz = np.stack([np.asarray(data[f], dtype=np.float64) for f in ("x", "y", "z")], axis=-1)
    xyz = xyz.reshape(H, W, 3)
    packed = np.ascontiguousarray(data[colour])
    if packed.dtype.itemsize != 4:
        raise InputError("--pcd", f"field {colour!r} must be 4 bytes, got {packed.dtype}", src)
    packed = packed.view(np.uint32).reshape(H, W)
    rgb = np.stack([(packed >> s) & 255 for s in (16, 8, 0)], axis=-1).astype(np.uint8)
    try:
        intr, rms = fit_intrinsics(xyz)
    except InputError as e:
        raise InputError("--pcd", e.message, src) from e
    if rms > INTRINSICS_FIT_MAX_RMS_PX:
        raise InputError(
            "--pcd", f"the organized points fit no pinhole camera (RMS {rms:.2f} px)", src
        )
    z = xyz[..., 2]
    depth = np.where(np.isfinite(z) & (z > 0), z, 0.0).astype(np.float32)
    return RGBDFrame(rgb=np.ascontiguousarray(rgb), depth_m=depth, intrinsics=intr)


def frame_to_pcd(
    frame: RGBDFrame, path: str | Path, encoding: str = "binary_compressed", colour: str = ""
) -> None:
    """Write ``frame`` as an organized PCD (x y z and colour, holes NaN) with pypcd4;
    ``encoding``: ascii, binary or binary_compressed. ``colour``: ``rgb`` (PCL's float32
    with the packed bytes 0x00RRGGBB) or ``rgba`` (uint32 0xAARRGGBB, alpha 255); by
    default rgba for ascii (pypcd4 writes ascii floats in fixed point, which loses the
    packed bytes of a float rgb) and rgb otherwise."""
    from pypcd4 import Encoding, PointCloud

    colour = colour or ("rgba" if encoding == "ascii" else "rgb")
    intr = frame.intrinsics
    H, W = frame.depth_m.shape
    z = frame.depth_m.astype(np.float64)
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    X = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=-1)
    X[z <= 0] = np.nan
    c = frame.rgb.astype(np.uint32)
    packed = (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]
    if colour == "rgba":
        packed, ctype = packed | np.uint32(0xFF000000), np.uint32
    else:
        packed, ctype = packed.view(np.float32), np.float32
    cols = [X[..., i].reshape(-1).astype(np.float32) for i in range(3)] + [packed.reshape(-1)]
    types = (np.float32, np.float32, np.float32, ctype)
    pc = PointCloud.from_points(cols, ("x", "y", "z", colour), types)
    pc.metadata.width, pc.metadata.height = W, H
    pc.save(path, encoding=Encoding(encoding))
