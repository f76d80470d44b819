"""Bad files, fuzzed (issue #17, item 4): seeded mutations of valid scene files,
calibrations, intrinsics, PNG pairs, PCD clouds, frame directories and COERSU params
files. Every mutation here is one that surely leaves the file invalid (a required key
deleted, a value of the wrong type, NaN or infinity, an unknown key, a truncation, a
non-UTF-8 byte, a PNG of the wrong depth or channels or size, a PCD header that
contradicts its data...), so the property is: exit status 2, standard error (at the file
descriptor, so a C library's warning would count) exactly one line naming the file and a
field, no traceback, and the output folder never created. The commands are those that
read their input before any rendering, so the whole file runs in seconds."""

from __future__ import annotations

import copy
import itertools
import json
import math
import re
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from camproj.calib.calibration import Calibration
from camproj.cli import main
from camproj.recorded.io import frame_to_pcd, load_pcd, load_png_pair, write_frame
from camproj.rig.protocols import Intrinsics, RGBDFrame
from camproj.scenes import default_scene_path
from camproj.sim.scene import load_scene

# the shipped scenes of the simulated rig (coersu.json and g2f-default.json are other formats)
SCENES = [Path(default_scene_path()).parent / f"{n}.json" for n in ("default", "two-things")]
_RUNS = itertools.count()
W, H = 64, 64  # the smallest frame the readers take (sides multiples of 4, >= 64)


def _check(capfd, tmp_path: Path, args: list[str], culprit: Path, what: str) -> None:
    """Run ``args`` (+ ``--out``) and hold the property; ``what`` names the mutation."""
    out = tmp_path / f"out-never-{next(_RUNS)}"  # a fresh one: no run hides behind another
    capfd.readouterr()
    try:
        rc = main([*args, "--out", str(out)] if "check-scene" not in args else args)
    except SystemExit as e:  # argparse
        rc = e.code
    except Exception as e:  # noqa: BLE001 - a traceback is the failure this test hunts
        pytest.fail(f"{what}: {e.__class__.__name__}: {e}")
    err = capfd.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, f"{what}: exit {rc}, stderr {err!r}"
    assert len(lines) == 1 and err.endswith("\n"), f"{what}: stderr {err!r}"
    assert "Traceback" not in err
    assert str(culprit) in lines[0], f"{what}: {lines[0]!r} does not name {culprit}"
    # "camproj CMD: error: FILE: FIELD: REASON"
    rest = lines[0].split(str(culprit), 1)[1]
    assert re.match(r"^: \S[^:]*: \S", rest), f"{what}: no field in {lines[0]!r}"
    assert not out.exists(), f"{what}: wrote {sorted(out.rglob('*'))}"


# --------------------------------------------------------------------------------------
# JSON mutations, each surely invalid for the reader it is given to


def _paths(node, prefix=()):
    """Every (path, value) of a JSON tree, containers and leaves."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


def _set(tree, path, value):
    node = tree
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _wrong_type(v, rng):
    """A value of another JSON type than ``v`` (bool and numbers apart)."""
    if isinstance(v, bool):
        pool = [1, "true", None, [True]]
    elif isinstance(v, (int, float)):
        pool = [str(v), None, True, [v], {"v": v}]
    elif isinstance(v, str):
        pool = [7, None, False, [v], {"v": v}]
    elif isinstance(v, list):
        pool = [3.5, "list", None, {"0": v[:1]}]
    else:
        pool = [[], "object", None, 2]
    return pool[rng.integers(len(pool))]


def json_mutations(base: dict, rng, n: int, required, unknown_ok, skip=()):
    """``n`` (kind, bytes) mutations of ``base``. ``required(path)``: whether deleting
    the key at ``path`` surely invalidates; ``unknown_ok(path)``: whether a dict there
    takes unknown keys; paths under ``skip`` (free-form fields) are left alone."""
    nodes = [(p, v) for p, v in _paths(base) if p and not any(p[: len(s)] == s for s in skip)]
    leaves = [(p, v) for p, v in nodes if not isinstance(v, (dict, list))]
    numbers = [(p, v) for p, v in leaves if isinstance(v, (int, float)) and not isinstance(v, bool)]
    text = json.dumps(base, indent=1)
    floats = [(p, v) for p, v in numbers if isinstance(v, float)]
    kinds = ["delete", "type", "nan", "inf", "huge", "unknown", "truncate", "utf8", "structure",
             "dup"]  # fmt: skip
    out = []
    for i in range(n):
        kind = kinds[i % len(kinds)]
        tree = copy.deepcopy(base)
        if kind == "delete":
            cands = [p for p, _ in nodes if required(p)]
            p = cands[rng.integers(len(cands))]
            node = tree
            for k in p[:-1]:
                node = node[k]
            del node[p[-1]]
            data = json.dumps(tree).encode()
        elif kind == "type":
            p, v = nodes[rng.integers(len(nodes))]
            _set(tree, p, _wrong_type(v, rng))
            data = json.dumps(tree).encode()
        elif kind in ("nan", "inf"):
            p, _ = numbers[rng.integers(len(numbers))]
            _set(tree, p, math.nan if kind == "nan" else -math.inf if rng.random() < 0.3 else 1e999)
            data = json.dumps(tree).encode()  # NaN / Infinity, as Python's json reads them
        elif kind == "huge":  # an integer beyond the float range where a float goes
            p, _ = floats[rng.integers(len(floats))]
            _set(tree, p, -(10**400) if rng.random() < 0.3 else 10**400)
            data = json.dumps(tree).encode()
        elif kind == "unknown":
            dicts = [
                p for p, v in [((), tree), *nodes] if isinstance(v, dict) and not unknown_ok(p)
            ]
            p = dicts[rng.integers(len(dicts))]
            node = tree
            for k in p:
                node = node[k]
            node[f"zz_{rng.integers(1000)}"] = 1
            data = json.dumps(tree).encode()
        elif kind == "truncate":
            body = text.rstrip().encode()
            data = body[: rng.integers(0, len(body) - 1)]
        elif kind == "utf8":
            body = text.encode()
            at = int(rng.integers(0, len(body)))
            data = (
                body[:at] + [b"\xff", b"\xc3\x28", b"\x80abc", b"\xed\xa0\x80"][i % 4] + body[at:]
            )
        elif kind == "structure":
            at = [m.start() for m in re.finditer(r'[{}\[\]:,"]', text)]
            k = at[rng.integers(len(at))]
            data = (text[:k] + text[k + 1 :]).encode()
        else:  # a key twice in one object (json would keep the last)
            data = text.replace("{", '{"zz": 1, "zz": 2, ', 1).encode()
        out.append((kind, data))
    return out


# --------------------------------------------------------------------------------------
# scenes: check-scene


def _scene_required(p):
    """Deleting ``p`` surely invalidates a scene: the name, an object's position, shape
    or size, or an element of a fixed-length list (xy, size, rgba, position_table...)."""
    if len(p) == 1:
        return p[0] == "name"
    if p[0] == "objects" and len(p) == 2:
        return False  # one object fewer is a valid scene
    if p[0] == "objects" and len(p) == 3:
        return p[2] in ("xy", "shape", "urdf", "size", "radius", "height")
    return isinstance(p[-1], int)


RIG_OVERRIDES = {
    "camera": {"position_table": [0.0, -0.7, 0.5], "target_table": [0.0, 0.0, 0.0],
               "hfov_deg": 60.0, "resolution_px": [640, 480]},
    "projector": {"position_table": [0.16, -0.7, 0.58], "target_table": [0.0, -0.03, 0.0],
                  "hfov_deg": 45.0},
    "lighting": {"room_gain": 1.0, "projector_irradiance": 1.6, "projector_black_level": 0.002},
    "sensors": "ideal",
}  # fmt: skip


@pytest.mark.parametrize("scene", [*SCENES, "rig"], ids=lambda p: getattr(p, "stem", p))
def test_mutated_scene_files_exit_2_naming_file_and_field(scene, tmp_path, capfd):
    """The shipped scenes, and the default one with every rig override set."""
    if scene == "rig":
        scene = tmp_path / "rig.json"
        scene.write_text(json.dumps({**json.loads(SCENES[0].read_text()), **RIG_OVERRIDES}))
    base = json.loads(scene.read_text())
    load_scene(scene)  # the base is valid
    rng = np.random.default_rng(17)
    bad = tmp_path / "bad.json"
    muts = json_mutations(base, rng, 45, _scene_required, lambda p: False)
    for i, (kind, data) in enumerate(muts):
        bad.write_bytes(data)
        _check(capfd, tmp_path, ["check-scene", str(bad)], bad, f"{scene.stem} #{i} {kind}")


# --------------------------------------------------------------------------------------
# a calibration: select and grasp read it before any rig opens


def _calibration_dict() -> dict:
    """A valid calibration built by hand (the reader's checks, not a measured rig)."""
    c, s = math.cos(0.3), math.sin(0.3)
    T_p_w = np.array([[c, 0, s, 0.1], [0, 1, 0, 0.02], [-s, 0, c, 0.05], [0, 0, 0, 1]])
    n = np.array([0.0, -0.8, -0.6])  # up, toward a camera looking down
    x = np.array([1.0, 0, 0])
    T_w_table = np.eye(4)
    T_w_table[:3, 0], T_w_table[:3, 1], T_w_table[:3, 2] = x, np.cross(n, x), n
    T_w_table[:3, 3] = [0, 0.6, 0.8]
    cal = Calibration(
        kinect=Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5),
        kinect_dist=np.array([0.01, -0.02, 0, 0, 0]),
        projector=Intrinsics(1024, 768, 1500.0, 1500.0, 512.0, 700.0),
        projector_dist=np.zeros(5),
        T_p_w=T_p_w,
        plane_w=np.array([*n, 1.0]),
        T_w_table=T_w_table,
        rms_kinect_px=0.2,
        rms_projector_px=0.4,
    )
    d = cal.to_dict()
    del d["info"]  # free-form, any JSON is valid there
    return d


def _cal_required(p):
    return p[0] not in ("format", "version") or len(p) > 1


@pytest.mark.parametrize("command", ["select", "grasp"])
def test_mutated_calibrations_exit_2_naming_file_and_field(command, tmp_path, capfd):
    base = _calibration_dict()
    good = tmp_path / "good.json"
    good.write_text(json.dumps(base))
    Calibration.load(good)  # the base is valid
    rng = np.random.default_rng(4 if command == "select" else 5)
    bad = tmp_path / "calibration.json"
    extra = ["--select", "1"]
    for i, (kind, data) in enumerate(json_mutations(base, rng, 45, _cal_required, lambda p: False)):
        bad.write_bytes(data)
        args = [command, "--calibration", str(bad), *extra]
        _check(capfd, tmp_path, args, bad, f"{command} #{i} {kind}")


# --------------------------------------------------------------------------------------
# recorded frames: a PNG pair, intrinsics, a frame directory, a PCD cloud


def _frame() -> RGBDFrame:
    """A small valid frame: a tilted plane with a box on it."""
    rng = np.random.default_rng(0)
    v, u = np.mgrid[0:H, 0:W]
    depth = (0.9 + 0.002 * v).astype(np.float32)
    depth[20:40, 20:44] -= 0.05
    rgb = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
    return RGBDFrame(rgb, depth, Intrinsics(W, H, 60.0, 60.0, W / 2 - 0.5, H / 2 - 0.5))


@pytest.fixture()
def pair(tmp_path):
    folder = tmp_path / "rec"
    frame = _frame()
    write_frame(folder, 0, frame)
    paths = folder / "0000_rgb.png", folder / "0000_depth.png", folder / "intrinsics.json"
    load_png_pair(*paths)  # the base is valid
    return frame, paths


def _png_chunks(data: bytes):
    """(offset, type) of each chunk of a PNG."""
    at, out = 8, []
    while at < len(data):
        (n,) = np.frombuffer(data[at : at + 4], ">u4")
        out.append((at, data[at + 4 : at + 8]))
        at += 12 + int(n)
    return out


def png_mutations(path: Path, frame: RGBDFrame, is_depth: bool, rng, tmp: Path, n: int):
    """``n`` (kind, file) surely-bad replacements for one PNG of the pair."""
    data = path.read_bytes()
    idat = [a for a, t in _png_chunks(data) if t == b"IDAT"]
    mm = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    kinds = ["truncate", "flip", "random", "signature", "depth", "channels", "size", "empty"]
    out = []
    for i in range(n):
        kind = kinds[i % len(kinds)]
        f = tmp / f"m{i}_{kind}.png"
        if kind == "truncate":  # anywhere before the end of the last image data chunk
            f.write_bytes(data[: rng.integers(0, len(data) - 12)])
        elif kind == "flip":  # a byte of the image data changed (its CRC no longer holds)
            at = idat[0] + 8 + int(rng.integers(0, min(64, len(data) - idat[0] - 20)))
            b = bytearray(data)
            b[at] ^= 1 << int(rng.integers(8))
            f.write_bytes(bytes(b))
        elif kind == "random":
            f.write_bytes(rng.bytes(int(rng.integers(1, 4000))))
        elif kind == "signature":  # a PNG signature, then noise
            f.write_bytes(data[:8] + rng.bytes(int(rng.integers(0, 500))))
        elif kind == "depth":  # 8-bit depth, 16-bit colour
            img = (mm // 8).astype(np.uint8) if is_depth else mm.astype(np.uint16) * 257
            cv2.imwrite(str(f), img)
        elif kind == "channels":  # 3-channel depth, grey colour
            img = cv2.merge([mm] * 3) if is_depth else mm[..., 0]
            cv2.imwrite(str(f), img)
        elif kind == "size":  # another size than the intrinsics'
            dw, dh = [(4, 0), (0, 4), (-4, 0), (8, 8)][i % 4]
            img = cv2.resize(mm, (W + dw, H + dh), interpolation=cv2.INTER_NEAREST)
            cv2.imwrite(str(f), img)
        else:
            f.write_bytes(b"")
        out.append((kind, f))
    return out


def test_mutated_png_pairs_exit_2_naming_file_and_field(pair, tmp_path, capfd):
    frame, (rgb, depth, intr) = pair
    rng = np.random.default_rng(24)
    for i, (kind, f) in enumerate(png_mutations(rgb, frame, False, rng, tmp_path, 40)):
        args = ["detect", "--rgb", str(f), "--depth", str(depth), "--intrinsics", str(intr)]
        _check(capfd, tmp_path, args, f, f"rgb #{i} {kind}")
    for i, (kind, f) in enumerate(png_mutations(depth, frame, True, rng, tmp_path, 40)):
        args = ["detect", "--rgb", str(rgb), "--depth", str(f), "--intrinsics", str(intr)]
        _check(capfd, tmp_path, args, f, f"depth #{i} {kind}")


def intrinsics_mutations(base: dict, rng, n: int):
    """``n`` (kind, bytes) surely-bad intrinsics files."""
    out = []
    kinds = ["missing", "negative", "nan", "inf", "type", "fraction", "huge", "size", "json"]
    for i in range(n):
        kind = kinds[i % len(kinds)]
        d = dict(base)
        key = list(base)[rng.integers(len(base))]
        if kind == "missing":
            del d[key]
        elif kind == "negative":
            d[["width", "height", "fx", "fy"][i % 4]] = -abs(base[key]) - 1
        elif kind == "nan":
            d[key] = math.nan
        elif kind == "inf":
            d[key] = [math.inf, -math.inf][i % 2]
        elif kind == "type":
            d[key] = _wrong_type(base[key], rng)
        elif kind == "fraction":
            d[["width", "height"][i % 2]] = base["width"] + 0.5
        elif kind == "huge":
            d[key] = 10**400 if i % 2 else 10**20
            if key in ("fx", "fy", "cx", "cy") and i % 2 == 0:
                d["width"] = 10**20  # a huge focal length or centre alone is a valid camera
        elif kind == "size":  # not a size the readers take (multiples of 4)
            d[["width", "height"][i % 2]] = base["width"] + [1, 2, 3][i % 3]
        if kind == "json":
            raw = [b"", b"[]", b"{", b'{"width": 64,', b"\xff\xfe{}", b"null"][i % 6]
        else:
            raw = json.dumps(d).encode()
        out.append((kind, raw))
    return out


def test_mutated_intrinsics_exit_2_naming_file_and_field(pair, tmp_path, capfd):
    frame, (rgb, depth, intr) = pair
    rng = np.random.default_rng(6)
    bad = tmp_path / "intrinsics.json"
    for i, (kind, raw) in enumerate(intrinsics_mutations(frame.intrinsics.to_dict(), rng, 45)):
        bad.write_bytes(raw)
        args = ["detect", "--rgb", str(rgb), "--depth", str(depth), "--intrinsics", str(bad)]
        _check(capfd, tmp_path, args, bad, f"intrinsics #{i} {kind}")


def test_mutated_frame_directories_exit_2_and_write_nothing(tmp_path, capfd):
    """Three good frames, then one part of one frame bad: nothing is written at all."""
    frame = _frame()
    rng = np.random.default_rng(8)
    for i in range(24):
        folder = tmp_path / f"frames{i}"
        for k in range(3):
            write_frame(folder, k, frame)
        k = int(rng.integers(3))
        part = ["rgb", "depth", "intrinsics"][i % 3]
        victim = folder / ("intrinsics.json" if part == "intrinsics" else f"{k:04d}_{part}.png")
        if part == "intrinsics":
            raw = intrinsics_mutations(frame.intrinsics.to_dict(), rng, 9)[i % 9][1]
            victim.write_bytes(raw)
        else:
            mut = png_mutations(victim, frame, part == "depth", rng, tmp_path, 8)[i % 8][1]
            victim.write_bytes(mut.read_bytes())
        _check(capfd, tmp_path, ["detect", "--frames", str(folder)], victim, f"frames #{i} {part}")


def _pcd_header(data: bytes) -> tuple[list[str], bytes]:
    end = data.index(b"\nDATA ")
    end = data.index(b"\n", end + 1) + 1
    return data[:end].decode().splitlines(), data[end:]


def pcd_mutations(path: Path, rng, n: int):
    """``n`` (kind, bytes) surely-bad PCD files from a valid one."""
    lines, body = _pcd_header(path.read_bytes())
    idx = {ln.split()[0]: i for i, ln in enumerate(lines) if ln and not ln.startswith("#")}
    kinds = ["fields", "rename", "size", "type", "count", "dims", "points", "data", "truncate",
             "random", "organized"]  # fmt: skip
    out = []
    for i in range(n):
        kind = kinds[i % len(kinds)]
        h = list(lines)
        b = body
        if kind == "fields":  # one name fewer or more than SIZE/TYPE/COUNT have
            f = h[idx["FIELDS"]].split()
            h[idx["FIELDS"]] = " ".join(f[:-1] if i % 2 else [*f, "extra"])
        elif kind == "rename":  # x, y, z or the colour renamed
            f = h[idx["FIELDS"]].split()
            j = 1 + int(rng.integers(len(f) - 1))
            f[j] = "q" + f[j]
            h[idx["FIELDS"]] = " ".join(f)
        elif kind in ("size", "type", "count"):
            key = kind.upper()
            f = h[idx[key]].split()
            j = 1 + int(rng.integers(len(f) - 1))
            f[j] = {"size": ["3", "5", "0", "-4", "x"], "type": ["Q", "", "FF", "1", "U I"],
                    "count": ["2", "0", "-1", "3", "q"]}[kind][i % 5]  # fmt: skip
            h[idx[key]] = " ".join(v for v in f if v)
        elif kind == "dims":  # WIDTH or HEIGHT that are not the points
            key = ["WIDTH", "HEIGHT"][i % 2]
            v = int(h[idx[key]].split()[1])
            h[idx[key]] = f"{key} {[v + 4, v // 2, 0, -v, 'many'][i % 5]}"
        elif kind == "points":
            v = int(h[idx["POINTS"]].split()[1])
            h[idx["POINTS"]] = f"POINTS {[v + 1, v * 2, v - 7, 0, 'x'][i % 5]}"
        elif kind == "data":
            h[idx["DATA"]] = f"DATA {['binary_zipped', '', 'asci', 'binary binary'][i % 4]}"
        elif kind == "truncate":  # ascii: cut before the last line, so a point is lost
            last = body.rfind(b"\n", 0, len(body) - 1) if b"DATA ascii" in path.read_bytes() else 0
            b = body[: int(rng.integers(0, last if last > 0 else len(body) - 1))]
        elif kind == "random":
            b = rng.bytes(len(body))
            if h[idx["DATA"]].endswith("ascii"):
                b = b.replace(b"\n", b" ")
        else:  # unorganized: HEIGHT 1
            w, ht = int(h[idx["WIDTH"]].split()[1]), int(h[idx["HEIGHT"]].split()[1])
            h[idx["WIDTH"]], h[idx["HEIGHT"]] = f"WIDTH {w * ht}", "HEIGHT 1"
        out.append((kind, ("\n".join(h) + "\n").encode() + b))
    return out


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_mutated_pcds_exit_2_naming_file_and_field(encoding, tmp_path, capfd):
    frame = _frame()
    good = tmp_path / "good.pcd"
    frame_to_pcd(frame, good, encoding)
    load_pcd(good)  # the base is valid
    rng = np.random.default_rng({"ascii": 1, "binary": 2, "binary_compressed": 3}[encoding])
    bad = tmp_path / "bad.pcd"
    for i, (kind, data) in enumerate(pcd_mutations(good, rng, 33)):
        if kind == "random" and encoding == "binary":
            continue  # random bytes of the right length are a valid (noise) binary cloud
        bad.write_bytes(data)
        _check(capfd, tmp_path, ["detect", "--pcd", str(bad)], bad, f"{encoding} #{i} {kind}")


# --------------------------------------------------------------------------------------
# COERSU segmentation params


def test_mutated_coersu_params_exit_2_naming_file_and_field(tmp_path, capfd):
    from camproj.app.coersu import TUNED_PARAMS

    base = {"params": dict(TUNED_PARAMS)}
    rng = np.random.default_rng(9)
    bad = tmp_path / "params.json"

    def required(p):
        return len(p) <= 2

    for i, (kind, data) in enumerate(json_mutations(base, rng, 27, required, lambda p: p == ())):
        if kind in ("unknown", "dup"):
            continue  # a params file may carry the tuner's other results beside "params"
        bad.write_bytes(data)
        args = ["coersu", "train", "--params", str(bad)]
        _check(capfd, tmp_path, args, bad, f"params #{i} {kind}")


def test_zlib_crc_check_of_the_png_chunks_is_what_flip_relies_on(pair):
    """A sanity check of the test's own premise: the PNG writer stores CRCs."""
    _, (rgb, _, _) = pair
    data = rgb.read_bytes()
    at, t = _png_chunks(data)[0]
    (n,) = np.frombuffer(data[at : at + 4], ">u4")
    crc = int.from_bytes(data[at + 8 + int(n) : at + 12 + int(n)], "big")
    assert t == b"IHDR" and crc == zlib.crc32(data[at + 4 : at + 8 + int(n)])
