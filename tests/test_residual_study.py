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
