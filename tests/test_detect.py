"""Detection end to end on the simulated rig (seed Sec. 3.3, 3.4), scored by Sec. 5.2."""

import json

import numpy as np
import pytest

from camproj.cli import main
from camproj.eval.detection import score_scene, truth_dict
from camproj.perception.detect import detect
from camproj.perception.figures import detections_dict
from camproj.perception.live import capture_blanked, detect_live
from camproj.rig.protocols import RGBDFrame
from camproj.scenes import default_scene_path
from camproj.sim.rig import SimRig
from camproj.sim.scene import load_scene, parse_scene


@pytest.fixture(scope="module")
def cal(calibration):
    return calibration


@pytest.fixture(scope="module")
def default_rig():
    rig = SimRig(load_scene(default_scene_path()))
    yield rig
    rig.close()


def _score(rig, det):
    dets = detections_dict(det, "x", T_table_w=rig.truth.T_table_w())
    return score_scene(dets, truth_dict(rig.truth))


def test_default_scene_every_object_found_and_facing_the_camera(cal, default_rig):
    _, det = detect_live(default_rig, cal[0])
    s = _score(default_rig, det)
    assert s.success, s.to_dict()
    assert [o.number for o in det.objects] == [1, 2, 3, 4]
    # numbered left to right as the camera sees them
    us = [o.bbox_px[0] + o.bbox_px[2] for o in det.objects]
    assert us == sorted(us)
    for o in det.objects:
        n = cal[0].plane_w[:3]
        assert abs(o.p_pi_w @ n + cal[0].plane_w[3]) < 1e-6  # p_π on the table plane
        assert abs(o.w_w @ n) < 1e-6 and abs(np.linalg.norm(o.w_w) - 1) < 1e-9
        assert o.w_w @ (-o.p_pi_w) > 0  # w points toward the camera


def test_numbers_are_stable_on_repeated_detection(cal, default_rig):
    a = detect_live(default_rig, cal[0])[1]
    b = detect_live(default_rig, cal[0])[1]
    pa = {o.number: o.p_pi_w for o in a.objects}
    pb = {o.number: o.p_pi_w for o in b.objects}
    assert pa.keys() == pb.keys()
    assert all(np.linalg.norm(pa[k] - pb[k]) < 0.01 for k in pa)


def test_projected_patterns_are_not_taken_for_objects(cal, default_rig):
    proj = default_rig.projector
    proj.show(np.full((proj.intrinsics.height, proj.intrinsics.width), 255, np.uint8))
    frame = capture_blanked(default_rig)
    assert proj.bitmap.max() == 255  # the pattern is back on after the capture
    proj.blank()
    assert len(detect(frame, cal[0]).objects) == 4


def test_depth_holes_make_no_objects_and_no_crash(cal, default_rig):
    frame = capture_blanked(default_rig)
    depth = frame.depth_m.copy()
    depth[:, :320] = 0.0  # the left half of the depth map is missing
    det = detect(RGBDFrame(frame.rgb, depth, frame.intrinsics), cal[0])
    assert all(o.bbox_px[2] >= 300 for o in det.objects)
    none = detect(RGBDFrame(frame.rgb, np.zeros_like(depth), frame.intrinsics), cal[0])
    assert none.objects == []


def test_empty_table_gives_no_detection(cal):
    with SimRig(parse_scene({"name": "empty", "objects": []})) as rig:
        _, det = detect_live(rig, cal[0])
    assert det.objects == []


def test_detect_command_writes_the_fig3_pictures(cal, tmp_path):
    out = tmp_path / "d"
    assert main(["detect", "--out", str(out), "--calibration", str(cal[1])]) == 0
    for name in (
        "detections.json", "truth.json", "disparity_raw.png", "disparity_table_removed.png",
        "disparity_background_removed.png", "saliency.png", "saliency_thresholded.png",
        "overlay.png",
    ):  # fmt: skip
        assert (out / name).is_file(), name
    d = json.loads((out / "detections.json").read_text())
    o = d["objects"][0]
    for key in ("number", "reference_point_table", "facing_table", "reference_point_camera",
                "facing_camera", "axes_table", "extent_m", "pixels", "bbox_px"):  # fmt: skip
        assert key in o
    assert set(d["timing_ms"]) >= {"saliency", "segmentation", "frames", "total"}
    t = json.loads((out / "truth.json").read_text())
    assert len(t["objects"]) == 4 and len(t["camera_position_table"]) == 3


def test_bad_calibration_file_exits_2(tmp_path):
    bad = tmp_path / "cal.json"
    bad.write_text('{"kinect": {}}')
    assert main(["detect", "--out", str(tmp_path / "x"), "--calibration", str(bad)]) == 2
    assert not (tmp_path / "x").exists()


def test_objects_touching_in_the_image_are_separated(cal):
    """A tennis ball in front of a soda can, 3 cm apart on the table but one region in
    the image (scene 1002 of the multi study): the separation (perception/separate.py)
    gives each its own detection; the seed's regions alone merge them."""
    from camproj.perception.detect import DetectionParams
    from camproj.sim.generator import generate_scene

    scene = generate_scene(1002, kind="multi", occlusion=False)
    rig = SimRig(scene)
    try:
        frame = capture_blanked(rig)
        # the seed's regions: no separation, and no colour split (which parts these two
        # by their colours on its own: tests/test_detect_colour.py)
        merged = detect(frame, cal[0], DetectionParams(separation=None, colour_split=None))
        det = detect(frame, cal[0])
        assert len(det.objects) == len(scene.objects) > len(merged.objects)
        s = _score(rig, det)
        assert s.success, s.to_dict()
        assert not _score(rig, merged).success
    finally:
        rig.close()


def test_hull_candidates_keep_the_convex_hull():
    """detect's footprint hull from the Akl-Toussaint candidates is cv2's hull of all
    points: the same vertices in the same order (random, skewed, tied and collinear sets)."""
    import cv2

    from camproj.perception.detect import _hull_candidates

    rng = np.random.default_rng(0)
    for t in range(40):
        n = int(rng.integers(3, 5000))
        if t % 4 == 0:
            uv = rng.normal(size=(n, 2))
        elif t % 4 == 1:
            uv = rng.uniform(-1, 1, (n, 2)) @ rng.normal(size=(2, 2))
        elif t % 4 == 2:
            uv = np.round(rng.uniform(0, 0.1, (n, 2)), 3)
        else:
            uv = np.column_stack([np.linspace(0, 1, n), 2 * np.linspace(0, 1, n)])
        uv = uv.astype(np.float32)
        cand = _hull_candidates(uv)
        assert np.array_equal(cv2.convexHull(uv), cv2.convexHull(cand))
        if t % 4 == 0 and n > 1000:
            assert len(cand) < n // 2  # most interior points are dropped


def _object_on_plane(hull_xy, w_xy):
    """A detected object whose footprint is ``hull_xy`` on the plane z = -1 (the camera,
    at the origin, 1 m above it) with the seed's facing ``w_xy``."""
    from camproj.perception.detect import DetectedObject

    fp = np.column_stack([hull_xy, -np.ones(len(hull_xy))])
    w = np.array([*w_xy, 0.0]) / np.linalg.norm(w_xy)
    n = np.array([0.0, 0.0, 1.0])
    return DetectedObject(
        number=1, p_pi_w=fp.mean(axis=0), w_w=w, w_prime_w=np.cross(n, w), axes_w=np.eye(3),
        mean_w=fp.mean(axis=0), extent_m=np.zeros(3), eigenvalues_m2=np.zeros(3), pixels=500,
        bbox_px=(0, 0, 1, 1), label=1, footprint_w=fp,
    )  # fmt: skip


def test_near_square_box_faces_its_side_nearest_the_camera_and_a_blob_keeps_the_seeds_w():
    """Facing from the footprint (issue #14): a near-square box's w is its rectangle side
    nearest the camera whatever the seed's PCA w; a near-square blob (a triangle's hull fills
    half its rectangle) keeps the seed's w; box_fill_ratio above 1 treats the box as a blob."""
    from camproj.perception.detect import _facing_from_footprint

    plane = np.array([0.0, 0.0, 1.0, 1.0])  # n·X + d = height: the camera 1 m above
    a = np.radians(20.0)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * 0.03 @ R.T + [0.0, 0.5]
    pca_w = (np.cos(np.radians(-45)), np.sin(np.radians(-45)))
    o = _object_on_plane(square, pca_w)
    _facing_from_footprint(o, plane)
    # the camera lies along -y from the box; its side normals: 20° + k·90°, -70° nearest
    assert np.degrees(np.arctan2(o.w_w[1], o.w_w[0])) == pytest.approx(-70.0, abs=1.0)
    assert np.allclose(o.p_pi_w[:2], [0.0, 0.5], atol=1e-3)
    o = _object_on_plane(square, pca_w)
    _facing_from_footprint(o, plane, box_fill=1.01)
    assert np.degrees(np.arctan2(o.w_w[1], o.w_w[0])) == pytest.approx(-45.0, abs=1e-6)
    tri = np.array([[-0.03, 0.0], [0.03, 0.0], [0.0, 0.052]]) + [0.0, 0.5]
    o = _object_on_plane(tri, pca_w)
    _facing_from_footprint(o, plane)
    assert np.degrees(np.arctan2(o.w_w[1], o.w_w[0])) == pytest.approx(-45.0, abs=1e-6)


def test_small_regions_are_kept_when_dense_and_apart_from_larger_objects():
    """The footprint floor for regions under min_area_px (issue #14): a 2.5 cm square seen
    1 m away by f = 500 px holds 156 pixels where every pixel lands (0.04 cm² each); with 100
    of them (fill 0.64), 2.5 cm high and nothing near it is kept; with 10 (fill 0.06, a noise
    strand), 7 mm high (a cable) or with a larger object 1 cm away (a piece of it) it goes;
    at 150 pixels the rule is off."""
    import cv2

    from camproj.perception.detect import DetectionParams, _drop_small

    plane = np.array([0.0, 0.0, 1.0, 1.0])
    sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * 0.0125

    def obj(hull_xy, pixels, height=0.025):
        o = _object_on_plane(hull_xy, (0.0, -1.0))
        o.pixels = pixels
        o.extent_m = np.array([0.0, 0.0, height])
        o.median_height_m = 0.8 * height
        o.mean_w = np.array([*o.mean_w[:2], 1.0])  # the object 1 m in front of the camera
        o.footprint_area_m2 = float(cv2.contourArea(hull_xy.astype(np.float32)))
        return o

    p, f2 = DetectionParams(), 500.0 * 500.0
    assert [o.pixels for o in _drop_small([obj(sq, 100)], p, f2, plane)] == [100]
    assert _drop_small([obj(sq, 10)], p, f2, plane) == []
    assert _drop_small([obj(sq, 100, height=0.007)], p, f2, plane) == []
    big = obj(sq * 3 + [0.06, 0.0], 2000)  # its edge 1 cm from the small square's
    kept = _drop_small([obj(sq, 100), big], p, f2, plane)
    assert [o.pixels for o in kept] == [2000] and kept[0].number == 1
    far = obj(sq * 3 + [0.09, 0.0], 2000)  # 4 cm away
    assert len(_drop_small([obj(sq, 100), far], p, f2, plane)) == 2
    assert len(_drop_small([obj(sq, 150), big], p, f2, plane)) == 2


def test_regions_must_stand_clear_of_the_table_margin_by_the_depth_noise():
    """Every region, whatever its size (issue #20's flat cable): its points' median height
    must exceed the 7 mm table margin by sigma(z) = 1.2 mm + 1.9 mm/m² (z - 0.4)² (1.5 mm at
    0.8 m). A 7 mm cable's region, only the noise's tail above the margin (median 8 mm), goes
    at any size; a 10 mm phone (median 10 mm) stays at 0.8 m but not at 1.4 m, where the
    noise (3.1 mm) hides it as well; min_clearance_sigmas=0 turns the rule off."""
    import cv2

    from camproj.perception.detect import DetectionParams, _drop_small, stands_clear

    plane = np.array([0.0, 0.0, 1.0, 1.0])
    strip = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * [0.06, 0.004]

    def obj(median_m, z_m, pixels=400):
        o = _object_on_plane(strip, (0.0, -1.0))
        o.pixels = pixels
        o.extent_m = np.array([0.12, 0.008, median_m + 0.002])
        o.mean_w = np.array([*o.mean_w[:2], z_m])
        o.footprint_area_m2 = float(cv2.contourArea(strip.astype(np.float32)))
        o.median_height_m = median_m
        return o

    p, f2 = DetectionParams(), 500.0 * 500.0
    assert not stands_clear(obj(0.008, 0.8), p)
    assert _drop_small([obj(0.008, 0.8, pixels=5000)], p, f2, plane) == []
    assert stands_clear(obj(0.010, 0.8), p)
    assert not stands_clear(obj(0.010, 1.4), p)
    assert stands_clear(obj(0.008, 0.8), DetectionParams(min_clearance_sigmas=0.0))
