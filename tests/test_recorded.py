"""Detection on recorded frames: a simulated frame recorded by ``detect --record`` and
read back as a PNG pair, a frame directory and PCD clouds (ascii, binary and
binary_compressed, written here by pypcd4) gives the scene's own detections; numbers
stay stable over a frame directory; bad inputs exit 2 with one line and write nothing."""

import json

import cv2
import numpy as np
import pytest

from camproj.cli import main
from camproj.recorded.io import frame_to_pcd, load_png_pair, write_frame
from camproj.rig.protocols import Intrinsics, RGBDFrame


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The default scene detected directly (depth only) and recorded as frame 0000."""
    root = tmp_path_factory.mktemp("recorded")
    rec, direct = root / "rec", root / "direct"
    assert main(["detect", "--depth-only", "--out", str(direct), "--record", str(rec)]) == 0
    dets = json.loads((direct / "detections.json").read_text())
    frame = load_png_pair(rec / "0000_rgb.png", rec / "0000_depth.png", rec / "intrinsics.json")
    return rec, dets, frame


def _key(dets):
    return [
        (o["number"], o["pixels"], tuple(o["bbox_px"]), o["truncated"]) for o in dets["objects"]
    ]


def _same(a, b, tol=1e-4):
    assert _key(a) == _key(b)
    for x, y in zip(a["objects"], b["objects"]):
        for f in ("reference_point_camera", "facing_camera", "extent_m"):
            assert np.allclose(x[f], y[f], atol=tol), (f, x[f], y[f])


def test_the_scene_detected_from_depth_alone_finds_its_objects(recorded):
    _, dets, _ = recorded
    assert len(dets["objects"]) == 4  # tea box, soda can, orange, mug
    assert all("reference_point_table" in o for o in dets["objects"])  # a rig: evaluation


def test_png_pair_round_trip_gives_the_scene_detections(recorded, tmp_path):
    rec, dets, _ = recorded
    out = tmp_path / "pair"
    args = ["detect", "--rgb", str(rec / "0000_rgb.png"), "--depth", str(rec / "0000_depth.png"),
            "--intrinsics", str(rec / "intrinsics.json"), "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    got = json.loads((out / "detections.json").read_text())
    _same(dets, got)
    assert not any(k.endswith("_table") for o in got["objects"] for k in o)
    for name in ("overlay", "saliency", "disparity_raw", "disparity_background_removed"):
        assert (out / f"{name}.png").is_file()


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_pcd_round_trip_gives_the_scene_detections(recorded, tmp_path, encoding):
    _, dets, frame = recorded
    pcd = tmp_path / f"frame_{encoding}.pcd"
    frame_to_pcd(frame, pcd, encoding)
    assert f"DATA {encoding}" in pcd.read_bytes()[:400].decode("ascii", "replace")
    out = tmp_path / "pcd"
    assert main(["detect", "--pcd", str(pcd), "--out", str(out)]) == 0
    _same(dets, json.loads((out / "detections.json").read_text()))


def test_an_object_cut_by_the_border_is_truncated(recorded, tmp_path):
    _, dets, frame = recorded
    first = dets["objects"][0]  # the leftmost object
    u_cut = (first["bbox_px"][0] + first["bbox_px"][2]) // 8 * 4  # the sides stay multiples of 4
    intr = frame.intrinsics
    cropped = RGBDFrame(
        rgb=np.ascontiguousarray(frame.rgb[:, u_cut:]),
        depth_m=np.ascontiguousarray(frame.depth_m[:, u_cut:]),
        intrinsics=Intrinsics(intr.width - u_cut, intr.height, intr.fx, intr.fy,
                              intr.cx - u_cut, intr.cy),
    )  # fmt: skip
    write_frame(tmp_path / "crop", 0, cropped)
    out = tmp_path / "out"
    assert main(["detect", "--frames", str(tmp_path / "crop"), "--out", str(out)]) == 0
    got = json.loads((out / "0000" / "detections.json").read_text())["objects"]
    cut = [o for o in got if o["bbox_px"][0] == 0]
    assert len(cut) == 1 and cut[0]["truncated"]
    assert sum(o["truncated"] for o in got) == 1


def test_numbers_stay_with_their_objects_over_a_frame_directory(recorded, tmp_path):
    _, dets, frame = recorded
    first = dets["objects"][0]
    # frame 1: the leftmost object out of view (its columns blind and table-coloured)
    u_end = first["bbox_px"][2] + 6
    rgb, depth = frame.rgb.copy(), frame.depth_m.copy()
    rgb[:, :u_end] = np.median(frame.rgb[-40:, :u_end].reshape(-1, 3), axis=0)
    depth[:, :u_end] = 0
    write_frame(tmp_path / "frames", 0, frame)
    write_frame(tmp_path / "frames", 1, RGBDFrame(rgb, depth, frame.intrinsics))
    out = tmp_path / "out"
    assert main(["detect", "--frames", str(tmp_path / "frames"), "--out", str(out)]) == 0
    f0 = json.loads((out / "0000" / "detections.json").read_text())["objects"]
    f1 = json.loads((out / "0001" / "detections.json").read_text())["objects"]
    assert [o["number"] for o in f0] == [1, 2, 3, 4]
    # without the NumberKeeper the detector would number them 1, 2, 3 left to right
    assert [o["number"] for o in f1] == [2, 3, 4]
    for o in f1:
        prev = next(p for p in f0 if p["number"] == o["number"])
        assert np.allclose(o["reference_point_camera"], prev["reference_point_camera"], atol=0.01)


def _bad(tmp_path, capsys, args):
    out = tmp_path / "never"
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "error" in err
    assert not out.exists()
    return err


def test_bad_recorded_inputs_exit_2_with_one_line_and_write_nothing(recorded, tmp_path, capsys):
    rec, _, frame = recorded
    rgb, depth, intr = rec / "0000_rgb.png", rec / "0000_depth.png", rec / "intrinsics.json"
    pair = ["detect", "--rgb", str(rgb), "--intrinsics", str(intr), "--depth"]
    # 8-bit depth
    d8 = tmp_path / "d8.png"
    cv2.imwrite(str(d8), (frame.depth_m * 100).astype(np.uint8))
    assert "16-bit" in _bad(tmp_path, capsys, [*pair, str(d8)])
    # depth of the wrong size
    small = tmp_path / "small.png"
    cv2.imwrite(str(small), cv2.imread(str(depth), cv2.IMREAD_UNCHANGED)[:240, :320])
    assert "320x240" in _bad(tmp_path, capsys, [*pair, str(small)])
    # intrinsics missing a key
    bad_intr = tmp_path / "intr.json"
    bad_intr.write_text(
        json.dumps({k: v for k, v in frame.intrinsics.to_dict().items() if k != "fy"})
    )
    err = _bad(tmp_path, capsys, ["detect", "--rgb", str(rgb), "--depth", str(depth),
                                  "--intrinsics", str(bad_intr)])  # fmt: skip
    assert "fy" in err and "missing" in err
    # an unreadable PCD, and one without colour
    junk = tmp_path / "junk.pcd"
    junk.write_bytes(b"VERSION 0.7\nFIELDS x y\nnot a cloud\n" + bytes(range(256)))
    assert "junk.pcd" in _bad(tmp_path, capsys, ["detect", "--pcd", str(junk)])
    from pypcd4 import PointCloud

    xyz = PointCloud.from_xyz_points(np.random.default_rng(0).random((100, 3), np.float32))
    xyz.save(tmp_path / "xyz.pcd")
    assert "rgb" in _bad(tmp_path, capsys, ["detect", "--pcd", str(tmp_path / "xyz.pcd")])
    # a missing part of the pair, and two inputs at once
    assert "--depth" in _bad(
        tmp_path, capsys, ["detect", "--rgb", str(rgb), "--intrinsics", str(intr)]
    )
    assert "one input" in _bad(
        tmp_path, capsys, ["detect", "--pcd", str(junk), "--frames", str(rec)]
    )


def test_render_records_the_frame_it_rendered(tmp_path):
    rec = tmp_path / "rec"
    args = ["render", "--pattern", "none", "--out", str(tmp_path / "r"), "--record", str(rec)]
    assert main(args) == 0
    frame = load_png_pair(rec / "0000_rgb.png", rec / "0000_depth.png", rec / "intrinsics.json")
    rendered = cv2.imread(str(tmp_path / "r" / "depth.png"), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(np.round(frame.depth_m * 1000).astype(np.uint16), rendered)


def test_far_clutter_beyond_the_range_is_background(recorded):
    from camproj.perception.support import SupportParams, detect_depth_only

    _, dets, frame = recorded
    rgb, depth = frame.rgb.copy(), frame.depth_m.copy()
    # a saturated magenta cabinet 1.3 m away beyond the table's far right corner, 3-15 cm
    # above the table's plane, about 0.5 m from the workspace's centre
    win = (slice(40, 100), slice(440, 600))
    show = (depth[win] == 0) | (depth[win] > 1.3)
    assert show.mean() > 0.9
    rgb[win][show] = (255, 0, 255)
    depth[win][show] = 1.3
    cluttered = RGBDFrame(rgb, depth, frame.intrinsics)
    det, support = detect_depth_only(cluttered)
    assert len(det.objects) == len(dets["objects"])
    assert support.workspace_x_m[1] <= 0.35 and support.workspace_y_m[1] <= 0.35
    # the stated range is what keeps it out: with a 1 m range the cabinet is an object
    wide, _ = detect_depth_only(cluttered, sp=SupportParams(max_workspace_half_m=1.0))
    assert any(o.bbox_px[0] >= 430 and o.bbox_px[3] <= 105 for o in wide.objects)


def test_flying_pixels_are_dropped_and_surface_holes_filled():
    from camproj.perception.support import fill_surface_holes, remove_flying_pixels

    z = np.full((120, 160), 1.0, np.float32)
    z[40:80, 60:100] = 0.8  # a box face 20 cm in front
    flying = z.copy()
    flying[40:80, 59] = np.tile([0.85, 0.95], 20)  # mixed returns along its left border
    flying[20, 20] = 2.5  # a speckle
    flying[100:104, 10:14] = 0  # a lone reading in a hole stays
    flying[101, 11] = 1.0
    out = remove_flying_pixels(flying)
    assert np.all(out[40:80, 59] == 0) and out[20, 20] == 0
    assert np.array_equal(out[40:80, 60:100], z[40:80, 60:100])  # the box, its border too
    assert out[101, 11] == 1.0
    holed = z.copy()
    holed[10:20, 120:130] = 0  # inside the far surface
    holed[50:70, 95:105] = 0  # across the box's right border
    filled = fill_surface_holes(holed)
    assert np.allclose(filled[10:20, 120:130], 1.0, atol=1e-4)
    assert np.all(filled[50:70, 95:105] == 0)
