"""``camproj report DIR``: the tables and plots of the studies in ``DIR/trials.db``.

Writes ``DIR/report.md`` (per study: our figures beside the seed's — single objects
93.6 %; Table I: 90.5 % without occlusion, 82.4 % with, 86.5 % in all; 3.1 % of scenes
with overlapping patterns — the failure reasons, the throughput in trials per second)
and PNG plots under ``DIR/plots`` drawn with matplotlib (Agg backend): success by object
and by pose, distributions of the position and facing errors of the matched
detections. The failures' pictures (``DIR/gallery``, written as the trials ran) are
linked from the report. Success counts objects, as the seed does (an object is a success
when :func:`camproj.eval.detection.score_scene` says it is detected).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from camproj.trials.store import load_runs, load_trials

SEED_SINGLE = 0.936
SEED_TABLE_I = {"no_occlusion": 0.905, "with_occlusion": 0.824, "all": 0.865}
SEED_OVERLAP = 0.031
TITLES = {"single": "Single objects", "multi": "Multiple objects", "patterns": "Patterns",
          "grasp": "Grasping (SIPVS against IBVS and PBVS)",
          "coersu-recognition": "COERSU recognition (seed 002, Sec. 3.2)",
          "coersu-pose": "COERSU yaw of the elongated objects (seed 002, Sec. 3.6)",
          "coersu-pick": "COERSU pick and verification (seed 002, Secs. 3.3-3.7)",
          "g2f-stereo": "g2f stereo depth, mismatches, voting, decomposition (seed 003)",
          "g2f-recognition": "g2f recognition: vocabulary tree against flat BoW (seed 003)",
          "residual": "The servo's residual against colour noise"}  # fmt: skip
GALLERY_SHOWN = 8


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def block(rows: list[dict]) -> dict:
    """Objects tested and detected over ``rows`` of a detection study."""
    tested = sum(r["result"].get("n_objects", 0) for r in rows)
    ok = sum(r["result"].get("detected", 0) for r in rows)
    return {
        "trials": len(rows),
        "objects_tested": tested,
        "objects_detected": ok,
        "rate": ok / tested if tested else None,
        "false_positives": sum(r["result"].get("false_positives", 0) for r in rows),
        "trials_fully_right": sum(r["success"] for r in rows),
    }


def _group(rows: list[dict], key: Callable[[dict], object]) -> dict:
    out: dict = {}
    for r in rows:
        out.setdefault(key(r), []).append(r)
    return out


def throughput(runs: list[dict], study: str) -> dict:
    """Trials run and wall time over the study's runs (a resumed study has several)."""
    sel = [r for r in runs if r["study"] == study and r["trials_done"] and r["finished_at"]]
    n = sum(r["trials_done"] for r in sel)
    wall = sum(r["finished_at"] - r["started_at"] for r in sel)
    return {
        "runs": len(sel),
        "trials_run": n,
        "wall_s": round(wall, 1),
        "trials_per_s": round(n / wall, 3) if wall > 0 else None,
        "backends": sorted({f"{r['backend']} ×{r['workers']}" for r in sel}),
    }


def failure_reasons(rows: list[dict]) -> dict[str, int]:
    """Counts of why objects were missed (and of trials that raised)."""
    reasons: dict[str, int] = {}
    for r in rows:
        if (r["failure_reason"] or "").startswith("error:"):
            key = r["failure_reason"].split(":")[1].strip()
            reasons[f"error {key}"] = reasons.get(f"error {key}", 0) + 1
        for o in r["scores"]:
            if not o.get("detected", True):
                key = (o.get("reason") or "?").split(" by ")[0]
                reasons[key] = reasons.get(key, 0) + 1
    return dict(sorted(reasons.items(), key=lambda kv: -kv[1]))


def detection_summary(study: str, rows: list[dict], runs: list[dict]) -> dict:
    s = {"study": study, "all": block(rows), "throughput": throughput(runs, study)}
    if study == "multi":
        s["no_occlusion"] = block([r for r in rows if r["result"].get("occlusion") is False])
        s["with_occlusion"] = block([r for r in rows if r["result"].get("occlusion") is True])
        overl = [r["result"].get("overlapping_pairs", 0) for r in rows]
        s["trials_with_overlap"] = sum(v > 0 for v in overl)
        s["overlap_rate"] = s["trials_with_overlap"] / len(rows) if rows else None
        s["overlapping_pairs"] = sum(overl)
    if study == "single":
        s["by_object"] = {
            k: block(v) for k, v in _group(rows, lambda r: r["spec"]["object"]).items()
        }
        s["by_pose"] = {
            k: block(v) for k, v in sorted(_group(rows, lambda r: r["spec"]["pose"]).items())
        }
    s["failure_reasons"] = failure_reasons(rows)
    s["arms"] = arms_summary(rows)
    if study == "multi":
        s["arms_by_occlusion"] = {
            k: arms_summary([r for r in rows if r["result"].get("occlusion") is v])
            for k, v in (("no_occlusion", False), ("with_occlusion", True))
        }
    det_ms = [r["timings"]["total"] for r in rows if "total" in r["timings"]]
    trial_ms = [r["timings"]["trial_ms"] for r in rows if "trial_ms" in r["timings"]]
    s["detection_ms_median"] = round(float(np.median(det_ms)), 1) if det_ms else None
    s["trial_ms_median"] = round(float(np.median(trial_ms)), 1) if trial_ms else None
    return s


ARM_TITLES = {"ours": "ours", "trivial": "trivial (blob centroid, facing the camera)",
              "open3d": "Open3D (plane, DBSCAN, oriented box)",
              "depth_only": "ours, depth only (no projector calibration)"}  # fmt: skip


def arms_summary(rows: list[dict]) -> dict:
    """Per arm (ours, the baselines, the depth-only path; ``result["arms"]``), objects
    detected and false positives under the lenient and the strict criterion."""
    out: dict = {}
    for r in rows:
        n = r["result"].get("n_objects", 0)
        for arm, a in r["result"].get("arms", {}).items():
            t = out.setdefault(arm, {"trials": 0, "objects_tested": 0, "detected": 0,
                                     "detected_strict": 0, "false_positives": 0,
                                     "false_positives_strict": 0, "ms": [],
                                     "strict_reasons": {}})  # fmt: skip
            t["trials"] += 1
            t["objects_tested"] += n
            for k in ("detected", "detected_strict", "false_positives", "false_positives_strict"):
                t[k] += a[k]
            ms = r["timings"].get(
                f"arm_{arm}_ms", r["timings"].get("total") if arm == "ours" else None
            )
            if ms is not None:
                t["ms"].append(ms)
            for why in a.get("strict_reasons", []):
                key = (why or "?").split(" by ")[0]
                t["strict_reasons"][key] = t["strict_reasons"].get(key, 0) + 1
    for t in out.values():
        n = t["objects_tested"]
        t["rate"] = t["detected"] / n if n else None
        t["rate_strict"] = t["detected_strict"] / n if n else None
        t["ms_median"] = round(float(np.median(t["ms"])), 1) if t["ms"] else None
        del t["ms"]
    order = list(ARM_TITLES)
    return dict(sorted(out.items(), key=lambda kv: order.index(kv[0]) if kv[0] in order else 99))


def _arms_md(arms: dict, title: str = "") -> list[str]:
    if not arms:
        return []
    lines = [
        f"Detectors side by side{title} (same frames; lenient = the criterion above, "
        "strict = eval/detection.py's score_scene_strict):",
        "",
        "| detector | objects | lenient | strict | false pos. (lenient / strict) "
        "| detection ms (median) | strict failures |",
        "|---|---|---|---|---|---|---|",
    ]
    for arm, t in arms.items():
        why = ", ".join(f"{k} {v}" for k, v in sorted(t["strict_reasons"].items(),
                                                       key=lambda kv: -kv[1]))  # fmt: skip
        lines.append(
            f"| {ARM_TITLES.get(arm, arm)} | {t['objects_tested']} | {_pct(t['rate'])} "
            f"| {_pct(t['rate_strict'])} | {t['false_positives']} / "
            f"{t['false_positives_strict']} | {t['ms_median']} | {why or '-'} |"
        )
    return lines + [""]


# the studies issue's goals (beyond the seed's figures)
GOALS = {"single": 0.97, "no_occlusion": 0.95, "with_occlusion": 0.90}


def _goal_line(label: str, rate: float | None, goal: float) -> str:
    if rate is None:
        return f"{label}: no objects tested (goal {_pct(goal)})"
    if rate >= goal:
        return f"{label}: {_pct(rate)}, goal {_pct(goal)} met"
    return (f"{label}: {_pct(rate)}, goal {_pct(goal)} **missed by "
            f"{100 * (goal - rate):.1f} points** (why: the failure gallery below)")  # fmt: skip


def _detection_md(s: dict) -> list[str]:
    lines = _arms_md(s.get("arms", {}))
    for key, label in (("no_occlusion", "no occlusion"), ("with_occlusion", "with occlusion")):
        lines += _arms_md(s.get("arms_by_occlusion", {}).get(key, {}), f", {label}")
    lines += ["Lenient criterion, ours:", ""] if lines else []
    if s["study"] == "multi":
        lines += [
            "| | objects tested | successful | success rate | seed (Table I) |",
            "|---|---|---|---|---|",
        ]
        for key, label in [
            ("no_occlusion", "No occlusion"),
            ("with_occlusion", "With occlusion"),
            ("all", "All cases"),
        ]:
            b = s[key]
            lines.append(
                f"| {label} | {b['objects_tested']} | {b['objects_detected']} | {_pct(b['rate'])} "
                f"| {_pct(SEED_TABLE_I[key])} |"
            )
        lines += [
            "",
            f"Trials with overlapping patterns: {s['trials_with_overlap']} of "
            f"{s['all']['trials']} ({_pct(s['overlap_rate'])}; seed {_pct(SEED_OVERLAP)}), "
            f"{s['overlapping_pairs']} overlapping pairs in all. "
            f"False positives: {s['all']['false_positives']}.",
            "",
            "Goals: "
            + "; ".join(
                _goal_line(label, s[key]["rate"], GOALS[key])
                for key, label in (
                    ("no_occlusion", "no occlusion"),
                    ("with_occlusion", "with occlusion"),
                )  # fmt: skip
            )
            + ".",
        ]
    else:
        b = s["all"]
        lines += [
            "| trials | objects tested | successful | success rate | seed | false positives |",
            "|---|---|---|---|---|---|",
            f"| {b['trials']} | {b['objects_tested']} | {b['objects_detected']} "
            f"| {_pct(b['rate'])} | {_pct(SEED_SINGLE)} | {b['false_positives']} |",
            "",
            "Goal: " + _goal_line("single object", b["rate"], GOALS["single"]) + ".",
            "",
            "| object | trials | successful | rate |",
            "|---|---|---|---|",
        ]
        for name, ob in s["by_object"].items():
            lines.append(
                f"| {name} | {ob['trials']} | {ob['objects_detected']} | {_pct(ob['rate'])} |"
            )
        lines += ["", "| pose | trials | successful | rate |", "|---|---|---|---|"]
        for pose, ob in s["by_pose"].items():
            lines.append(
                f"| {pose} | {ob['trials']} | {ob['objects_detected']} | {_pct(ob['rate'])} |"
            )
    return lines


def _throughput_md(t: dict, s: dict | None = None) -> str:
    text = (
        f"Throughput: {t['trials_run']} trials in {t['wall_s']} s of {t['runs']} run(s) "
        f"({', '.join(t['backends']) or '-'}): **{t['trials_per_s']} trials/s**"
    )
    if s and s.get("trial_ms_median") is not None:
        text += (
            f"; per trial (median) {s['trial_ms_median']} ms, of which detection "
            f"{s['detection_ms_median']} ms"
        )
    return text + "."


def _plots(folder: Path, study: str, rows: list[dict], s: dict) -> list[str]:
    """Draw the study's plots; returns their paths relative to the report."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    made = []

    def save(fig: object, name: str) -> None:
        fig.tight_layout()
        fig.savefig(folder / name, dpi=90)
        plt.close(fig)
        made.append(f"plots/{name}")

    def bars(groups: dict, title: str, name: str, seed: float | None) -> None:
        labels = [str(k) for k in groups]
        rates = [100 * (b["rate"] or 0.0) for b in groups.values()]
        fig, ax = plt.subplots(figsize=(max(4.0, 0.35 * len(labels) + 2), 3.2))
        ax.bar(labels, rates, color="tab:blue")
        if seed is not None:
            ax.axhline(100 * seed, color="tab:red", ls="--", label=f"seed {_pct(seed)}")
            ax.legend(loc="lower right")
        ax.set_ylim(0, 105)
        ax.set_ylabel("success rate (%)")
        ax.set_title(title)
        ax.tick_params(axis="x", rotation=60 if len(labels) > 6 else 0)
        save(fig, name)

    if study == "single":
        bars(
            s["by_object"], "single objects: success by object", "single_by_object.png", SEED_SINGLE
        )
        bars(s["by_pose"], "single objects: success by pose", "single_by_pose.png", SEED_SINGLE)
    if study == "multi":
        groups = {k: s[k] for k in ("no_occlusion", "with_occlusion", "all")}
        bars(groups, "multiple objects (Table I)", "multi_by_case.png", None)
    scores = [o for r in rows for o in r["scores"]]
    pos = [1e3 * o["position_error_m"] for o in scores if o.get("position_error_m") is not None]
    face = [o["facing_error_deg"] for o in scores if o.get("facing_error_deg") is not None]
    if pos or face:
        fig, axes = plt.subplots(1, 2, figsize=(8, 3))
        axes[0].hist(pos, bins=30, color="tab:green")
        axes[0].set_xlabel("reference point to footprint centre (mm)")
        axes[1].hist(face, bins=30, color="tab:orange")
        axes[1].axvline(25.0, color="tab:red", ls="--", label="criterion 25°")
        axes[1].legend()
        axes[1].set_xlabel("facing error, elongated objects (deg)")
        for ax in axes:
            ax.set_ylabel("objects")
        fig.suptitle(f"{study}: errors of the single matching detections")
        save(fig, f"{study}_errors.png")
    return made


def convergence_bands(folder: Path, study: str, rows: list[dict]) -> list[str]:
    """Per controller (``spec["controller"]``), the median and the 10–90 % band of the
    trials' ``result["error_curve"]`` (the servo error by iteration) — the plot a grasp
    study gets once its rows carry that curve; a curve shorter than the longest (a trial
    that stopped early) holds its last value. Returns the plot's path, or nothing."""
    curves: dict[str, list[list[float]]] = {}
    for r in rows:
        c = r["result"].get("error_curve")
        if c:
            curves.setdefault(str(r["spec"].get("controller", study)), []).append(c)
    if not curves:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for name, cs in sorted(curves.items()):
        n = max(len(c) for c in cs)
        a = np.array([list(c) + [c[-1]] * (n - len(c)) for c in cs], dtype=float)
        lo, med, hi = np.percentile(a, [10, 50, 90], axis=0)
        line = ax.plot(np.arange(n), med, label=f"{name} ({len(cs)} trials)")[0]
        ax.fill_between(np.arange(n), lo, hi, color=line.get_color(), alpha=0.25)
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("error (median, 10–90 % band)")
    ax.set_title(f"{study}: convergence")
    ax.legend()
    fig.tight_layout()
    folder.mkdir(parents=True, exist_ok=True)
    fig.savefig(folder / f"{study}_convergence.png", dpi=90)
    plt.close(fig)
    return [f"plots/{study}_convergence.png"]


def _pattern_md(rows: list[dict]) -> list[str]:
    from camproj.trials.pattern_study import pattern_summary

    s = pattern_summary(rows)
    lines = ["| measure | value |", "|---|---|"]
    lines += [
        f"| {k} | {v:.2f} |" if isinstance(v, float) else f"| {k} | {v} |" for k, v in s.items()
    ]
    n = s["scenes"]
    lines += [
        "",
        f"Scenes with overlapping patterns: {_pct(s['scenes_with_overlap'] / n if n else None)} "
        f"(seed: {_pct(SEED_OVERLAP)} of its multi-object scenes).",
    ]
    return lines


def _gallery_md(folder: Path, rows: list[dict]) -> list[str]:
    failed = [r for r in rows if not r["success"]]
    pics = [(r, f"gallery/{r['key'].replace('/', '_')}.png") for r in failed]
    pics = [(r, p) for r, p in pics if (folder / p).is_file()]
    if not pics:
        return []
    lines = [
        "",
        f"Failures ({len(failed)}; Kinect view with the patterns lit and the detections "
        "drawn | thresholded saliency, as the seed's Figs. 15–16):",
        "",
    ]
    for r, p in pics[:GALLERY_SHOWN]:
        lines.append(f"- `{r['key']}`: {r['failure_reason']}  \n  ![{r['key']}]({p})")
    for r, p in pics[GALLERY_SHOWN:]:
        lines.append(f"- [`{r['key']}`]({p}): {r['failure_reason']}")
    return lines


# The seed-003 rig has no ``sensors`` mode: its imperfections are its injected errors,
# seeded per trial (docs/g2f.md, sim/g2f_rig.py Errors, sim/g2f_views.py StereoHead).
_G2F_SENSORS = {
    "g2f-pick": "Sensors: the seed-003 rig's injected errors (joint offsets, hand–eye and "
    "stereo-extrinsic errors, seeded per trial; docs/g2f.md).",
    "g2f-stereo": "Sensors: the placed stereo head's injected stereo-extrinsic error and 2 DN "
    "image noise (no joint or hand–eye error: the head is not driven; docs/g2f.md).",
}
_G2F_SENSORS["g2f-recognition"] = _G2F_SENSORS["g2f-stereo"]


def sensor_modes(rows: list[dict]) -> str:
    """Which sensor mode the trials ran in (``camproj.sim.sensors``), with counts when
    mixed; trials recorded before the mode existed count as ideal (today's rig then)."""
    counts: dict[str, int] = {}
    for r in rows:
        mode = r["spec"].get("sensors", "ideal") if isinstance(r["spec"], dict) else "ideal"
        counts[mode] = counts.get(mode, 0) + 1
    if len(counts) == 1:
        return next(iter(counts))
    return ", ".join(f"{m} ({n} trials)" for m, n in sorted(counts.items()))


def _coersu_md(study: str, rows: list[dict]) -> list[str]:
    """The COERSU studies' tables (seed 002; :mod:`camproj.trials.coersu_studies`)."""
    from camproj.trials import coersu_studies as cs

    if study == "coersu-pick":
        return cs.pick_md(rows)
    return cs.recognition_md(rows)


def _coersu_tune_md(folder: Path) -> list[str]:
    """The GA tuner's figures when ``folder/tune/params.json`` is there (``camproj coersu
    tune --out DIR/tune``): time and held-out edge error against the untuned defaults."""
    import json

    path = folder / "tune" / "params.json"
    if not path.is_file():
        return []
    t = json.loads(path.read_text())
    red = t.get("test_error_reduction")
    return [
        "## COERSU GA tuning (Sec. 3.1)", "",
        "| | ours | seed 002 | goal |", "|---|---|---|---|",
        f"| GA time, pop {t.get('pop', 20)} x {t.get('gens', 30)} gens, {t.get('views')} views "
        f"| {t.get('ga_cpu_seconds')} s CPU ({t.get('ga_seconds')} s wall) | about 1 hour "
        f"| <= 180 s |",
        f"| held-out edge error, tuned / defaults ({t.get('test_views')} views) "
        f"| {t.get('test_error')} / {t.get('test_error_defaults')} px "
        f"({_pct(red)} lower) | - | >= 50 % lower |", "",
    ]  # fmt: skip


def write_report(folder: Path) -> Path:
    """Write ``folder/report.md`` and its plots; returns the report's path."""
    folder = Path(folder)
    rows = load_trials(folder)
    runs = load_runs(folder)
    lines = [f"# Studies in `{folder}`", ""]
    studies = sorted(
        {r["study"] for r in rows}, key=lambda k: list(TITLES).index(k) if k in TITLES else 99
    )
    lines += _coersu_tune_md(folder)
    if not studies:
        lines.append("No trials yet.")
    for study in studies:
        sel = [r for r in rows if r["study"] == study]
        lines += [f"## {TITLES.get(study, study)} ({len(sel)} trials)", ""]
        if study.startswith("coersu-"):
            from camproj.trials.coersu_studies import sensors_line

            lines += [sensors_line(study), ""]
        elif study.startswith("g2f-"):
            lines += [_G2F_SENSORS.get(study, _G2F_SENSORS["g2f-pick"]), ""]
        else:
            lines += [f"Sensors: {sensor_modes(sel)}.", ""]
        if study in ("single", "multi"):
            s = detection_summary(study, sel, runs)
            lines += _detection_md(s)
            lines += ["", f"Failure reasons (objects): {s['failure_reasons'] or 'none'}."]
            lines += ["", _throughput_md(s["throughput"], s), ""]
            lines += [f"![{p}]({p})" for p in _plots(folder / "plots", study, sel, s)]
        else:
            if study == "patterns":
                lines += _pattern_md(sel)
            elif study == "grasp":
                from camproj.trials.grasp_study import grasp_md

                lines += grasp_md(sel)
            elif study == "g2f-pick":
                from camproj.trials.g2f_study import g2f_pick_md

                lines += g2f_pick_md(sel)
            elif study in ("g2f-stereo", "g2f-recognition"):
                from camproj.trials.g2f_studies import g2f_recognition_md, g2f_stereo_md

                lines += (g2f_stereo_md if study == "g2f-stereo" else g2f_recognition_md)(sel)
            elif study.startswith("coersu-"):
                lines += _coersu_md(study, sel)
            elif study.startswith("ablation"):
                from camproj.trials.ablation_study import ablation_md

                lines += ablation_md(sel)
            elif study == "residual":
                from camproj.trials.residual_study import residual_md, residual_plot

                lines += residual_md(sel) + [""]
                lines += [f"![{p}]({p})" for p in residual_plot(folder / "plots", sel)]
            else:  # a study the report has no table for yet: its outcome counts
                ok = sum(r["success"] for r in sel)
                lines.append(f"Successful trials: {ok} of {len(sel)} ({_pct(ok / len(sel))}).")
            lines += ["", _throughput_md(throughput(runs, study)), ""]
            lines += [f"![{p}]({p})" for p in convergence_bands(folder / "plots", study, sel)]
        lines += _gallery_md(folder, sel)
        lines.append("")
    path = folder / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def study_markdown(folder: Path, study: str) -> str:
    """The short summary ``camproj trials`` prints when a study ends."""
    rows = load_trials(folder, study)
    runs = load_runs(folder)
    if study in ("single", "multi"):
        s = detection_summary(study, rows, runs)
        lines = _detection_md(s) + ["", _throughput_md(s["throughput"], s)]
    elif study == "patterns":
        lines = _pattern_md(rows) + ["", _throughput_md(throughput(runs, study))]
    elif study == "grasp":
        from camproj.trials.grasp_study import grasp_md

        lines = grasp_md(rows) + ["", _throughput_md(throughput(runs, study))]
    elif study == "g2f-pick":
        from camproj.trials.g2f_study import g2f_pick_md

        lines = g2f_pick_md(rows) + ["", _throughput_md(throughput(runs, study))]
    elif study in ("g2f-stereo", "g2f-recognition"):
        from camproj.trials.g2f_studies import g2f_recognition_md, g2f_stereo_md

        md = g2f_stereo_md if study == "g2f-stereo" else g2f_recognition_md
        lines = md(rows) + ["", _throughput_md(throughput(runs, study))]
    elif study.startswith("coersu-"):
        lines = _coersu_md(study, rows) + ["", _throughput_md(throughput(runs, study))]
    elif study.startswith("ablation"):
        from camproj.trials.ablation_study import ablation_md

        lines = ablation_md(rows) + ["", _throughput_md(throughput(runs, study))]
    elif study == "residual":
        from camproj.trials.residual_study import residual_md

        lines = residual_md(rows) + ["", _throughput_md(throughput(runs, study))]
    else:
        lines = [_throughput_md(throughput(runs, study))]
    return "\n".join([f"# {TITLES.get(study, study)}", ""] + lines) + "\n"
