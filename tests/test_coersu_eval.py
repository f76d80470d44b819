"""The COERSU pick's grade (camproj.eval.coersu): the finger error is where the fingers
truly are, not where the pick's encoders and kinematic model believe them."""

from types import SimpleNamespace

import numpy as np

from camproj.eval.coersu import PickGrader


class _Truth:
    def __init__(self, tool_xy, obj_xy) -> None:
        self.tool = np.eye(4)
        self.tool[:2, 3] = tool_xy
        self.obj = {"uid": 7, "name": "egg", "yaw_deg": 0.0,
                    "position_table": np.array([*obj_xy, 0.02])}  # fmt: skip

    def objects(self) -> list:
        return [dict(self.obj)]

    def T_table_t(self) -> np.ndarray:
        return self.tool.copy()


def test_the_finger_error_is_graded_from_the_true_tool_frame():
    truth = _Truth(tool_xy=(0.101, 0.0), obj_xy=(0.100, 0.0))
    g = PickGrader(truth)
    believed = np.eye(4)
    believed[:2, 3] = (0.104, 0.0)  # the encoders' reading, 3 mm off the true tool
    rec = SimpleNamespace(grasp_tool_pose=believed.tolist())
    g.on_event("grasp", rec)
    out = g.grade(rec)
    assert out["true_label"] == "egg"
    assert abs(out["xy_error_m"] - 0.001) < 1e-9
    assert abs(out["xy_error_commanded_m"] - 0.004) < 1e-9


def test_no_grasp_no_error():
    g = PickGrader(_Truth((0, 0), (0, 0)))
    out = g.grade(SimpleNamespace(grasp_tool_pose=None))
    assert out["xy_error_m"] is None and out["xy_error_commanded_m"] is None
