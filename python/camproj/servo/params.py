"""The grasping stage's parameters, as data (seed Sec. 4, 5.3).

One frozen dataclass per concern; :class:`GraspParams` gathers them and every function
of :mod:`camproj.servo` takes one (``DEFAULT`` when not given). Which of these were
chosen by looking at results, and on which scenes: ``docs/parameters.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class ArrowParams:
    """The projected arrow the servo runs on (Sec. 3.4, 4.3)."""

    stroke_m: float = 0.007  # thin enough for one Hough line per stroke
    clearance_m: float = 0.05  # tip to the object's reach: clear of what the object hides
    min_length_m: float = 0.09
    lengths_m: tuple[float, ...] = (0.16, 0.14, 0.12, 0.10, 0.08)  # longest first
    goal_margin_px: float = 30.0  # the goal image's vertices this far inside the image
    head_deg: float = 45.0  # a wider head than the numbers' arrows: c, d farther apart
    hough_threshold: int = 40  # grey levels of the lit-minus-blanked difference


@dataclass(frozen=True)
class DotParams:
    """The four dots the servo tracks (Sec. 5.3: only the arrow's vertices shown)."""

    radius_m: float = 0.004  # each dot a circle of this radius on the table
    search_px: float = 40.0  # a Hough vertex looks this far for its dot
    kinect_window_px: int = 5  # the Kinect's lit check: window half size
    lit_fraction: float = 0.6  # a dot with less light than this of the brightest is shadowed


@dataclass(frozen=True)
class ServoParams:
    """The control loop (Sec. 4, the seed's SIPVS and the ViSP baselines)."""

    gain: float = 1.0
    dt_s: float = 0.05  # control period
    max_steps: int = 400
    pregrasp_m: float = 0.10  # the servo's goal: the grasp pose raised along the approach
    converged_px: float = 1.0
    converged_m: float = 0.002
    converged_deg: float = 0.3
    settled_s: float = 1.0  # no progress on the image error this long ...
    settled_px: float = 3.0  # ... below this: the run has settled (the seed's residual)
    lost_frames: int = 3  # consecutive frames without all four points: features lost


@dataclass(frozen=True)
class StartParams:
    """Where a trial starts: the arm at its ready configuration (the Panda's usual
    ``q_ready`` of franka_ros / libfranka's examples: 0, −π/4, 0, −3π/4, 0, π/2, π/4 rad),
    set before the scene is sensed. ``backoff_*``: the older start (the goal backed off
    along the optical axis, perturbed), kept for comparison."""

    ready_q: tuple[float, ...] = (0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0,
                                  1.5707963267948966, 0.7853981633974483)  # fmt: skip
    backoff_m: float = 0.12
    # hard starts (camproj.servo.starts): the distribution around the goal
    hard_distance_m: tuple[float, float] = (0.20, 0.50)
    hard_roll_deg: float = 90.0
    hard_flip_deg: tuple[float, float] = (150.0, 180.0)
    hard_flip_every: int = 5  # start seeds 4, 9, 14, ... draw from the flip set
    hard_tilt_deg: float = 30.0
    hard_margin_px: float = 20.0
    hard_draws: int = 60
    shift_m: float = 0.03
    roll_deg: float = 20.0
    tilt_deg: float = 6.0


@dataclass(frozen=True)
class ViewParams:
    """The gross motion's viewpoint (:mod:`camproj.servo.viewpoint`): candidates above the
    arrow's centre, in order of preference."""

    heights_m: tuple[float, ...] = (0.32, 0.38, 0.45, 0.52)
    turns_deg: tuple[float, ...] = (0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0, 180.0)
    tilts_deg: tuple[float, ...] = (0.0, 15.0, 30.0)
    margin_px: float = 60.0  # every vertex this far inside the predicted image
    joint_room: float = 0.08  # take the first candidate with this much joint room


@dataclass(frozen=True)
class MotionParams:
    """Twists to joint velocities, speed limits, and the motion after the servo."""

    v_max_m_s: float = 0.5  # tool speed bound everywhere
    v_person_m_s: float = 0.25  # within the installation's person radius (ISO 10218-1)
    damping: float = 0.02  # damped least squares
    null_gain: float = 0.5  # joint-limit avoidance in the null space, rad/s at a limit
    descent_m_s: float = 0.05
    lift_m: float = 0.15
    lift_m_s: float = 0.15
    held_min_m: float = 0.004  # a closed gripper narrower than this holds nothing
    open_m: float = 0.08  # the gripper's opening before the grasp
    clearance_m: float = 0.0  # an object wider than the opening less this is refused
    close_wait_s: float = 1.0  # the fingers closing
    release_wait_s: float = 0.5
    # every motion keeps to this share of the tool's speed bound, after the joints'
    # measured rate gain (ArmMotion.rate_gain) is taken out: what is left covers the
    # gain's estimate and the Jacobian's linearisation over a step
    speed_margin: float = 0.9
    # the same in the person zone: ISO 10218-1's bound admits no overshoot
    person_speed_margin: float = 0.95
    # the joints' rate gain (true joint rate over the commanded, in steady motion) assumed
    # until the encoders have measured it (ArmMotion._observe): above the 1.083 measured
    # on the empty rig (realistic joints, tests/test_ready.py), so the first steps of a
    # trial err slow; the estimate is kept within [1, rate_gain_max]
    rate_gain_prior: float = 1.1
    rate_gain_max: float = 1.3
    # the reduced speed starts this much earlier (s at full speed) than one control step
    # before the person zone: the joints' lag in slowing down (0.34 m/s measured on
    # entering the zone in scene 14001's carry with none)
    zone_lead_s: float = 0.15
    # gross (joint-space) motions: the share of the joints' rate and acceleration limits
    # they use, and the longest one allowed
    joint_speed_fraction: float = 1.0
    gross_max_s: float = 20.0


@dataclass(frozen=True)
class SafetyParams:
    """Speed and separation monitoring (ISO/TS 15066 Sec. 5.5.4, Eq. 1) with the rig's
    safety sensor, and the plausibility checks of the other sensors
    (:mod:`camproj.servo.safety`; the distances chosen: ``docs/reliability.md``)."""

    human_speed_m_s: float = 2.0  # ISO 13855 K for a separation <= 0.5 m (v_h)
    stop_time_s: float = 0.06  # T_s: the arm's stop from 0.25 m/s (measured, docs)
    stop_distance_m: float = 0.006  # S_s over T_s (measured, docs)
    intrusion_m: float = 0.048  # C = 8 (d - 14) mm, ISO 13855, detection capability 20 mm
    sensor_uncertainty_m: float = 0.03  # Z_d: 3 sigma of the sensor's 1 cm noise
    robot_uncertainty_m: float = 0.01  # Z_r: the arm model's error at the tool, margin
    encoder_jump_rad: float = 0.1  # a reading this far past the commanded step is a jump
    black_mean: float = 8.0  # a wrist frame darker than this on average ...
    black_std: float = 4.0  # ... and this uniform is black
    frozen_frames: int = 2  # consecutive identical frames while the camera moved
    frozen_motion_m: float = 1e-5  # ... commanded to move this much (m) per frame
    kinect_every_s: float = 0.5  # the Kinect watch's period during the servo
    kinect_blocked_fraction: float = 0.5  # more of the image without depth than before
    moved_fraction: float = 0.2  # of the object's box now seeing deeper: moved
    moved_depth_m: float = 0.015  # deeper by at least this (or half the object's height)


@dataclass(frozen=True)
class GraspParams:
    arrow: ArrowParams = field(default_factory=ArrowParams)
    dots: DotParams = field(default_factory=DotParams)
    servo: ServoParams = field(default_factory=ServoParams)
    start: StartParams = field(default_factory=StartParams)
    view: ViewParams = field(default_factory=ViewParams)
    motion: MotionParams = field(default_factory=MotionParams)
    safety: SafetyParams = field(default_factory=SafetyParams)


DEFAULT = GraspParams()
