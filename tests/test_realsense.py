"""RealSense input without a camera: the default scene's recorded frame written as a
rosbag2 ``.db3`` by librealsense's own recorder (``software_device``), read back by
``camproj detect --bag`` (depth aligned to colour by ``rs.align``, intrinsics and
depth scale from the stream) gives the PNG path's detections of the same frame."""

import json

import numpy as np
import pytest

from camproj.cli import main
from camproj.recorded.io import load_frames

rs = pytest.importorskip("pyrealsense2")  # camproj[realsense]; make installs it

from camproj.recorded import realsense  # noqa: E402


@pytest.fixture(scope="module")
def bag(recorded_default, tmp_path_factory):
    rec, _ = recorded_default
    path = tmp_path_factory.mktemp("bag") / "default.db3"
    realsense.write_recording(path, [load_frames(rec)[0][1]])
    return path


def test_the_recording_reads_back_as_the_frame(recorded_default, bag):
    rec, _ = recorded_default
    frame = load_frames(rec)[0][1]
    back = realsense.read_bag(bag)
    assert len(back) == 1
    b = back[0]
    assert np.array_equal(b.rgb, frame.rgb)  # colour is the reference: never resampled
    # intrinsics from the stream (librealsense keeps float32)
    for k in ("fx", "fy", "cx", "cy"):
        assert abs(getattr(b.intrinsics, k) - getattr(frame.intrinsics, k)) < 1e-4
    assert (b.intrinsics.width, b.intrinsics.height) == (frame.intrinsics.width,
                                                         frame.intrinsics.height)  # fmt: skip
    # depth from z16 and the stream's depth scale, through rs.align onto the same camera:
    # align reprojects each depth pixel with rounding, so a few take a neighbour's value
    # (measured: 1.3 %) and some are left holes (2.6 %); none gets a value from elsewhere
    both = (b.depth_m > 0) & (frame.depth_m > 0)
    exact = b.depth_m[both] == frame.depth_m[both]
    assert exact.mean() > 0.98, exact.mean()
    near = np.min([np.abs(np.roll(frame.depth_m, (dy, dx), (0, 1)) - b.depth_m)
                   for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)  # fmt: skip
    assert (near[both] == 0).all()
    lost = ((b.depth_m == 0) & (frame.depth_m > 0)).sum()
    assert lost < 0.035 * frame.depth_m.size, lost


def test_detect_bag_gives_the_png_paths_detections(recorded_default, bag, tmp_path):
    rec, _ = recorded_default
    assert main(["detect", "--frames", str(rec), "--out", str(tmp_path / "png")]) == 0
    assert main(["detect", "--bag", str(bag), "--out", str(tmp_path / "bag")]) == 0
    want = json.loads((tmp_path / "png" / "0000" / "detections.json").read_text())["objects"]
    got = json.loads((tmp_path / "bag" / "detections.json").read_text())["objects"]
    assert len(want) == len(got) == 4
    for a, b in zip(want, got):
        assert a["number"] == b["number"] and a["truncated"] == b["truncated"]
        assert abs(a["pixels"] - b["pixels"]) <= 0.01 * a["pixels"], (a["pixels"], b["pixels"])
        assert np.allclose(a["reference_point_camera"], b["reference_point_camera"], atol=1e-3)
        assert np.allclose(a["extent_m"], b["extent_m"], atol=2e-3)


def test_bad_bag_inputs_exit_2(tmp_path, capsys):
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag")
    for args, field in ((["--bag", str(tmp_path / "missing.db3")], "--bag"),
                        (["--bag", str(junk)], "--bag"), (["--serial", "123"], "--serial"),
                        (["--bag", str(junk), "--count", "0"], "--count")):  # fmt: skip
        assert main(["detect", *args, "--out", str(tmp_path / "o")]) == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("camproj detect: error: "), err
        assert f"{field}: " in err[0], (field, err)
    if len(rs.context().query_devices()) == 0:  # no camera here: one line, nothing written
        assert main(["detect", "--realsense", "--out", str(tmp_path / "o")]) == 2
        assert "--realsense: no RealSense camera connected" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    with pytest.raises(Exception, match=r"\.db3"):
        realsense.write_recording(tmp_path / "x.bag", [])
