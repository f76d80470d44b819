"""COERSU's pick on the arm: recognise, align by relative visual servoing at two
heights, correct, verify by touch, grasp with a limited force, lift (seed 002,
Secs. 3.2-3.7, Fig. 8).

Only the rig's protocols are used: the colour image of the fixed camera
(``rig.kinect.capture().rgb``, never its depth), the arm's encoders, kinematic model and
motions (``rig.arm``), and the gripper with its fingertip tactile sensing
(:class:`camproj.rig.protocols.TactileGripper`). The camera's pose is known only as the
rough measurement in the :class:`~camproj.coersu.geometry.CoarseCamera`. The robot frame
R of :mod:`camproj.coersu.geometry` is the arm's frame ``a``.

The procedure (:func:`pick`):

1. **Table height** (Sec. 3.3 step 2, Fig. 7): the closed fingers come down vertically
   on a free point of the table until the tactile force passes a threshold; the tool's
   height there is ``table_z``, and the table's surface lies ``tip_below_tcp_m`` lower
   (the fingertips touch, not the tool centre point between them). (:func:`touch_down`.)
2. **Scene analysis** (Sec. 3.2): with the arm out of view, the image is segmented with
   the (tuned) parameters, every region classified by 5-NN; the target is the named
   class (the region nearest its prototypes) or the N-th region. Its centroid and
   principal axis (Eq. 7) give the target pixel and, through the coarse model, the
   fingers' yaw (across the axis, Sec. 3.6).
3. **Coarse position** (Sec. 3.4 steps 2-3): the centroid mapped onto the plane of the
   target's centroid (table + ``nominal_half_height_m``) through the coarse model; the
   tool goes there at the first height ``h1``.
4. **Relative servo** (steps 4-5): the tooltip — the centroid of the fingers' colour
   in the image — is servoed onto the target's centroid: each step moves the tool on
   its plane by the image error mapped through the coarse model
   (:func:`camproj.coersu.geometry.relative_step`), until the error is below
   ``threshold_px``. The same at the second height ``h2``.
5. **Two-height correction** (Fig. 8): the two aligned tooltip points lie on the
   camera's ray through the target (:func:`camproj.coersu.geometry.two_height_target`);
   its point at the centroid's height is the target; the tool moves there.
6. **Verification** (Sec. 3.7): a vertical touch-down with the closed fingers; if the
   touch height is the table's (:func:`camproj.coersu.verify.touched_target` false),
   the target is not there: the scene is analysed again (step 2) and, if the target is
   still seen, the servo repeated; otherwise the pick fails with ``target_missing``.
   The touch height also gives the object's top (again ``tip_below_tcp_m`` below the
   tool), so the target's centroid height is refined to halfway between the table's
   surface and the top and the correction recomputed. The object's heights are taken
   from the surface, not from the touching tool's height: 10 mm too high, the point of
   the Fig. 8 line at the centroid's height moves (10 mm) tan(alpha), about 9 mm at
   alpha = 41 degrees, towards the camera (issue 15, fourth pass).
7. **Grasp** (Sec. 2.1): fingers opened, the tool lowered to the refined centroid
   height (stopping on any contact), the grip force limited (``soft_force_n`` for the
   soft classes, egg and kiwi), the fingers closed, the object lifted and held.

References
----------
Seed 002 (Jafari and Jarvis), Secs. 2.1, 3.2-3.7, Eqs. 6-7, Figs. 7-8, 10-11.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from camproj import _core
from camproj.coersu import geometry as geo
from camproj.coersu import orientation as ori
from camproj.coersu import recognition as rec
from camproj.coersu.segmentation import segment_objects
from camproj.coersu.verify import touched_target
from camproj.frames import inv_T
from camproj.rig.protocols import Rig

SOFT_CLASSES = ("egg", "kiwi")


@dataclass(frozen=True)
class PickParams:
    """The pick's parameters (heights of the tool centre point above the touched table,
    metres; see docs/parameters.md)."""

    h1_m: float = 0.18  # first alignment height (the coarse position's "safe" height)
    h2_m: float = 0.08  # second alignment height
    threshold_px: float = 1.5  # servo done below this image error
    max_steps: int = 8  # servo steps per height
    nominal_half_height_m: float = 0.02  # target centroid above the table, before touching
    tooltip_above_tcp_m: float = 0.010  # the fingers' visible colour centroid above the TCP
    tip_below_tcp_m: float = 0.010  # the closed fingertips' lowest point below the TCP
    touch_speed_m_s: float = 0.04
    touch_force_n: float = 0.6  # tactile threshold (sum of both fingers)
    verify_threshold_m: float = 0.006
    table_touch_xy_m: tuple = (0.0, 0.36)  # a free point of the table, near the arm
    open_m: float = 0.08
    soft_force_n: float = 3.0  # per finger drive; the coupled fingers add up to ~1.4 N
    firm_force_n: float = 15.0
    lift_m: float = 0.12
    hold_s: float = 2.0
    max_attempts: int = 2
    tooltip_min_px: int = 15
    open_loop: bool = False  # the baseline: grasp at the coarse position, no servo


@dataclass
class PickRecord:
    """What the pick did, frame by frame (``rvs`` rows), and how it ended."""

    success: bool = False
    failure: str | None = None
    label: str | None = None
    target_px: list | None = None
    table_z_m: float | None = None
    finger_yaw_deg: float | None = None
    coarse_xy_m: list | None = None
    frames: int = 0
    rvs: list = field(default_factory=list)
    alignments: list = field(default_factory=list)
    verification: list = field(default_factory=list)
    grasp_tool_pose: list | None = None
    peak_grip_force_n: float | None = None
    images: list = field(default_factory=list)  # (caption, rgb) for the strip


def tooltip_centroid(rgb: np.ndarray, min_px: int = 15) -> np.ndarray | None:
    """The centroid (x, y) px of the fingers' colour (magenta: red and blue high, green
    low) in an RGB image, or None when fewer than ``min_px`` pixels show it."""
    im = np.asarray(rgb).astype(np.int16)
    r, g, b = im[..., 0], im[..., 1], im[..., 2]
    mask = (r > 120) & (b > 100) & (g < 0.55 * np.minimum(r, b))
    ys, xs = np.nonzero(mask)
    if xs.size < min_px:
        return None
    return np.array([xs.mean(), ys.mean()])


def largest_object_features(
    rgb: np.ndarray, seg_params: dict, features: tuple = rec.FEATURES
) -> np.ndarray | None:
    """The ``features`` (default the seed's, :data:`camproj.coersu.recognition.FEATURES`)
    of the largest object of the image (a training view: one object on the table), or
    None."""
    labels, n, _ = segment_objects(rgb, seg_params)
    if n == 0:
        return None
    f = rec.region_features(labels, n, rgb, features)
    return f[int(np.argmax(f[:, features.index("area_px")]))]


def analyse_scene(rgb: np.ndarray, seg_params: dict, store: rec.PrototypeStore) -> list:
    """Per segmented object (:func:`camproj.coersu.segmentation.segment_objects`: the
    kernel's regions, grouped): label, the 5 neighbours, centroid px, image angle (rad),
    centre line (:func:`camproj.coersu.orientation.centre_line`, an (N, 3) array) and
    features (Sec. 3.2, Eq. 7)."""
    labels, n, _ = segment_objects(rgb, seg_params)
    out = []
    if n == 0:
        return out
    m = _core.coersu_region_moments(labels, n, rgb)
    feats = rec.features_from_moments(m, labels, store.feature_names)
    for i in range(n):
        label, det = store.classify(feats[i])
        c, theta = ori.principal_axis(m[i])
        d = store.distances(feats[i])
        near = np.argsort(d, kind="stable")[: rec.K_NEIGHBOURS]
        out.append(
            {
                "region": i + 1,
                "label": label,
                "neighbours": [[store.names[j], round(float(d[j]), 4)] for j in near],
                "distance": float(np.mean(d[near])),
                "centroid_px": c.tolist(),
                "theta_rad": theta,
                "centre_line_px": ori.centre_line(labels == i + 1),
                "area_px": float(m[i, 13]),
                "features": [float(v) for v in feats[i]],
            }
        )
    return out


def choose_target(objects: list, target: str | int) -> dict | None:
    """The target among the analysed objects: the N-th (0-based) or the one of class
    ``target`` nearest its prototypes (None when absent)."""
    if isinstance(target, int):
        return objects[target] if 0 <= target < len(objects) else None
    hits = [o for o in objects if o["label"] == target]
    return min(hits, key=lambda o: o["distance"]) if hits else None


class ArmTool:
    """Tool (TCP) motions of an arm with a gripper, vertical fingers, set yaw."""

    def __init__(self, arm, gripper) -> None:  # noqa: ANN001
        self.arm, self.gripper = arm, gripper
        self.T_e_t = np.asarray(gripper.tool_in_hand(), float)

    def tool_pose(self) -> np.ndarray:
        return self.arm.hand_pose() @ self.T_e_t

    def position(self) -> np.ndarray:
        return self.tool_pose()[:3, 3]

    @staticmethod
    def R_down(yaw_deg: float) -> np.ndarray:
        """Tool axis z down, closing direction (tool y) at ``yaw_deg`` on the table."""
        a = np.radians(yaw_deg)
        y = np.array([np.cos(a), np.sin(a), 0.0])
        z = np.array([0.0, 0.0, -1.0])
        return np.column_stack([np.cross(y, z), y, z])

    def move(self, p: np.ndarray, yaw_deg: float) -> bool:
        """Place the tool at ``p`` (a set-up move above the objects); False if out of
        reach."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R_down(yaw_deg), p
        T_a_e = T @ inv_T(self.T_e_t)
        q = self.arm.inverse_kinematics(T_a_e)
        if q is None:
            q = self.arm.inverse_kinematics(T_a_e, seeds=self.arm.ik_seeds(), roomiest=True)
        if q is None:
            return False
        self.arm.move_to(q)
        return True

    def cartesian_step(self, v_m_s: np.ndarray, R_goal: np.ndarray, dt_s: float) -> None:
        """Move the hand at linear velocity ``v_m_s`` holding orientation ``R_goal``."""
        T = self.arm.hand_pose()
        Re = R_goal @ self.T_e_t[:3, :3].T  # hand orientation for this tool orientation
        dR = Re @ T[:3, :3].T
        ang = np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))
        w = np.zeros(3)
        if ang > 1e-9:
            w = (
                ang
                / (2 * np.sin(ang))
                * np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
            )
        # the tool point moves with the hand's linear velocity plus w x (tool - hand)
        r = (T @ self.T_e_t)[:3, 3] - T[:3, 3]
        v_hand = np.asarray(v_m_s, float) - np.cross(2.0 * w, r)
        qdot = np.linalg.pinv(self.arm.jacobian()) @ np.concatenate([v_hand, 2.0 * w])
        self.arm.command_joint_velocities(qdot, dt_s)


def touch_down(
    tool: ArmTool, yaw_deg: float, stop_z_m: float, params: PickParams, dt_s: float = 0.01
) -> tuple[float | None, float]:
    """Come down vertically from the present tool position until the fingers' summed
    tactile force passes ``params.touch_force_n`` (or the tool reaches ``stop_z_m``):
    (tool height at the touch or None, peak force N). The tool then stops."""
    R = ArmTool.R_down(yaw_deg)
    xy = tool.position()[:2].copy()
    peak = 0.0
    for _ in range(4000):
        p = tool.position()
        f = float(np.sum(tool.gripper.finger_forces_n()))
        peak = max(peak, f)
        if f > params.touch_force_n:
            tool.arm.stop()
            return float(p[2]), peak
        if p[2] <= stop_z_m:
            break
        v = np.array([4.0 * (xy[0] - p[0]), 4.0 * (xy[1] - p[1]), -params.touch_speed_m_s])
        tool.cartesian_step(v, R, dt_s)
    tool.arm.stop()
    return None, peak


def servo_at_height(
    rig: Rig, cam: geo.CoarseCamera, tool: ArmTool, target_px: np.ndarray, z_m: float,
    yaw_deg: float, params: PickParams, rec_: PickRecord, height_name: str,
) -> np.ndarray | None:  # fmt: skip
    """Relative visual servoing at the tool height ``z_m`` (Sec. 3.4 steps 4-5): the
    aligned tooltip point (x, y, z) in R, or None when the tooltip is lost or the error
    does not drop below the threshold.

    The servo stops below ``threshold_px``; the aligned point is the tool's position
    then plus the step the image error still asks for
    (:func:`camproj.coersu.geometry.aligned_point`). Without it the stopping rule's
    residual (up to 1.5 px, about 2.5 mm at the tool) entered the Fig. 8 line, and the
    line's point at the target's height extrapolates P2's error by
    (h1 - h_T) / (h1 - h2) = 1.6 (issue 15, fourth pass)."""
    for step in range(params.max_steps + 1):
        rgb = rig.kinect.capture().rgb
        rec_.frames += 1
        tip = tooltip_centroid(rgb, params.tooltip_min_px)
        p = tool.position()
        row = {"frame": rec_.frames, "height": height_name, "step": step,
               "tool_x_m": p[0], "tool_y_m": p[1], "tool_z_m": p[2]}  # fmt: skip
        if tip is None:
            row["event"] = "tooltip_not_seen"
            rec_.rvs.append(row)
            return None
        err = np.asarray(target_px, float) - tip
        row.update(tip_u_px=tip[0], tip_v_px=tip[1], err_px=float(np.linalg.norm(err)))
        rec_.rvs.append(row)
        if step in (0,) or len(rec_.images) < 12 and step % 2 == 0:
            rec_.images.append(
                (f"frame {rec_.frames}: {height_name}, err {row['err_px']:.1f}px", rgb)
            )
        z_tip = p[2] + params.tooltip_above_tcp_m
        if row["err_px"] < params.threshold_px:  # aligned, less the step still left
            P = geo.aligned_point(cam, np.array([p[0], p[1], z_tip]), tip, target_px)
            row.update(residual_x_m=P[0] - p[0], residual_y_m=P[1] - p[1])
            return P
        d = geo.relative_step(cam, tip, target_px, z_tip)
        if not tool.move(np.array([p[0] + d[0], p[1] + d[1], z_m]), yaw_deg):
            rec_.rvs[-1]["event"] = "out_of_reach"
            return None
    return None


def pick(
    rig: Rig, cam: geo.CoarseCamera, store: rec.PrototypeStore, seg_params: dict,
    target: str | int, params: PickParams | None = None, on_event: Callable | None = None,
) -> PickRecord:  # fmt: skip
    """The whole pick (see the module's docstring); ``cam.table_z_m`` is replaced by the
    touched table. ``on_event(name, record)`` is called at "recognised", "grasp", "hold_start"
    and "hold_end" (an evaluator's hook; the pick does not depend on it)."""
    P = params or PickParams()
    R = PickRecord()
    tool = ArmTool(rig.arm, rig.gripper)
    q_park = rig.arm.joint_positions().copy()
    g = rig.gripper
    # 1. the table's height by touch
    g.set_opening(0.0)
    rig.wait(0.3)
    tx, ty = P.table_touch_xy_m
    if not tool.move(np.array([tx, ty, cam.table_z_m + 0.10]), 0.0):
        R.failure = "table_touch_out_of_reach"
        return R
    z_table, _ = touch_down(tool, 0.0, cam.table_z_m - 0.10, P)
    if z_table is None:
        R.failure = "table_not_touched"
        return R
    R.table_z_m = z_table
    z_surf = z_table - P.tip_below_tcp_m  # the table's surface under the fingertips
    cam = geo.CoarseCamera(cam.K, cam.T_R_C, z_surf)
    for attempt in range(P.max_attempts):
        # 2. scene analysis with the arm out of view
        tool.move(tool.position() + np.array([0, 0, 0.1]), 0.0)
        rig.arm.move_to(q_park)
        rgb0 = rig.kinect.capture().rgb
        R.frames += 1
        objs = analyse_scene(rgb0, seg_params, store)
        tgt = choose_target(objs, target)
        if tgt is None:
            R.failure = "target_missing" if attempt > 0 else "target_not_recognised"
            R.verification.append({"attempt": attempt, "result": "target not in the image"})
            return R
        R.label = tgt["label"]
        c = np.array(tgt["centroid_px"])
        R.target_px = c.tolist()
        h_c = z_surf + P.nominal_half_height_m
        cl = tgt["centre_line_px"]
        yaw = ori.finger_yaw_deg(
            ori.table_yaw_deg(cam, c, tgt["theta_rad"], h_c, centre_line_px=cl)
        )
        R.finger_yaw_deg = yaw
        if attempt == 0:
            R.images.append(("frame 1: scene, target " + R.label, rgb0))
            if on_event:
                on_event("recognised", R)
        # 3. the coarse position at the first height
        xy = cam.map_pixels(c, h_c)[0, :2]
        R.coarse_xy_m = xy.tolist()
        # while servoing the fingers close across the line of sight, side by side in the
        # image: closing towards the camera, the hand would hide them
        to_cam = cam.centre[:2] - xy
        sy = ori.fold_axis_deg(float(np.degrees(np.arctan2(to_cam[1], to_cam[0]))) + 90.0)
        z1, z2 = z_table + P.h1_m, z_table + P.h2_m
        g.set_opening(0.0)
        if not tool.move(np.array([xy[0], xy[1], z1]), sy):
            R.failure = "coarse_position_out_of_reach"
            return R
        # 4. relative servoing at the two heights
        if P.open_loop:  # the baseline: the coarse model's position, no visual feedback
            P1 = np.array([xy[0], xy[1], z1])
            P2 = np.array([xy[0], xy[1], z2])
        else:
            P1 = servo_at_height(rig, cam, tool, c, z1, sy, P, R, "h1")
            P2 = None
            if P1 is not None:
                p = tool.position()
                tool.move(np.array([p[0], p[1], z2]), sy)
                P2 = servo_at_height(rig, cam, tool, c, z2, sy, P, R, "h2")
        if P1 is None or P2 is None:
            R.failure = "servo_not_converged"
            return R
        # 5. the two-height correction (none for the open loop: P1, P2 vertical)
        corr = geo.two_height_target(P1, P2, h_c)
        al = {"attempt": attempt, "P1": P1.tolist(), "P2": P2.tolist(), "h_target_m": h_c,
              "d_m": corr["d"].tolist(), "alpha_deg": corr["alpha_deg"]}  # fmt: skip
        T = corr["target"]
        tool.move(np.array([T[0], T[1], z2]), sy)
        # 6. verification by touch (closed fingers)
        z_touch, _ = touch_down(tool, sy, z_table - 0.02, P)
        present = z_touch is not None and touched_target(z_touch, z_table, P.verify_threshold_m)
        R.verification.append(
            {"attempt": attempt, "touch_z_m": z_touch, "table_z_m": z_table,
             "height_above_table_m": None if z_touch is None else z_touch - z_table,
             "result": "present" if present else "table touched: target not there"}
        )  # fmt: skip
        if not present:
            continue  # servo again from a fresh scene analysis
        # refine the centroid's height from the touched top; recompute the correction
        h_c2 = z_surf + 0.5 * (z_touch - z_table)  # halfway up to the touched top
        corr2 = geo.two_height_target(P1, P2, h_c2)
        al.update(h_target_refined_m=h_c2, d_refined_m=corr2["d"].tolist())
        R.alignments.append(al)
        T = corr2["target"]
        # 7. grasp
        p = tool.position()
        tool.move(np.array([T[0], T[1], z_touch + 0.04]), yaw)
        g.set_opening(P.open_m)
        rig.wait(0.3)
        z_grasp = max(h_c2, z_table + 0.008)
        z_hit, _ = touch_down(tool, yaw, z_grasp, P)
        del z_hit  # a contact on the way down stops it where it is
        R.grasp_tool_pose = tool.tool_pose().tolist()
        if on_event:
            on_event("grasp", R)
        soft = R.label in SOFT_CLASSES
        g.set_force_limit_n(P.soft_force_n if soft else P.firm_force_n)
        g.set_opening(0.0)
        peak = 0.0
        for _ in range(10):
            rig.wait(0.05)
            peak = max(peak, float(np.max(g.finger_forces_n())))
        R.images.append(("grasp", rig.kinect.capture().rgb))
        R.frames += 1
        p = tool.position()
        for _ in range(int(P.lift_m / (P.touch_speed_m_s * 0.02))):
            tool.cartesian_step(np.array([0, 0, P.touch_speed_m_s * 2]), ArmTool.R_down(yaw), 0.01)
            peak = max(peak, float(np.max(g.finger_forces_n())))
        rig.arm.stop()
        if on_event:
            on_event("hold_start", R)
        for _ in range(int(P.hold_s / 0.1)):
            rig.wait(0.1)
            peak = max(peak, float(np.max(g.finger_forces_n())))
        R.peak_grip_force_n = peak
        if on_event:
            on_event("hold_end", R)
        R.images.append(("lifted", rig.kinect.capture().rgb))
        R.frames += 1
        R.success = g.opening_m() > 0.004  # something is held between the fingers
        if not R.success:
            R.failure = "nothing_held"
        return R
    R.failure = "table_touched_every_attempt"  # the target seen but never touched
    return R
