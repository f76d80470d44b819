"""Issue #20: the detector's variants, the scene families and the ablation study."""

import numpy as np
import pytest

from camproj import _core
from camproj.cli import main
from camproj.errors import SceneError
from camproj.perception.detect import (
    FEATURES,
    FULL,
    VARIANTS,
    DetectionParams,
    Variant,
    detect,
    salient_regions,
    weighted_saliency,
)
from camproj.perception.live import capture_blanked
from camproj.reference.saliency import synthetic_table_scene
from camproj.scenes import default_scene_path
from camproj.sim.families import FAMILIES, family_scene, is_distractor
from camproj.sim.rig import SimRig
from camproj.sim.rig_config import TableclothConfig
from camproj.sim.scene import load_scene, parse_scene, scene_to_dict


def test_full_recombination_is_the_kernels_saliency_and_ablations_drop_their_map():
    rgb, disp = synthetic_table_scene()
    sal, cons, w = _core.saliency(rgb, disp.astype(np.float32), weight_tau=0.5)
    again, used = weighted_saliency(cons, w, FULL)
    np.testing.assert_allclose(again, sal, atol=1e-6)
    np.testing.assert_array_equal(used, w)
    for i, f in enumerate(FEATURES):
        s, u = weighted_saliency(cons, w, VARIANTS[f"no_{f}"])
        assert u[i] == 0 and all(u[j] == w[j] for j in range(4) if j != i)
        assert np.abs(s - sal).max() > 0.01, f  # every map counts on this frame
    s, u = weighted_saliency(cons, w, VARIANTS["equal_weights"])
    np.testing.assert_array_equal(u, np.ones(4, np.float32))
    assert np.abs(s - sal).max() > 0.01
    with pytest.raises(ValueError, match="features"):
        Variant("x", features=("depth",))
    with pytest.raises(ValueError, match="weighting"):
        Variant("x", weighting="log")
    with pytest.raises(ValueError, match="saliency_gate"):
        Variant("x", saliency_gate=False, disparity_segmentation=False)


def test_region_gate_keeps_salient_regions_whole_and_drops_the_rest():
    labels = np.zeros((16, 16), np.int32)
    labels[0:8, 0:8] = 1  # a quarter of it salient
    labels[8:16, 8:16] = 2  # none of it
    labels[0:4, 12:16] = 3  # all of it
    thr = np.zeros((4, 4), bool)
    thr[0, 0] = True  # the top-left 4 x 4 of region 1
    thr[0, 3] = True
    out, n = salient_regions(labels, 3, thr, 0.25)
    assert n == 2
    np.testing.assert_array_equal(out == 1, labels == 1)  # kept whole, not cut to 4 x 4
    np.testing.assert_array_equal(out == 2, labels == 3)
    assert not out[labels == 2].any()
    assert salient_regions(labels, 3, thr, 0.3)[1] == 1


@pytest.fixture(scope="module")
def default_frame(calibration):
    with SimRig(load_scene(default_scene_path())) as rig:
        return calibration[0].undistort_frame(capture_blanked(rig))


def test_variants_differ_as_they_should_on_one_frame(calibration, default_frame):
    cal = calibration[0]
    runs = {k: detect(default_frame, cal, DetectionParams(variant=v)) for k, v in VARIANTS.items()}
    full, depth, sal_only = runs["full"], runs["depth_only"], runs["saliency_only"]
    assert len(full.objects) == 4  # the default scene's four objects
    on_objects = depth.disparity_background_removed > 0
    # depth only: every pixel with an object disparity may be in a region, saliency aside
    assert np.all(on_objects[depth.labels > 0])
    assert (depth.labels > 0).sum() >= (full.labels > 0).sum()
    # saliency only: regions reach the table (no disparity segmentation)
    assert np.any((sal_only.labels > 0) & ~on_objects)
    for f in FEATURES:
        d = runs[f"no_{f}"]
        assert d.weights[FEATURES.index(f)] == 0
        assert not np.array_equal(d.saliency, full.saliency)
    np.testing.assert_array_equal(runs["equal_weights"].weights, np.ones(4, np.float32))
    # the region gate keeps depth-only regions whole: its pixels are depth-only's
    regions = detect(default_frame, cal, DetectionParams(saliency_gate="regions"))
    assert len(regions.objects) == 4
    assert np.all(depth.labels[regions.labels > 0] > 0)


@pytest.mark.parametrize("family", FAMILIES)
def test_family_scenes_are_valid_and_deterministic(family):
    a, b = family_scene(family, 20001), family_scene(family, 20001)
    assert scene_to_dict(a) == scene_to_dict(b)
    assert parse_scene(scene_to_dict(a)) == a  # passes the scene checks
    graspable = [o for o in a.objects if not is_distractor(o)]
    assert len(graspable) >= 2
    n_flat = len(a.objects) - len(graspable)
    assert (n_flat >= 2) == (family == "distractors")
    cfg = a.rig_config()
    assert (cfg.tablecloth is not None) == (family == "tablecloth")
    assert (cfg.lighting.lamp_sigma_m > 0) == (family == "lighting")
    with pytest.raises(SceneError, match="family"):
        family_scene("plaid", 1)


def test_tablecloth_and_lamp_change_colour_not_depth():
    plain = parse_scene({"name": "p", "objects": [], "sensors": "ideal"})
    both = parse_scene(
        {
            "name": "c",
            "objects": [],
            "sensors": "ideal",
            "tablecloth": {"pattern": "checks", "period_m": 0.05, "rgba": [0.1, 0.2, 0.6, 1]},
            "lighting": {"lamp_sigma_m": 0.1, "lamp_floor": 0.2, "lamp_x_m": 0.1},
        }
    )
    assert both.rig_config().tablecloth == TableclothConfig("checks", 0.05, (0.1, 0.2, 0.6, 1.0))
    with SimRig(plain) as rig:
        f0 = rig.kinect.capture()
        rig.replace_scene(both)
        f1 = rig.kinect.capture()
    near = (f0.depth_m > 0) & (f0.depth_m < 1.0) & (f1.depth_m > 0)  # the table, not the wall
    # the cloth is flat (0.8 mm): one depth quantisation step at most, below the 7 mm
    # table margin of the detector
    assert np.abs(f1.depth_m[near] - f0.depth_m[near]).max() < 0.006
    diff = np.abs(f1.rgb.astype(int) - f0.rgb.astype(int)).sum(axis=2)
    assert (diff > 40).mean() > 0.2  # the pattern and the lamp show in colour
    with pytest.raises(SceneError, match="tablecloth.period_m"):
        parse_scene({"name": "x", "objects": [], "tablecloth": {"period_m": 0}})
    with pytest.raises(SceneError, match="lighting.lamp_floor"):
        parse_scene({"name": "x", "objects": [], "lighting": {"lamp_floor": 1.5}})


def test_ablation_study_runs_two_trials_and_reports(tmp_path, calibration, capsys):
    out = tmp_path / "abl"
    args = ["trials", "ablation", "--out", str(out), "--scenes", "1", "--workers", "1"]
    args += ["--families", "plain,distractors", "--calibration", str(calibration[1])]
    assert main(args) == 0
    assert main(["report", str(out)]) == 0
    text = (out / "report.md").read_text()
    assert "### plain" in text and "### distractors" in text
    for arm in (*VARIANTS, "trivial"):
        assert f"| {arm} | 1 |" in text
    assert "Mean weights W" in text
