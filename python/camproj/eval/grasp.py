"""The evaluator of the grasping stage (seed Sec. 5.3): the simulator's truth, read only
here and only to score, never fed back to the servo.

- Camera errors: the wrist camera's true pose against the goal camera pose (Eq. 5, the
  servo's goal, expressed in the table frame through the Kinect's true mounting) —
  translation norm and rotation angle; image error: where the four dots truly land (the
  true projector's rays through the dots' bitmap pixels, met with the table) projected
  from the true camera pose with the true wrist intrinsics, against the goal image
  a′…d′, mean over the four points.
- Grasped: after the lift, the selected object (the scene object nearest the detection's
  reference point) is off the table by at least half the lift and touches the fingers.
- Delivered: on arrival at the hand-over point, still held and within
  ``DELIVERED_M`` of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from camproj.calib.calibration import Calibration
from camproj.frames import inv_T, rotation_angle_deg, transform_points
from camproj.rig.protocols import Intrinsics, Rig
from camproj.rig.truth import Truth
from camproj.servo.loop import GraspRun

DELIVERED_M = 0.10


@dataclass
class GraspTruth:
    """The grasp's evaluator for one trial. ``truth``: the simulator's; ``wrist_K`` and
    ``projector``: the true intrinsics of the wrist camera and of the projector;
    ``handover_table``: the hand-over point (table frame, m); ``lift_m``: how high the
    grasp lifts the object."""

    truth: Truth
    wrist_K: np.ndarray
    projector: Intrinsics
    target_uid: int
    rest_z_m: float
    handover_table: np.ndarray
    lift_m: float
    cal: Calibration | None = None
    rows: list[dict] = field(default_factory=list)
    _dots: np.ndarray | None = None
    grasped: bool = False
    delivered: bool = False

    @classmethod
    def for_detection(
        cls, truth: Truth, rig: Rig, cal: Calibration, p_pi_w: np.ndarray, lift_m: float
    ) -> GraspTruth:
        """The evaluator of a grasp of the detection at ``p_pi_w`` (Kinect frame): the
        target is the scene object nearest it on the table."""
        T = truth.T_table_w()
        p = transform_points(T, np.asarray(p_pi_w, dtype=float).reshape(1, 3))[0]
        objs = truth.objects()

        def dist(o: dict) -> float:
            return float(np.linalg.norm(np.array(o["position_table"][:2]) - p[:2]))

        near = min(objs, key=dist)
        handover = transform_points(truth.T_table_arm(), np.asarray(rig.installation.handover_a_m))
        return cls(truth, rig.wrist.intrinsics.K, rig.projector.intrinsics, int(near["uid"]),
                   float(near["position_table"][2]), handover, lift_m, cal)  # fmt: skip

    def dots_table(self, cal: Calibration, design_w: np.ndarray) -> np.ndarray:
        """Table-frame points where the dots drawn for ``design_w`` truly land."""
        px = cal.project_to_projector(design_w)
        Kp = self.projector
        rays = np.column_stack([(px[:, 0] - Kp.cx) / Kp.fx, (px[:, 1] - Kp.cy) / Kp.fy,
                                np.ones(len(px))])  # fmt: skip
        T = self.truth.T_table_p()
        d = rays @ T[:3, :3].T
        o = T[:3, 3]
        return o + d * (-o[2] / d[:, 2])[:, None]

    def camera_errors(self, T_w_cgoal: np.ndarray, dots_table: np.ndarray,
                      goal_px: np.ndarray) -> tuple:  # fmt: skip
        """(translation m, rotation deg, mean image error px) of the camera now."""
        truth = self.truth
        T_table_w = truth.T_table_w()
        T_true = truth.T_table_c()
        d = inv_T(T_table_w @ T_w_cgoal) @ T_true
        X_c = transform_points(inv_T(T_true), dots_table)
        px = (self.wrist_K @ (X_c / X_c[:, 2:3]).T).T[:, :2]
        return (float(np.linalg.norm(d[:3, 3])), float(rotation_angle_deg(d[:3, :3])),
                float(np.linalg.norm(px - goal_px, axis=1).mean()))  # fmt: skip

    def on_step(self, run: GraspRun) -> None:
        """After each control step: the camera's true errors (one row of servo.csv)."""
        if self._dots is None:
            self._dots = self.dots_table(self.cal, run.arrow_w)
        t, r, i = self.camera_errors(run.T_w_cgoal, self._dots, run.goal_px)
        self.rows.append({"translation_m": t, "rotation_deg": r, "image_px": i})

    def _held(self) -> tuple[bool, np.ndarray]:
        pos = self.truth.object_position(self.target_uid)
        touching = self.target_uid in self.truth.arm_contacts()
        return touching, pos

    def on_phase(self, name: str) -> None:
        """At "lifted" and "at hand-over": whether the object is held and delivered."""
        touching, pos = self._held()
        if name == "lifted":
            self.grasped = touching and pos[2] - self.rest_z_m >= 0.5 * self.lift_m
        elif name == "at hand-over":
            self.delivered = (
                self.grasped and touching
                and (np.linalg.norm(pos - self.handover_table) <= DELIVERED_M)
            )  # fmt: skip
