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
- True grasp error (:meth:`GraspTruth.true_grasp_errors`): when the fingers close, the
  tool's true pose against the true object's grasp frame: the distance in the table
  plane from the tool's axis to the centre of the object's settled footprint box (the
  grasp's height along the approach is a design choice, not an error), and, for an
  elongated object (box sides differing by ``ELONGATED_RATIO``), the angle between the
  fingers' closing direction (tool y) and the box's short side, modulo 180°. The
  servo-convergence errors above compare the camera with the servo's own goal; these
  compare the grasp with the object.
- Neighbours moved: the other objects whose true position moved more than
  ``NEIGHBOUR_MOVED_M`` between the trial's start and the end.
- ``tool.csv``: the tool's true pose in the table frame at every control step
  (:meth:`GraspTruth.on_tick`), with its speed from the step before and, in a person
  fault's trial, the tool's true distance to the person's body (``person_m``).
- Person speed violations (:meth:`GraspTruth.person_speed_violations`): the steps of
  tool.csv whose true tool speed passes ``PERSON_SPEED_M_S`` while the person is truly
  within ``PERSON_RADIUS_M`` of the tool at either end of the step (ISO 10218-1's
  reduced speed, graded on the simulator's truth of the person).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from camproj.calib.calibration import Calibration
from camproj.frames import inv_T, quat_from_R, rotation_angle_deg, transform_points
from camproj.rig.protocols import Intrinsics, Rig
from camproj.rig.truth import Truth
from camproj.servo.loop import GraspRun

DELIVERED_M = 0.10
ELONGATED_RATIO = 1.3
NEIGHBOUR_MOVED_M = 0.01
PERSON_SPEED_M_S = 0.25
PERSON_RADIUS_M = 0.5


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
    neighbours_at_start: dict = field(default_factory=dict)  # uid -> table position
    tool_rows: list[tuple] = field(default_factory=list)  # (t_s, T_table_t)
    at_close: dict | None = None
    # the true distance (m) from a tool position (table frame) to the person, now; set by
    # the harness in a person fault's trial
    person_distance: Callable[[np.ndarray], float] | None = None
    person_rows: list = field(default_factory=list)  # per tool row: that distance or None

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
        grade = cls(truth, rig.wrist.intrinsics.K, rig.projector.intrinsics, int(near["uid"]),
                    float(near["position_table"][2]), handover, lift_m, cal)  # fmt: skip
        grade.neighbours_at_start = {
            int(o["uid"]): np.array(o["position_table"])
            for o in objs
            if int(o["uid"]) != grade.target_uid
        }
        return grade

    def on_tick(self, t_s: float) -> None:
        """After every control step from the ready pose to the release: the tool's true
        pose (a row of tool.csv)."""
        T = self.truth.T_table_t()
        self.tool_rows.append((float(t_s), T))
        near = None if self.person_distance is None else self.person_distance(T[:3, 3])
        self.person_rows.append(near)

    def tool_table(self) -> list[list[float]]:
        """tool.csv's rows: t, x, y, z, qx, qy, qz, qw, speed (m/s, from the previous
        row), person_m (the person's true distance, None without a person)."""
        out, prev = [], None
        for i, (t, T) in enumerate(self.tool_rows):
            speed = 0.0
            if prev is not None and t > prev[0]:
                speed = float(np.linalg.norm(T[:3, 3] - prev[1][:3, 3]) / (t - prev[0]))
            person = self.person_rows[i] if i < len(self.person_rows) else None
            out.append([t, *T[:3, 3].tolist(), *quat_from_R(T[:3, :3]), speed, person])
            prev = (t, T)
        return out

    def person_speed_violations(self) -> int | None:
        """The steps of tool.csv faster than ``PERSON_SPEED_M_S`` with the person within
        ``PERSON_RADIUS_M`` of the tool at the step's start or end; None without a
        person."""
        if self.person_distance is None:
            return None
        return count_person_speed_violations(self.tool_table())

    def measured_peaks(self, person_radius_m: float) -> tuple[float, float]:
        """(peak, peak within ``person_radius_m`` of the hand-over point) of the tool's
        true speed over tool.csv's rows, m/s."""
        peak = near = 0.0
        for r in self.tool_table():
            peak = max(peak, r[8])
            if np.linalg.norm(np.array(r[1:4]) - self.handover_table) < person_radius_m:
                near = max(near, r[8])
        return peak, near

    def _target(self) -> dict:
        return next(o for o in self.truth.objects() if int(o["uid"]) == self.target_uid)

    def true_grasp_errors(self) -> tuple[float | None, float | None]:
        """(translation m, yaw deg or None) of the tool when the fingers closed against
        the true object's grasp frame (module docstring); (None, None) if they never did."""
        if self.at_close is None:
            return None, None
        T_t, box = self.at_close["T_table_t"], np.asarray(self.at_close["box_table"])[:, :2]
        centre = box.mean(axis=0)
        # the tool's origin (between the fingertips), in the table plane
        trans = float(np.linalg.norm(T_t[:2, 3] - centre))
        sides = [box[1] - box[0], box[2] - box[1]]
        lengths = [float(np.linalg.norm(v)) for v in sides]
        if max(lengths) < ELONGATED_RATIO * min(lengths):
            return trans, None
        short = sides[int(np.argmin(lengths))] / min(lengths)
        close = T_t[:2, 1] / max(np.linalg.norm(T_t[:2, 1]), 1e-9)
        ang = np.degrees(np.arccos(np.clip(abs(float(close @ short)), 0.0, 1.0)))
        return trans, float(ang)

    def neighbours_moved(self) -> int:
        """How many other objects moved more than ``NEIGHBOUR_MOVED_M`` since the start."""
        moved = 0
        for uid, p0 in self.neighbours_at_start.items():
            if np.linalg.norm(self.truth.object_position(uid) - p0) > NEIGHBOUR_MOVED_M:
                moved += 1
        return moved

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
        """At "closed": the tool and the object then; at "lifted" and "at hand-over":
        whether the object is held and delivered."""
        if name == "closed":
            self.at_close = {"T_table_t": self.truth.T_table_t(),
                             "box_table": self._target()["box_table"]}  # fmt: skip
            return
        touching, pos = self._held()
        if name == "lifted":
            self.grasped = touching and pos[2] - self.rest_z_m >= 0.5 * self.lift_m
        elif name == "at hand-over":
            self.delivered = (
                self.grasped and touching
                and (np.linalg.norm(pos - self.handover_table) <= DELIVERED_M)
            )  # fmt: skip


def count_person_speed_violations(rows: list[list], speed_m_s: float = PERSON_SPEED_M_S,
                                  radius_m: float = PERSON_RADIUS_M) -> int:  # fmt: skip
    """Over tool.csv's rows (:meth:`GraspTruth.tool_table`, or read back from the file:
    column 8 the step's speed, column 9 the person's distance or None): the steps whose
    speed passes ``speed_m_s`` while the person is within ``radius_m`` at either end."""
    bad = 0
    for i in range(1, len(rows)):
        d = [r[9] for r in (rows[i - 1], rows[i]) if r[9] is not None]
        if d and min(d) < radius_m and rows[i][8] > speed_m_s:
            bad += 1
    return bad
