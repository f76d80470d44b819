"""Speed and separation monitoring with the rig's safety sensor, and the plausibility
checks that turn a sensor's fault into a named stop (issue #17).

Every check reads only what a real cell has: the safety sensor's scans
(:class:`camproj.rig.protocols.SeparationSensor`), the encoders, the wrist camera's
frames and the Kinect's. Each event (time, kind, measured value, state entered) is kept
in :attr:`FaultMonitor.events`, which ``grasp.json`` records.

States: ``full speed``, ``reduced speed`` (the person within the reduced-speed
separation), ``protective stop`` (within the protective separation distance S_p),
``encoder jump``, ``wrist camera black``, ``wrist camera frozen``, ``kinect blocked``,
``object moved``; the projector going dark ends in ``features lost``
(:func:`camproj.servo.loop.servo_to_goal`'s tracking). Each but the first two is a
:class:`~camproj.servo.failures.FaultStop`: the arm stopped, the trial ended.
"""

from __future__ import annotations

import numpy as np

from camproj.rig.protocols import SafetyScan
from camproj.servo.failures import FaultStop
from camproj.servo.params import DEFAULT, GraspParams


def protective_separation_m(
    scan: SafetyScan, dt_s: float, v_robot_m_s: float, params: GraspParams = DEFAULT
) -> float:
    """The protective separation distance S_p of speed and separation monitoring.

    ``S_p = v_h (T_r + T_s) + v_r T_r + S_s + C + Z_d + Z_r``: the person's travel while
    the system reacts and the arm stops, the arm's travel while the system reacts, the
    arm's stopping distance, the intrusion distance, and the sensor's and the robot's
    position uncertainties. The reaction time ``T_r`` is the sensor's scan period, its
    latency and one control period (a scan read at a control step acts at the next).

    Parameters
    ----------
    scan : SafetyScan
        Gives the sensor's period and latency (its data sheet's).
    dt_s : float
        The control period, s.
    v_robot_m_s : float
        The arm's speed toward the person, m/s (its speed bound where S_p applies).
    params : GraspParams
        ``params.safety``: v_h, T_s, S_s, C, Z_d, Z_r.

    Returns
    -------
    float
        S_p in metres.

    References
    ----------
    ISO/TS 15066:2016, *Robots and robotic devices — Collaborative robots*, Sec. 5.5.4,
    Eq. (1)-(2) (S_p); ISO 13855:2010 Sec. 6.2 (v_h = K = 2000 mm/s below 500 mm, the
    intrusion distance C = 8 (d - 14) mm for a detection capability d).
    """
    sp = params.safety
    T_r = scan.period_s + scan.latency_s + dt_s
    return (
        sp.human_speed_m_s * (T_r + sp.stop_time_s)
        + v_robot_m_s * T_r
        + sp.stop_distance_m
        + sp.intrusion_m
        + sp.sensor_uncertainty_m
        + sp.robot_uncertainty_m
    )


def reduced_speed_separation_m(
    scan: SafetyScan, dt_s: float, radius_m: float, v_max_m_s: float, params: GraspParams = DEFAULT
) -> float:
    """The sensed separation below which the tool is held to the reduced speed, so that
    it is slow whenever the person is truly within ``radius_m`` (ISO 10218-1 5.10.5's
    0.25 m/s in the installation's 0.5 m): ``radius_m`` plus the person's travel over
    the reaction time (``v_h T_r``, as in :func:`protective_separation_m`), the tool's
    travel over one control step at full speed and the two position uncertainties.

    References
    ----------
    ISO/TS 15066:2016 Sec. 5.5.4 (the same reaction-time terms as S_p).
    """
    sp = params.safety
    T_r = scan.period_s + scan.latency_s + dt_s
    return (
        radius_m
        + sp.human_speed_m_s * T_r
        + v_max_m_s * dt_s
        + sp.sensor_uncertainty_m
        + sp.robot_uncertainty_m
    )


def separation_m(scan: SafetyScan, robot_points_a_m: np.ndarray) -> float:
    """The smallest distance (m) between the scan's points and the robot's points (the
    tool, the flange), both in the arm's frame; inf when the scan is empty."""
    if len(scan.points_a_m) == 0:
        return float("inf")
    d = scan.points_a_m[:, None, :] - np.asarray(robot_points_a_m)[None, :, :]
    return float(np.sqrt(np.min(np.sum(d * d, axis=2))))


class FaultMonitor:
    """The events of one trial and the checks that raise the named stops."""

    def __init__(self, params: GraspParams = DEFAULT) -> None:
        self.params = params
        self.events: list[dict] = []
        self.state = "full speed"
        self.reduced = False
        self._q: np.ndarray | None = None
        self._step_rad: np.ndarray | None = None
        self._frame: np.ndarray | None = None
        self._same = 0
        self._moved_same_m = 0.0  # the camera's motion since the frame last changed

    def log(self, t_s: float, kind: str, value: float, unit: str, state: str) -> None:
        self.state = state
        self.events.append(
            {
                "t_s": round(float(t_s), 3),
                "kind": kind,
                "value": round(float(value), 4),
                "unit": unit,
                "state": state,
            }
        )

    def stop(self, t_s: float, kind: str, value: float, unit: str, state: str, detail: str) -> None:
        self.log(t_s, kind, value, unit, state)
        raise FaultStop(state, detail)

    # -- speed and separation ---------------------------------------------------------

    def separation(
        self,
        scan: SafetyScan,
        robot_points_a_m: np.ndarray,
        t_s: float,
        radius_m: float,
        v_reduced_m_s: float,
        v_max_m_s: float,
        dt_s: float,
    ) -> bool:
        """Whether the tool must keep to the reduced speed for the sensed separation;
        raises the protective stop inside S_p (at the reduced speed: the arm is slow
        wherever S_p applies). Logs each change of zone."""
        d = separation_m(scan, robot_points_a_m)
        if d < protective_separation_m(scan, dt_s, v_reduced_m_s, self.params):
            self.stop(
                t_s, "separation", d, "m", "protective stop", f"a person {d:.2f} m from the tool"
            )
        near = d < reduced_speed_separation_m(scan, dt_s, radius_m, v_max_m_s, self.params)
        if near != self.reduced:
            self.reduced = near
            self.log(
                t_s, "separation", min(d, 99.0), "m", "reduced speed" if near else "full speed"
            )
        return near

    # -- encoders ---------------------------------------------------------------------

    def encoders(self, q: np.ndarray, t_s: float) -> None:
        """An encoder reading against the last one and the joint step commanded since:
        a joint that moved more than the commanded step allows by
        ``params.safety.encoder_jump_rad`` is a jump (the controllers' lag and noise
        move a joint by less than one commanded step's worth)."""
        q = np.asarray(q, dtype=float)
        if self._q is not None:
            step = self._step_rad if self._step_rad is not None else np.zeros_like(q)
            off = np.abs(q - self._q) - np.abs(step)
            j = int(np.argmax(off))
            if off[j] > self.params.safety.encoder_jump_rad:
                self.stop(
                    t_s,
                    "encoder",
                    float(q[j] - self._q[j]),
                    "rad",
                    "encoder jump",
                    f"joint {j + 1} read {q[j] - self._q[j]:+.3f} rad in one step",
                )
        self._q = q.copy()
        self._step_rad = None

    def commanded(self, step_rad: np.ndarray) -> None:
        """The joint step commanded after the last reading (qdot dt)."""
        self._step_rad = np.asarray(step_rad, dtype=float)

    # -- the wrist camera -------------------------------------------------------------

    def wrist_frame(self, img: np.ndarray, moved_m: float, t_s: float) -> None:
        """A wrist frame: black (uniform and dark), or the same bytes as the last frame
        for ``params.safety.frozen_frames`` frames while the camera was commanded to move
        at least ``params.safety.frozen_motion_m`` in all since the frame last changed
        (``moved_m``: since the previous frame; every real frame of a moving camera
        differs: sensor noise, motion; a still camera's frames may repeat with ideal
        sensors, and a frame taken before and after a gross motion counts as moved)."""
        sp = self.params.safety
        g = img.astype(np.float32)
        mean, std = float(g.mean()), float(g.std())
        if mean < sp.black_mean and std < sp.black_std:
            self.stop(
                t_s,
                "wrist image",
                mean,
                "grey level",
                "wrist camera black",
                f"mean grey {mean:.1f}, std {std:.1f}",
            )
        if self._frame is not None and np.array_equal(img, self._frame):
            self._same += 1
            self._moved_same_m += float(moved_m)
            if self._same >= sp.frozen_frames and self._moved_same_m >= sp.frozen_motion_m:
                self.stop(
                    t_s,
                    "wrist image",
                    self._same,
                    "identical frames",
                    "wrist camera frozen",
                    f"{self._same} frames unchanged while the camera moved",
                )
        else:
            self._same, self._moved_same_m = 0, 0.0
        self._frame = img


def kinect_depth(kinect: object) -> np.ndarray:
    """One Kinect frame's depth for :class:`KinectWatch` (which reads nothing else):
    the camera's ``capture_depth()`` where it has one (a simulated Kinect renders then
    no colour image nobody looks at), else ``capture().depth_m``."""
    grab = getattr(kinect, "capture_depth", None)
    return grab() if grab is not None else kinect.capture().depth_m


class KinectWatch:
    """The Kinect's view of the selected object during the servo, against the frame the
    object was detected in: the view blocked (much more of the image without depth than
    in the reference) or the object moved (its box in the image now sees deeper than the
    object's top: the table where the object stood; the arm passing in front only makes
    pixels nearer).

    Parameters
    ----------
    depth_ref_m : (H, W) array
        The detection's depth frame (0: no reading).
    bbox_px : (u0, v0, u1, v1)
        The object's box in it (inclusive).
    height_m : float
        The object's height above the table.
    """

    def __init__(
        self,
        depth_ref_m: np.ndarray,
        bbox_px: tuple,
        height_m: float,
        params: GraspParams = DEFAULT,
    ) -> None:
        self.params = params
        self.ref = np.asarray(depth_ref_m, dtype=np.float32)
        self.bbox = tuple(int(v) for v in bbox_px)
        self.height_m = float(height_m)
        self.ref_invalid = float(np.mean(self.ref <= 0))
        self.last_t_s = -np.inf

    def due(self, t_s: float) -> bool:
        return t_s - self.last_t_s >= self.params.safety.kinect_every_s

    def check(self, depth_m: np.ndarray, t_s: float, monitor: FaultMonitor) -> None:
        """One Kinect depth frame; raises ``kinect blocked`` or ``object moved``."""
        sp = self.params.safety
        self.last_t_s = t_s
        invalid = float(np.mean(depth_m <= 0))
        if invalid - self.ref_invalid > sp.kinect_blocked_fraction:
            monitor.stop(
                t_s,
                "kinect depth",
                invalid,
                "fraction without depth",
                "kinect blocked",
                f"{100 * invalid:.0f} % of the image without depth",
            )
        u0, v0, u1, v1 = self.bbox
        ref = self.ref[v0 : v1 + 1, u0 : u1 + 1]
        now = depth_m[v0 : v1 + 1, u0 : u1 + 1]
        valid = (ref > 0) & (now > 0)
        if not np.any(valid):
            return
        thr = max(sp.moved_depth_m, 0.5 * self.height_m)
        deeper = float(np.mean(now[valid] > ref[valid] + thr))
        if deeper > sp.moved_fraction:
            monitor.stop(
                t_s,
                "kinect depth",
                deeper,
                "fraction of the box deeper",
                "object moved",
                f"{100 * deeper:.0f} % of the object's box sees past it",
            )
