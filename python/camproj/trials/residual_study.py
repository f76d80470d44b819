"""``camproj trials residual``: the servo's residual against the colour cameras' noise.

The seed (Sec. 5.3, Fig. 19 b) ends SIPVS at a final image error of about 5 px and puts
the residual down to image noise. This study measures that claim on the realistic rig:
the grasp of :mod:`camproj.trials.grasp_study` (detect, number, pick the lowest-numbered
detection, servo, grasp, deliver, graded against the simulator's truth) repeated with
both colour cameras' shot and read noise standard deviation scaled by each of
``--noise-levels`` (default 0, 1, 2, 4 × the documented cameras of ``docs/rig.md``; the
rig file's ``colour_noise_scale``, :meth:`camproj.sim.sensors.SensorModel.with_colour_noise`),
per controller. Everything else stays realistic: exposure and white-balance drift, lens
distortion, the wrist camera's motion blur and latency, the arm's joint offsets, lag and
encoder noise, the projector's optics. The calibrations (the folder's system
calibration, the rig's hand–eye calibration) are made once at the default noise, as on a
real rig, so a level changes the servo's images and the detection's, not the setup.

Scenes: ``generate_scene(RESIDUAL_SEED0 + 100 * seed + i)``, ``i < --scenes``
(multi-object, no occlusion), disjoint from every tuning seed (docs/parameters.md).
Each trial row's ``result`` is ``grasp.json``'s dict; the report's table and plot are
:func:`residual_md` and :func:`residual_plot`.

References
----------
The seed, ``/work/shared/seeds/000_5f5e1c019110e6f8.txt``, Sec. 5.3 (Fig. 19 b: the final
image error of SIPVS and its attribution to noise).
EMVA Standard 1288, Release 3.1 (2016), Sec. 2: the shot + read noise model scaled here.
"""

from __future__ import annotations

import numpy as np

from camproj.errors import InputError
from camproj.sim.generator import generate_scene
from camproj.sim.scene import parse_scene, scene_to_dict
from camproj.sim.sensors import IDEAL_COMPONENTS
from camproj.trials.grasp_study import CONTROLLERS, _hand_eye, grasp_on_rig
from camproj.trials.runner import Study, TrialSpec, WorkerState, study_context

NOISE_LEVELS = (0.0, 1.0, 2.0, 4.0)  # the 0x, 1x, 2x, 4x the default noise
RESIDUAL_SEED0 = 13500  # generator seeds 13500 + 100 * seed + i (docs/parameters.md)


def residual_plan(
    scenes: int = 3, levels: tuple = NOISE_LEVELS, controllers: tuple = CONTROLLERS,
    seed: int = 0, starts: tuple = ("ready",), hard_starts: int = 1,
) -> list[TrialSpec]:  # fmt: skip
    """The trials: scene × level × start × controller (scene outermost, so that a study
    stopped early has every level of its first scenes; a level change rebuilds the
    worker's rig, its devices holding their noise models)."""
    if any(not (np.isfinite(x) and x >= 0) for x in levels) or not levels:
        raise InputError("--noise-levels", f"expected numbers >= 0, got {list(levels)}")
    specs = []
    for i in range(scenes):
        scene = generate_scene(RESIDUAL_SEED0 + 100 * seed + i, kind="multi")
        for level in levels:
            for mode in starts:
                for k in range(1 if mode == "ready" else hard_starts):
                    for c in controllers:
                        spec = {"scene": scene_to_dict(scene), "colour_noise_scale": float(level),
                                "start": mode, "start_seed": 0 if mode == "ready" else 100 * i + k,
                                "controller": c}  # fmt: skip
                        key = f"{scene.name}-noise{level:g}-{mode}{k}-{c}"
                        specs.append(TrialSpec(key, int(scene.seed), k, spec))
    return specs


# components whose switch changes what the hand–eye calibration sees (a static arm pose,
# a settled image): the hand–eye is made again on that rig, as for the ideal rig
HAND_EYE_COMPONENTS = ("wrist_distortion", "joint_offsets", "encoder_noise")


def component_plan(scenes: int = 3, components: tuple = IDEAL_COMPONENTS,
                   controllers: tuple = ("sipvs",), seed: int = 0) -> list[TrialSpec]:  # fmt: skip
    """The one-at-a-time trials (``--ideal-components``): per scene, the realistic rig
    (``none``) and the rig with each of ``components`` made ideal
    (:meth:`camproj.sim.sensors.SensorModel.with_ideal`), the colour noise at the
    default; same scenes as :func:`residual_plan`."""
    bad = [c for c in components if c not in IDEAL_COMPONENTS]
    if bad or not components:
        want = list(IDEAL_COMPONENTS)
        raise InputError("--ideal-components", f"expected some of {want}, got {list(components)}")
    specs = []
    for i in range(scenes):
        scene = generate_scene(RESIDUAL_SEED0 + 100 * seed + i, kind="multi")
        for comp in ("none", *components):
            for c in controllers:
                spec = {"scene": scene_to_dict(scene), "colour_noise_scale": 1.0,
                        "ideal_components": [] if comp == "none" else [comp],
                        "start": "ready", "start_seed": 0, "controller": c}  # fmt: skip
                specs.append(TrialSpec(f"{scene.name}-ideal-{comp}-{c}", int(scene.seed), 0, spec))
    return specs


def residual_trial(state: WorkerState, spec: TrialSpec) -> dict:
    """One grasp on the rig whose colour noise is ``spec["colour_noise_scale"]`` × the
    default and whose ``spec["ideal_components"]`` (if any) are ideal; the hand–eye
    calibration is the default rig's (see the module docstring), or, where a component
    of :data:`HAND_EYE_COMPONENTS` is switched, made on the switched rig."""
    from camproj.app.setup import hand_eye_cached

    base = parse_scene(spec.spec["scene"])
    comps = list(spec.spec.get("ideal_components", []))
    rig = {"colour_noise_scale": spec.spec["colour_noise_scale"]}
    if comps:
        rig["ideal_components"] = comps
    noisy = parse_scene({**spec.spec["scene"], **rig})
    if any(c in HAND_EYE_COMPONENTS for c in comps):
        he = hand_eye_cached(noisy, state.calibration, sensors=state.context.get("sensors"))
    else:
        he = _hand_eye(state, base)
    return grasp_on_rig(state, state.rig_for(noisy, int(base.seed)), he, spec)


def residual_study(calibration: object, scenes: int = 3, levels: tuple = NOISE_LEVELS,
                   controllers: tuple = CONTROLLERS, seed: int = 0, starts: tuple = ("ready",),
                   hard_starts: int = 1, sensors: str = "realistic",
                   components: tuple = ()) -> Study:  # fmt: skip
    if sensors != "realistic":
        raise InputError("--sensors", "the residual study scales the realistic cameras' noise")
    if components:  # the one-at-a-time switch instead of the noise levels
        plan = component_plan(scenes, tuple(components), controllers, seed)
        return Study("residual", plan, residual_trial, study_context(calibration))
    plan = residual_plan(scenes, levels, controllers, seed, starts, hard_starts)
    return Study("residual", plan, residual_trial, study_context(calibration))


# the figures per (controller, level): (label, result key, scale to the unit)
MEASURES = (
    ("final image error (px)", "final_image_error_px", 1.0),
    ("servo translation error (mm)", "final_translation_error_m", 1e3),
    ("servo rotation error (deg)", "final_rotation_error_deg", 1.0),
    ("true grasp error (mm)", "true_grasp_translation_error_m", 1e3),
)


def residual_summary(rows: list[dict]) -> dict:
    """Per controller and noise level: trials, successes, converged, and each of
    :data:`MEASURES` over the trials that have it (values, for medians and bands)."""
    out: dict = {}
    for r in rows:
        c = r["spec"].get("controller")
        lv = float(r["spec"].get("colour_noise_scale", 1.0))
        if "ideal_components" in r["spec"]:  # the one-at-a-time study: by component
            lv = ",".join(r["spec"]["ideal_components"]) or "none"
        g = out.setdefault(c, {}).setdefault(lv, {"trials": 0, "success": 0, "converged": 0,
                                                  **{k: [] for _, k, _ in MEASURES}})  # fmt: skip
        g["trials"] += 1
        g["success"] += bool(r["success"])
        g["converged"] += bool(r["result"].get("converged"))
        for _, k, scale in MEASURES:
            v = r["result"].get(k)
            if v is not None:
                g[k].append(scale * float(v))
    return out


def _mp(v: list) -> str:
    return "–" if not v else f"{np.percentile(v, 50):.2f} / {np.percentile(v, 90):.2f}"


def residual_md(rows: list[dict]) -> list[str]:
    """The report's table: per controller and noise level, success, within the goal
    bounds, and the medians / 90th percentiles of :data:`MEASURES`."""
    s = residual_summary(rows)
    lines = [
        "| controller | colour noise × default | trials | success | within bounds | "
        + " | ".join(f"{label} median / p90" for label, _, _ in MEASURES)
        + " |",
        "|---|---|---|---|---|" + "---|" * len(MEASURES),
    ]
    for c in [c for c in CONTROLLERS if c in s]:
        for lv in sorted(s[c], key=lambda x: (isinstance(x, str), str(x) if x != "none" else "")):
            g = s[c][lv]
            name = f"{lv:g}" if not isinstance(lv, str) else f"1, ideal: {lv}"
            lines.append(
                f"| {c} | {name} | {g['trials']} | {g['success']}/{g['trials']} "
                f"| {g['converged']}/{g['trials']} | "
                + " | ".join(_mp(g[k]) for _, k, _ in MEASURES)
                + " |"
            )
    lines += [
        "",
        "Noise: both colour cameras' shot + read noise σ times the level (1: the "
        "documented cameras, 2.6 DN Kinect / 3.1 DN wrist at mid-grey; docs/rig.md); "
        "every other model realistic. Servo columns: the camera against the servo's own "
        "goal; true grasp: the tool against the true object when the fingers close.",
    ]
    return lines


def residual_plot(folder: object, rows: list[dict]) -> list[str]:
    """One panel per measure: median (line) and 10–90 % band (bars) against the noise
    level, one line per controller. Returns the plot's path relative to the report."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = residual_summary(rows)
    # the noise levels only (the one-at-a-time study's components are the table's)
    s = {c: {x: g for x, g in v.items() if not isinstance(x, str)} for c, v in s.items()}
    s = {c: v for c, v in s.items() if v}
    if not s:
        return []
    fig, axes = plt.subplots(1, len(MEASURES), figsize=(4.0 * len(MEASURES), 3.4))
    for ax, (label, k, _) in zip(axes, MEASURES):
        for j, c in enumerate(c for c in CONTROLLERS if c in s):
            lv = [x for x in sorted(s[c]) if s[c][x][k]]
            if not lv:
                continue
            lo, med, hi = np.array([np.percentile(s[c][x][k], [10, 50, 90]) for x in lv]).T
            x = np.array(lv) + 0.06 * (j - 1)  # side by side
            ax.errorbar(x, med, yerr=[med - lo, hi - med], marker="o", capsize=3, label=c)
        ax.set_xlabel("colour noise (× default)")
        ax.set_ylabel(label)
        ax.set_xticks(sorted({x for c in s for x in s[c]}))
        ax.set_ylim(0, 1.15 * ax.get_ylim()[1])  # from zero, the top points not on the frame
    axes[0].legend()
    fig.suptitle("residual against colour noise (median, 10–90 % band)")
    fig.tight_layout()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fig.savefig(folder / "residual_vs_noise.png", dpi=90)
    plt.close(fig)
    return ["plots/residual_vs_noise.png"]
