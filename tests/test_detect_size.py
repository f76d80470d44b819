"""The detector's smallest object, in square centimetres on the table (issue #14)."""

from dataclasses import replace

from test_baselines import scene

from camproj.perception.detect import DetectionParams, detect


def frame_with_a_crumb():
    frame, table = scene([(0.05, 0.02, 0.10, 0.05, 0.06), (-0.12, -0.05, 0.014, 0.014, 0.04)])
    rgb = frame.rgb.copy()
    rgb[frame.depth_m < 0.79] = (200, 30, 30)  # both red on grey: salient
    return replace(frame, rgb=rgb), table


def test_a_footprint_below_the_area_is_dropped_and_the_rest_renumbered():
    frame, table = frame_with_a_crumb()
    every = detect(frame, table, DetectionParams(min_area_px=20, min_footprint_cm2=0.0))
    areas = sorted(o.footprint_area_m2 * 1e4 for o in every.objects)
    assert len(areas) == 2 and 1.0 < areas[0] < 2.5 and 45 < areas[1] < 52
    kept = detect(frame, table, DetectionParams(min_area_px=20, min_footprint_cm2=3.0))
    assert [o.number for o in kept.objects] == [1]
    assert abs(kept.objects[0].footprint_area_m2 * 1e4 - areas[1]) < 1e-6
