"""Grading of a gross-to-fine pick (seed 003) against simulator truth: the only place
that reads it (through the rig's ``truth``)."""

from __future__ import annotations

import numpy as np

from camproj.frames import inv_T, rotation_angle_deg


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(translation m, rotation deg) between two poses of one frame."""
    return float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3])), float(
        rotation_angle_deg(T_a[:3, :3].T @ T_b[:3, :3])
    )


def selected_object(T_w_l: np.ndarray, K: np.ndarray, poi_px: list, T_w_os: list) -> int:
    """The object the user pointed at: the one whose centre, seen by the true left camera
    when the pick began, projects nearest the point of interest (-1: none ahead)."""
    best, bi = np.inf, -1
    for i, T in enumerate(T_w_os):
        p = inv_T(T_w_l) @ np.append(T[:3, 3], 1.0)
        if p[2] <= 0:
            continue
        uv = (K @ (p[:3] / p[2]))[:2]
        d = float(np.linalg.norm(uv - np.asarray(poi_px)))
        if d < best:
            best, bi = d, i
    return bi


def grade(truth: object, rec: dict, target: int, template_meta: list[dict],
          fine_end: dict | None, z0_m: float) -> dict:  # fmt: skip
    """``g2f.json``'s graded part: the true label, the fine motion's end pose against the
    recognised template's viewpoint on the true object (``T_w_o T_o_c*``) and against the
    target object's own template viewpoint of the face it was approached from, success
    (the right object recognised and lifted at least 5 cm). ``fine_end``: the true left
    camera pose ``T_w_l`` and target pose ``T_w_o`` when the fine motion ended; ``z0_m``
    the target's height before the pick."""
    out: dict = {"target": target, "true_label": int(truth.label(target))}
    out["recognised"] = rec.get("recognised", -1)
    out["recognised_correctly"] = out["recognised"] == out["true_label"]
    if fine_end is not None and rec.get("template", -1) >= 0:
        meta = template_meta[rec["template"]]
        T_w_l_fine_end, T_w_o = fine_end["T_w_l"], fine_end["T_w_o"]
        T_goal = T_w_o @ np.asarray(meta["T_o_c"])
        out["final_translation_error_m"], out["final_rotation_error_deg"] = pose_error(
            T_w_l_fine_end, T_goal
        )
        # against the true object: the template viewpoint of whichever face of the target
        # the camera ended facing (the recognised template's face may be another object's)
        errs = []
        for m in template_meta:
            if m["label"] == out["true_label"]:
                errs.append(pose_error(T_w_l_fine_end, T_w_o @ np.asarray(m["T_o_c"])))
        if errs:
            e = min(errs, key=lambda te: te[0])
            out["true_object_translation_error_m"], out["true_object_rotation_error_deg"] = e
    z1 = float(truth.T_w_o(target)[2, 3])
    out["object_lift_m"] = z1 - z0_m
    out["features_stayed_in_view"] = bool(rec.get("fine", {}).get("features_stayed_in_view"))
    out["success"] = bool(out["recognised_correctly"] and out["object_lift_m"] >= 0.05)
    if rec.get("failure") is None and not out["success"]:
        out["failure"] = "grasp: the object was not lifted" if out["recognised_correctly"] else (
            "recognition: wrong object")  # fmt: skip
    else:
        out["failure"] = rec.get("failure")
    return out
