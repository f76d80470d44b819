"""Grading of a COERSU pick against the simulator's truth (seed 002, Sec. 3.4-3.7): the
only COERSU code that reads truth, and only through :class:`camproj.rig.truth.Truth`.

:class:`PickGrader` snapshots the objects when the pick recognises its target and when
it grasps (the pick's ``on_event`` hook), and at the end writes ``pick.json``'s truth
fields: ``true_label`` (the object nearest to where the fingers went down),
``xy_error_m`` (the true tool centre point's horizontal distance to the true object's
centre at the grasp: where the fingers are, from the simulator's tool frame),
``xy_error_commanded_m`` (the same from the pose the pick believed, its encoders and
kinematic model: the grade before issue 15's fourth pass, which counted the arm's
encoder and kinematic error at the grasp as a finger error), ``yaw_error_deg`` (the true
fingers' closing direction against the object's minor axis, folded to [0, 90]) and
``lifted`` (the object at least 5 cm above its resting height after the lift);
``hold_slip_m`` (how far the object moved in the true tool frame during the hold: a slip
in the fingers).
"""

from __future__ import annotations

import numpy as np

from camproj.rig.truth import Truth

ELONGATED = ("banana", "cucumber", "eggplant", "spoon", "fork", "knife")
LIFT_M = 0.05


def _fold_axis(a_deg: float) -> float:
    a = (a_deg + 90.0) % 180.0 - 90.0
    return abs(a)


class PickGrader:
    """Truth snapshots of a pick, for its grade."""

    def __init__(self, truth: Truth) -> None:
        self.truth = truth
        self.at_start = truth.objects()
        self.at_grasp: list | None = None
        self.tool_at_grasp: np.ndarray | None = None  # the true tool frame then
        self.at_hold: dict = {}

    def on_event(self, name: str, record: object) -> None:
        if name == "grasp":
            self.at_grasp = self.truth.objects()
            self.tool_at_grasp = np.asarray(self.truth.T_table_t(), float)
        elif name in ("hold_start", "hold_end"):  # object positions in the true tool frame
            T = np.linalg.inv(self.truth.T_table_t())
            self.at_hold[name] = {
                o["uid"]: (T @ np.append(o["position_table"], 1.0))[:3]
                for o in self.truth.objects()
            }

    def grade(self, record: object) -> dict:
        """The truth fields of ``pick.json`` for a finished :class:`PickRecord`."""
        out: dict = {
            "true_label": None,
            "xy_error_m": None,
            "xy_error_commanded_m": None,
            "yaw_error_deg": None,
            "hold_slip_m": None,
        }
        out["lifted"] = False
        if record.grasp_tool_pose is None or self.at_grasp is None or not self.at_grasp:
            return out
        Tc = np.asarray(record.grasp_tool_pose)  # believed: encoders and kinematic model
        T = self.tool_at_grasp if self.tool_at_grasp is not None else Tc
        p = T[:3, 3]

        def xy_to(o: dict, q: np.ndarray) -> float:
            return float(np.linalg.norm(np.subtract(o["position_table"][:2], q[:2])))

        near = min(self.at_grasp, key=lambda o: xy_to(o, p))
        out["true_label"] = near["name"]
        out["xy_error_m"] = xy_to(near, p)
        out["xy_error_commanded_m"] = xy_to(near, Tc[:3, 3])
        close_yaw = float(np.degrees(np.arctan2(T[1, 1], T[0, 1])))  # tool y: closing
        if near["name"] in ELONGATED:
            out["yaw_error_deg"] = _fold_axis(close_yaw - (near["yaw_deg"] + 90.0))
        z0 = near["position_table"][2]
        now = {o["uid"]: o for o in self.truth.objects()}
        if near["uid"] in now:
            out["lifted"] = bool(now[near["uid"]]["position_table"][2] > z0 + LIFT_M)
        a, b = (self.at_hold.get(k, {}).get(near["uid"]) for k in ("hold_start", "hold_end"))
        if a is not None and b is not None:  # relative to the fingers: a slip
            out["hold_slip_m"] = float(np.linalg.norm(np.subtract(b, a)))
        return out
