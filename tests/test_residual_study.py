"""The residual study's plan, its refusal of ideal sensors, its table and plot
(camproj.trials.residual_study); the trials themselves are the study, not a test."""

import pytest

from camproj.errors import InputError
from camproj.sim.scene import parse_scene
from camproj.trials.residual_study import (
    NOISE_LEVELS,
    RESIDUAL_SEED0,
    residual_md,
    residual_plan,
    residual_plot,
)
from camproj.trials.studies import Options, plan_study


def test_plan_crosses_scenes_levels_and_controllers_on_its_own_seeds():
    specs = residual_plan(scenes=2, seed=1)
    assert len(specs) == 2 * len(NOISE_LEVELS) * 3
    assert len({s.key for s in specs}) == len(specs)
    assert {s.scene_seed for s in specs} == {RESIDUAL_SEED0 + 100, RESIDUAL_SEED0 + 101}
    assert sorted({s.spec["colour_noise_scale"] for s in specs}) == [0.0, 1.0, 2.0, 4.0]
    # the spec's scene is the default rig's (the calibrations'); the level rides beside it
    assert "colour_noise_scale" not in specs[0].spec["scene"]
    parse_scene(specs[0].spec["scene"])
    # scene outermost: the first scene has every level before the second begins
    first = [s.spec["colour_noise_scale"] for s in specs[:12]]
    assert sorted(set(first)) == [0.0, 1.0, 2.0, 4.0]


def test_named_study_takes_levels_and_refuses_ideal_and_bad_levels():
    study = plan_study("residual", Options(scenes=1, noise_levels=(0.0, 3.0)))
    assert study.name == "residual" and len(study.specs) == 2 * 3
    with pytest.raises(InputError, match="--sensors"):
        plan_study("residual", Options(scenes=1, sensors="ideal"))
    with pytest.raises(InputError, match="--noise-levels"):
        plan_study("residual", Options(scenes=1, noise_levels=(-1.0,)))


def _row(c, level, px, ok=True):
    res = {"final_image_error_px": px, "final_translation_error_m": px / 1000,
           "final_rotation_error_deg": 0.1 * px, "converged": ok,
           "true_grasp_translation_error_m": None if not ok else 0.002}  # fmt: skip
    return {"spec": {"controller": c, "colour_noise_scale": level}, "result": res,
            "success": ok}  # fmt: skip


def test_table_and_plot_show_each_controller_and_level(tmp_path):
    rows = [_row("sipvs", 0.0, 0.5), _row("sipvs", 0.0, 1.5), _row("sipvs", 4.0, 3.0, False),
            _row("pbvs", 1.0, 2.0)]  # fmt: skip
    md = "\n".join(residual_md(rows))
    assert "| sipvs | 0 | 2 | 2/2 | 2/2 | 1.00 / 1.40 |" in md
    assert "| sipvs | 4 | 1 | 0/1 | 0/1 | 3.00 / 3.00 |" in md
    assert "| pbvs | 1 | 1 |" in md and "ibvs" not in md.split("Noise:")[0]
    paths = residual_plot(tmp_path / "plots", rows)
    assert paths == ["plots/residual_vs_noise.png"]
    assert (tmp_path / paths[0]).stat().st_size > 1000


def test_a_worker_rebuilds_its_rig_for_another_noise_level():
    from camproj.trials.runner import WorkerState

    quiet = parse_scene({"name": "e", "seed": 1, "objects": [], "colour_noise_scale": 0})
    loud = parse_scene({"name": "e", "seed": 1, "objects": [], "colour_noise_scale": 3})
    state = WorkerState({"sensors": "realistic"})
    try:
        rig = state.rig_for(quiet, 1)
        with pytest.raises(ValueError, match="differs"):
            rig.world.replace_scene(loud, loud.rig_config())  # the devices hold their models
        rig2 = state.rig_for(loud, 1)
        assert rig2 is not rig
        assert rig2.world.rig.sensor_model.wrist.read_noise_dn == pytest.approx(3 * 1.5)
        assert state.rig_for(loud, 2) is rig2  # same level: reused
    finally:
        state.close()


def test_component_plan_switches_one_model_at_a_time_beside_the_realistic_rig():
    from camproj.sim.sensors import IDEAL_COMPONENTS
    from camproj.trials.residual_study import component_plan

    specs = component_plan(scenes=2, components=("latency", "joint_lag"), seed=1)
    assert [s.spec["ideal_components"] for s in specs[:3]] == [[], ["latency"], ["joint_lag"]]
    assert len(specs) == 2 * 3 and len({s.key for s in specs}) == 6
    assert {s.scene_seed for s in specs} == {RESIDUAL_SEED0 + 100, RESIDUAL_SEED0 + 101}
    assert all(s.spec["colour_noise_scale"] == 1.0 for s in specs)
    study = plan_study("residual", Options(scenes=1, controllers=("sipvs",),
                                           ideal_components=IDEAL_COMPONENTS))  # fmt: skip
    assert len(study.specs) == 1 + len(IDEAL_COMPONENTS)
    with pytest.raises(InputError, match="--ideal-components"):
        component_plan(scenes=1, components=("gravity",))
    rows = [{"spec": s.spec, "result": {"final_image_error_px": 1.0 + i, "converged": True},
             "success": True} for i, s in enumerate(specs[:3])]  # fmt: skip
    md = "\n".join(residual_md(rows))
    assert "| sipvs | 1, ideal: none | 1 | 1/1 | 1/1 | 1.00 / 1.00 |" in md
    assert "| sipvs | 1, ideal: latency | 1 | 1/1 | 1/1 | 2.00 / 2.00 |" in md


def test_with_ideal_makes_only_the_named_model_ideal():
    from dataclasses import fields

    from camproj.errors import SceneError
    from camproj.sim.sensors import IDEAL_COMPONENTS, SensorModel

    base = SensorModel()
    changed = {
        "latency": {("wrist", "latency_s")},
        "motion_blur": {("wrist", "exposure_s")},
        "wrist_distortion": {("wrist", "distortion")},
        "joint_lag": {("arm", k) for k in ("lag_s", "max_acceleration_rad_s2", "max_jerk_rad_s3")},
        "joint_offsets": {("arm", "offset_max_deg")},
        "encoder_noise": {("arm", "encoder_noise_rad")},
    }
    assert set(changed) == set(IDEAL_COMPONENTS)
    for comp, want in changed.items():
        m = base.with_ideal([comp])
        diff = set()
        for part in fields(base):
            a, b = getattr(base, part.name), getattr(m, part.name)
            diff |= {(part.name, f.name) for f in fields(a)
                     if getattr(a, f.name) != getattr(b, f.name)}  # fmt: skip
        assert diff == want, comp
    assert base.with_ideal(["wrist_distortion"]).wrist.distortion.is_zero
    assert base.with_ideal(["joint_offsets"]).arm.joint_offsets_rad(0).max() == 0.0
    cfg = parse_scene({"name": "e", "objects": [], "ideal_components": ["latency"]}).rig_config()
    assert cfg.sensor_model.wrist.latency_s == 0.0
    with pytest.raises(SceneError, match="ideal_components"):
        parse_scene({"name": "e", "objects": [], "ideal_components": ["gravity"]}).rig_config()
    with pytest.raises(SceneError, match="ideal_components"):
        parse_scene({"name": "e", "objects": [], "ideal_components": "latency"}).rig_config()
