"""The Sec. 5.2 criterion, made exact: matching, facing side, false positives."""

import numpy as np

from camproj.eval.detection import score_scene

CAM = [0.0, -0.72, 0.52]


def rect(cx, cy, lx, ly, yaw_deg=0.0):
    a = np.radians(yaw_deg)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    c = np.array([[-lx, -ly], [lx, -ly], [lx, ly], [-lx, ly]]) / 2
    return (c @ R.T + [cx, cy]).tolist()


def circle(cx, cy, r):
    t = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    return np.column_stack([cx + r * np.cos(t), cy + r * np.sin(t)]).tolist()


def det(number, p, w):
    return {"number": number, "reference_point_table": [*p, 0.0], "facing_table": [*w, 0.0]}


def truth(*footprints):
    objs = [{"index": i, "footprint_table": fp} for i, fp in enumerate(footprints)]
    return {"camera_position_table": CAM, "objects": objs}


def test_elongated_box_facing_the_camera_side():
    t = truth(rect(0.0, 0.0, 0.12, 0.05))  # long side along x; camera at -y
    ok = score_scene({"objects": [det(1, (0.01, 0.0), (0.0, -1.0))]}, t)
    assert ok.success and ok.objects[0].facing_error_deg < 0.01
    tilted = score_scene({"objects": [det(1, (0.0, 0.0), (np.sin(0.4), -np.cos(0.4)))]}, t)
    assert tilted.success  # 23 degrees off: within 25
    off = score_scene({"objects": [det(1, (0.0, 0.0), (1.0, -0.3))]}, t)
    assert not off.success and "facing" in off.objects[0].reason


def test_two_sides_nearly_equally_facing_either_counts():
    # a box at 45 degrees right in front of the camera: two sides face it equally
    t = truth(rect(0.0, 0.0, 0.12, 0.05, yaw_deg=45))
    for w in [
        (np.cos(np.radians(-45)), np.sin(np.radians(-45))),
        (-np.cos(np.radians(45)), -np.sin(np.radians(45))),
    ]:
        assert score_scene({"objects": [det(1, (0.0, 0.0), w)]}, t).success


def test_symmetric_footprint_needs_only_the_camera_half_plane():
    t = truth(circle(0.1, 0.05, 0.03))
    to_cam = np.subtract(CAM[:2], [0.1, 0.05])
    side = np.array([-to_cam[1], to_cam[0]]) + 0.1 * to_cam  # nearly sideways, still toward
    assert score_scene({"objects": [det(1, (0.1, 0.05), side)]}, t).success
    assert not score_scene({"objects": [det(1, (0.1, 0.05), -to_cam)]}, t).success


def test_position_inside_footprint_or_within_3cm_of_its_centre():
    t = truth(rect(0.0, 0.0, 0.20, 0.02))
    # inside the long thin footprint but 9 cm from its centre: still a match
    assert score_scene({"objects": [det(1, (0.09, 0.0), (0, -1))]}, t).success
    # outside it, 2.5 cm from the centre: a match
    t2 = truth(rect(0.0, 0.0, 0.03, 0.03))
    assert score_scene({"objects": [det(1, (0.0, -0.025), (0, -1))]}, t2).success
    # outside, 4 cm away: a miss and a false positive
    s = score_scene({"objects": [det(1, (0.0, -0.04), (0, -1))]}, t2)
    assert not s.success and s.objects[0].reason == "missed" and s.false_positives == [1]


def test_split_object_and_false_positive():
    t = truth(rect(0.0, 0.0, 0.12, 0.05), circle(0.15, 0.0, 0.03))
    dets = [
        det(1, (-0.02, 0.0), (0, -1)),
        det(2, (0.02, 0.0), (0, -1)),
        det(3, (-0.2, 0.1), (0, -1)),
    ]
    s = score_scene({"objects": dets}, t)
    assert s.objects[0].reason == "split into 2 detections"
    assert s.objects[1].reason == "missed"
    assert s.false_positives == [3] and s.detected == 0


def test_empty_scene_without_detections_succeeds():
    assert score_scene({"objects": []}, truth()).success
