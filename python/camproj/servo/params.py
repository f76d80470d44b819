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
    """Where a servo run starts: the goal backed off along the optical axis, perturbed
    for the study's several start poses."""

    backoff_m: float = 0.12
    shift_m: float = 0.03
    roll_deg: float = 20.0
    tilt_deg: float = 6.0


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
    close_wait_s: float = 1.0  # the fingers closing
    release_wait_s: float = 0.5


@dataclass(frozen=True)
class GraspParams:
    arrow: ArrowParams = field(default_factory=ArrowParams)
    dots: DotParams = field(default_factory=DotParams)
    servo: ServoParams = field(default_factory=ServoParams)
    start: StartParams = field(default_factory=StartParams)
    motion: MotionParams = field(default_factory=MotionParams)


DEFAULT = GraspParams()
