"""The stricter criterion of issue #14: each bound tried on both of its sides."""

import numpy as np
from test_evaluate import CAM, circle, rect, truth

from camproj.eval.detection import is_round, polygon_centroid, score_scene, score_scene_strict


def det(number, p, w, shown=True):
    return {
        "number": number,
        "reference_point_table": [*p, 0.0],
        "facing_table": [*w, 0.0],
        "pattern_shown": shown,
    }


def unit(deg):
    return (np.cos(np.radians(deg)), np.sin(np.radians(deg)))


def strict(dets, t):
    return score_scene_strict({"objects": dets}, t)


def test_a_detection_without_its_pattern_fails():
    t = truth(rect(0.0, 0.0, 0.12, 0.05))
    assert strict([det(1, (0.0, 0.0), (0, -1))], t).success
    s = strict([det(1, (0.0, 0.0), (0, -1), shown=False)], t)
    assert not s.success and s.objects[0].reason == "missed" and not s.false_positives
    # the lenient criterion does not look at the pattern
    assert score_scene({"objects": [det(1, (0.0, 0.0), (0, -1), shown=False)]}, t).success


def test_position_within_2cm_of_the_centre():
    t = truth(rect(0.0, 0.0, 0.05, 0.05))  # shrunk by half: 2.5 cm square, corners at 1.77 cm
    assert strict([det(1, (0.0, -0.019), (0, -1))], t).success  # 1.9 cm: inside 2 cm
    s = strict([det(1, (0.0, -0.021), (0, -1))], t)  # 2.1 cm, outside the core too
    assert not s.success and "off centre" in s.objects[0].reason
    # the lenient criterion accepts anywhere on the footprint
    assert score_scene({"objects": [det(1, (0.0, -0.021), (0, -1))]}, t).success


def test_position_inside_the_half_footprint():
    t = truth(rect(0.0, 0.0, 0.20, 0.04))  # core: 0.10 x 0.02
    assert strict([det(1, (0.045, 0.0), (0, -1))], t).success  # 4.5 cm out, in the core
    s = strict([det(1, (0.055, 0.0), (0, -1))], t)  # 5.5 cm: beyond the core
    assert not s.success and "off centre" in s.objects[0].reason


def test_square_box_needs_a_side_normal_not_just_the_half_plane():
    t = truth(rect(0.0, 0.0, 0.06, 0.06))  # camera at -y: the -y side faces it
    assert strict([det(1, (0.0, 0.0), unit(-90 + 24))], t).success
    s = strict([det(1, (0.0, 0.0), unit(-90 + 27))], t)
    assert not s.success and "facing" in s.objects[0].reason
    # the lenient criterion takes any w toward the camera for a square footprint
    assert score_scene({"objects": [det(1, (0.0, 0.0), unit(-90 + 60))]}, t).success
    assert not strict([det(1, (0.0, 0.0), unit(-90 + 60))], t).success


def test_square_at_45_degrees_either_side():
    t = truth(rect(0.0, 0.0, 0.06, 0.06, yaw_deg=45))  # a corner toward the camera
    assert strict([det(1, (0.0, 0.0), unit(-45))], t).success
    assert strict([det(1, (0.0, 0.0), unit(-135))], t).success
    assert not strict([det(1, (0.0, 0.0), unit(-90))], t).success  # 45 off both


def test_round_object_within_30_degrees_of_the_camera():
    c = (0.1, 0.05)
    t = truth(circle(*c, 0.03))
    to_cam = np.degrees(np.arctan2(CAM[1] - c[1], CAM[0] - c[0]))
    assert strict([det(1, c, unit(to_cam + 29))], t).success
    s = strict([det(1, c, unit(to_cam - 31))], t)
    assert not s.success and "facing" in s.objects[0].reason


def test_roundness_from_shape_or_hull():
    assert is_round({"footprint_table": circle(0, 0, 0.03)})
    assert not is_round({"footprint_table": rect(0, 0, 0.05, 0.05)})
    assert is_round({"shape": "sphere", "footprint_table": rect(0, 0, 0.05, 0.05)})
    assert is_round({"shape": "cylinder", "lying": False, "footprint_table": rect(0, 0, 1, 1)})
    assert not is_round({"shape": "cylinder", "lying": True, "footprint_table": rect(0, 0, 1, 1)})


def test_split_and_false_positive_count_shown_patterns_only():
    t = truth(rect(0.0, 0.0, 0.12, 0.05))
    two = [det(1, (-0.02, 0.0), (0, -1)), det(2, (0.03, 0.0), (0, -1))]
    assert strict(two, t).objects[0].reason == "split into 2 detections"
    # the fragment's pattern not shown: no split
    assert strict([two[0], {**two[1], "pattern_shown": False}], t).success
    s = strict([det(1, (0.0, 0.0), (0, -1)), det(2, (0.3, 0.2), (0, -1))], t)
    assert s.objects[0].detected and s.false_positives == [2] and not s.success


def test_centroid_of_a_polygon():
    # a square's corners and many points inside near one side: the hull's centroid is
    # the square's centre, the points' mean is not
    inner = np.column_stack([np.full(20, 0.09), np.linspace(0.01, 0.09, 20)])
    pts = np.vstack([[[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]], inner])
    assert np.allclose(polygon_centroid(pts), [0.05, 0.05], atol=1e-6)
    assert pts.mean(axis=0)[0] > 0.07
