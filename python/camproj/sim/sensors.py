"""Sensor and actuator models of the simulated rig: what hardware adds to the ideal render.

``RigConfig.sensors`` chooses ``"realistic"`` (the default: every model below on) or
``"ideal"`` (exact renders, exact joints, instant gripper: the simulator as it was).
The parameters are data (:class:`SensorModel` in :class:`camproj.sim.rig_config.RigConfig`),
documented with their sources in ``docs/rig.md``; every random draw comes from the
rig's sensor seed and a per-device frame counter, so a trial stays a pure function of
its seeds.

Colour cameras (:class:`ColourCameraModel`):

1. **Exposure and white-balance drift**: each frame's linear signal is scaled by a
   global gain ``1 + N(0, exposure_drift)`` and a per-channel gain
   ``1 + N(0, white_balance_drift)``.
2. **Shot and read noise** (the photon-transfer model of EMVA 1288, Sec. 2): the
   variance of a pixel of mean value I (DN) is ``read_noise_dn**2 + shot_gain_dn * I``;
   Gaussian, rounded and clipped to 8 bits.
3. **Lens distortion** (Brown–Conrady, OpenCV's ``(k1, k2, p1, p2, k3)``): the ideal
   pinhole render is resampled so that the scene point seen at ideal pixel ``p`` appears
   at ``K distort(K^-1 p)``: ``cv2.remap`` with a map computed once per device
   (:class:`LensDistortion`). Depth registered to the colour image goes through the
   same map (nearest sample).
4. Wrist camera only: **latency** (the image returned was exposed one control period
   ago) and **motion blur** (the image motion over the exposure time, a linear kernel
   along the displacement of the image centre's scene point; rotation about the
   optical axis is not modelled).

Projector (:class:`ProjectorOptics`): the light kernel has the gamma and black level;
vignetting and depth-dependent defocus blur are applied to the bitmap before the kernel
composites it (the kernel itself is unchanged, see :func:`projector_optical_bitmap`).

Arm and gripper (:class:`ArmModel`, :class:`GripperModel`): encoder noise, joint zero
offsets of the controller's kinematic model, joints tracking the commanded velocity
with a first-order lag within the Panda's velocity, acceleration and jerk limits, and
fingers of finite speed and force.

References
----------
EMVA Standard 1288, Release 3.1 (2016): the linear camera model, Sec. 2.
D. C. Brown, "Decentering distortion of lenses", Photogrammetric Engineering 32 (1966).
N. Burrus, "Kinect calibration" (2011), RGB camera parameters of a Kinect v1.
Franka Emika, "Robot and interface specifications" (FCI documentation), joint limits.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from camproj.rig.protocols import Intrinsics

SENSOR_MODES = ("realistic", "ideal")

# per-device streams of the sensor seed (frame k of device d draws from (seed, d, k))
STREAM_KINECT_RGB = 1
STREAM_WRIST = 2
STREAM_ENCODERS = 3
STREAM_RIG = 4  # fixed per-rig draws (joint offsets)


def check_mode(mode: object, field_name: str = "sensors") -> str:
    """``mode`` if it is ``"realistic"`` or ``"ideal"``, else ValueError naming the field."""
    if mode not in SENSOR_MODES:
        raise ValueError(f"{field_name}: expected one of {SENSOR_MODES}, got {mode!r}")
    return str(mode)


@dataclass(frozen=True)
class LensDistortion:
    """Brown–Conrady distortion, OpenCV's coefficient order (``p1``, ``p2`` tangential).

    Normalised ideal coordinates ``(x, y)``, ``r² = x² + y²`` map to
    ``x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)`` and
    ``y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y``.
    """

    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0

    @property
    def coefficients(self) -> np.ndarray:
        """``(k1, k2, p1, p2, k3)`` as OpenCV takes them."""
        return np.array([self.k1, self.k2, self.p1, self.p2, self.k3])

    @property
    def is_zero(self) -> bool:
        return not np.any(self.coefficients)

    def distort_normalised(self, xy: np.ndarray) -> np.ndarray:
        """Distorted normalised coordinates of ideal ones ``xy`` (..., 2)."""
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = 1 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))
        xd = x * radial + 2 * self.p1 * x * y + self.p2 * (r2 + 2 * x * x)
        yd = y * radial + self.p1 * (r2 + 2 * y * y) + 2 * self.p2 * x * y
        return np.stack([xd, yd], axis=-1)

    def undistort_normalised(self, xy_d: np.ndarray, iterations: int = 30) -> np.ndarray:
        """Ideal normalised coordinates of distorted ones (fixed-point iteration; within
        1e-6, under 0.001 px, over the image for the magnitudes used here)."""
        xy = np.array(xy_d, dtype=np.float64)
        for _ in range(iterations):
            xy = xy + (xy_d - self.distort_normalised(xy))
        return xy

    def source_map(self, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
        """For each pixel of the distorted image, the ideal-image pixel it shows
        (``map_x``, ``map_y`` float32 (H, W), for ``cv2.remap``).

        Raises ValueError when a pixel would need the ideal image beyond its border (a
        barrel distortion whose corners see outside the rendered pinhole view)."""
        K = intr.K
        u, v = np.meshgrid(np.arange(intr.width, dtype=np.float64), np.arange(intr.height))
        xy_d = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]], axis=-1)
        with np.errstate(all="ignore"):  # a lens the iteration cannot invert diverges
            xy = self.undistort_normalised(xy_d)
            mx = xy[..., 0] * K[0, 0] + K[0, 2]
            my = xy[..., 1] * K[1, 1] + K[1, 2]
        margin = 0.5
        if (
            not (np.all(np.isfinite(mx)) and np.all(np.isfinite(my)))
            or mx.min() < -margin
            or my.min() < -margin
            or mx.max() > intr.width - 1 + margin
            or my.max() > intr.height - 1 + margin
        ):
            raise ValueError(
                "distortion: the distorted image's corners see beyond the rendered view "
                "(use coefficients that enlarge the image, 1 + k1 r² + ... >= 1)"
            )
        return mx.astype(np.float32), my.astype(np.float32)

    def max_displacement_px(self, intr: Intrinsics) -> float:
        """The largest distance (px) between a pixel and where the distortion moves it."""
        mx, my = self.source_map(intr)
        u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
        return float(np.max(np.hypot(mx - u, my - v)))


@dataclass(frozen=True)
class ColourCameraModel:
    """Noise, drift and optics of a colour camera (8-bit DN; see the module docstring).

    ``read_noise_dn``: noise standard deviation at black (DN); ``shot_gain_dn``: the
    variance added per DN of signal (DN, the camera's conversion gain); so at mid-grey
    (128 DN) the noise is ``sqrt(read² + 128 gain)``. ``exposure_drift`` and
    ``white_balance_drift``: standard deviations of the per-frame global and
    per-channel gains (fractions). ``distortion``: its lens. ``exposure_s``: exposure
    time (motion blur), ``latency_s``: age of the image when returned (0: none).
    """

    read_noise_dn: float = 1.2
    shot_gain_dn: float = 0.04
    exposure_drift: float = 0.01
    white_balance_drift: float = 0.005
    distortion: LensDistortion = field(default_factory=LensDistortion)
    exposure_s: float = 0.0
    latency_s: float = 0.0

    def noise_sigma_dn(self, level_dn: float | np.ndarray) -> np.ndarray:
        """Standard deviation (DN) of the noise at mean level ``level_dn``."""
        return np.sqrt(self.read_noise_dn**2 + self.shot_gain_dn * np.asarray(level_dn))

    def scaled_noise(self, factor: float) -> ColourCameraModel:
        """The same camera with its noise standard deviation times ``factor``."""
        from dataclasses import replace

        return replace(
            self,
            read_noise_dn=self.read_noise_dn * factor,
            shot_gain_dn=self.shot_gain_dn * factor**2,
        )

    def expose(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Drift and noise on an 8-bit image (the optics come before, in :class:`ColourSensor`)."""
        gain = (1.0 + self.exposure_drift * rng.standard_normal()) * (
            1.0 + self.white_balance_drift * rng.standard_normal(3)
        )
        signal = rgb.astype(np.float32)
        signal *= gain.astype(np.float32)
        np.clip(signal, 0.0, 255.0, out=signal)
        # in place, the same float32 operations (and values) as
        # signal + sqrt(read² + gain signal) * N(0, 1)
        sigma = np.multiply(signal, np.float32(self.shot_gain_dn))
        sigma += np.float32(self.read_noise_dn**2)
        np.sqrt(sigma, out=sigma)
        noisy = rng.standard_normal(signal.shape, dtype=np.float32)
        noisy *= sigma
        noisy += signal
        np.rint(noisy, out=noisy)
        np.clip(noisy, 0, 255, out=noisy)
        return noisy.astype(np.uint8)


class ColourSensor:
    """One colour camera's optics and noise, bound to its image size (the distortion
    map is computed here, once)."""

    def __init__(self, model: ColourCameraModel, intr: Intrinsics) -> None:
        self.model = model
        self.intr = intr
        self._map = None if model.distortion.is_zero else model.distortion.source_map(intr)

    def distort(self, image: np.ndarray, nearest: bool = False) -> np.ndarray:
        """The ideal render ``image`` as the lens shows it (``nearest``: for depth)."""
        if self._map is None:
            return image
        interp = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        return cv2.remap(image, *self._map, interp, borderMode=cv2.BORDER_REPLICATE)

    def expose(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.model.expose(rgb, rng)


def motion_blur(image: np.ndarray, displacement_px: np.ndarray) -> np.ndarray:
    """Linear motion blur of ``image`` along ``displacement_px`` (the image motion over
    the exposure, px): the mean of the image shifted along the segment (a box kernel,
    ``cv2.filter2D``). Below half a pixel the image is returned unchanged."""
    d = np.asarray(displacement_px, dtype=float)
    length = float(np.hypot(*d))
    if length < 0.5:
        return image
    n = int(np.ceil(length)) + 1
    size = 2 * n + 1
    kernel = np.zeros((size, size), np.float32)
    for s in np.linspace(-0.5, 0.5, 4 * n + 1):
        x, y = n + s * d[0], n + s * d[1]
        x0, y0 = int(np.floor(x)), int(np.floor(y))
        fx, fy = x - x0, y - y0
        for dx, dy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)),
                          (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):  # fmt: skip
            kernel[y0 + dy, x0 + dx] += w
    kernel /= kernel.sum()
    return cv2.filter2D(image, -1, kernel, borderType=cv2.BORDER_REPLICATE)


@dataclass(frozen=True)
class ProjectorOptics:
    """The projector's optics between the bitmap and its light (see ``docs/rig.md``).

    The display's gamma (2.2) and black level (``LightingConfig.projector_black_level``)
    are in the light kernel already, in both modes. Realistic mode adds:
    ``vignetting``, the relative fall-off of light at the image corners (modelled as
    ``1 - vignetting (r / r_corner)²``, a fit of the ``cos⁴`` law's first term); and
    defocus: the lens is focused at ``focus_m`` (None: the table's distance along the
    projector's axis, as set up), a surface at distance ``z`` gets a blur circle of
    diameter ``aperture_m f_px |1/z - 1/focus|`` projector pixels (thin lens), applied
    as a Gaussian of a quarter of that standard deviation.
    """

    vignetting: float = 0.15
    focus_m: float | None = None
    aperture_m: float = 0.008

    def blur_sigma_px(self, z_m: np.ndarray, f_px: float, focus_m: float) -> np.ndarray:
        """Defocus blur's standard deviation (projector px) at distance ``z_m``."""
        z = np.maximum(np.asarray(z_m, dtype=np.float64), 1e-3)
        return 0.25 * self.aperture_m * f_px * np.abs(1.0 / z - 1.0 / focus_m)


_GAMMA = 2.2


DEFOCUS_LEVELS_PX = (0.0, 0.5, 1.0, 1.5, 2.5, 4.0)  # the blur levels of the optics, sigma px


def defocus_level(sigma_px: np.ndarray) -> np.ndarray:
    """Index into :data:`DEFOCUS_LEVELS_PX` of the level nearest each ``sigma_px`` (ties
    to the lower level, as ``argmin`` of the distances would)."""
    levels = np.asarray(DEFOCUS_LEVELS_PX)
    mids = 0.5 * (levels[1:] + levels[:-1])
    s = np.asarray(sigma_px, dtype=np.float64)
    # near a midpoint both distances are exact in float64 (Sterbenz: the levels are
    # within a factor 2 of it), so this is argmin's choice bit for bit
    idx = np.searchsorted(mids, s, side="left")
    return idx.astype(np.uint8)


class OpticalLevels:
    """One bitmap's linear light (gamma, vignetting) blurred at each defocus level and
    encoded back to 8 bits, each level made when first asked for: the per-depth part of
    :func:`projector_optical_bitmap` is then a per-pixel choice of level. Every pixel's
    value is exactly the one-shot function's (the encoding is per pixel)."""

    def __init__(self, bitmap: np.ndarray, optics: ProjectorOptics) -> None:
        self.bitmap = bitmap
        light = (bitmap.astype(np.float32) / 255.0) ** np.float32(_GAMMA)
        h, w = bitmap.shape[:2]
        u = (np.arange(w, dtype=np.float32) - (w - 1) / 2) / ((w - 1) / 2)
        v = (np.arange(h, dtype=np.float32) - (h - 1) / 2) / ((h - 1) / 2)
        fall = 1.0 - np.float32(optics.vignetting) * (u[None, :] ** 2 + v[:, None] ** 2) / 2.0
        self.light = light * (fall if light.ndim == 2 else fall[:, :, None])
        self._enc: dict[int, np.ndarray] = {}
        self.dark = not bitmap.any()  # no light: every level is black

    def level(self, i: int) -> np.ndarray:
        if i not in self._enc:
            sigma = DEFOCUS_LEVELS_PX[i]
            out = self.light if sigma == 0.0 else cv2.GaussianBlur(self.light, (0, 0), sigma)
            enc = 255.0 * np.clip(out, 0.0, 1.0) ** np.float32(1.0 / _GAMMA)
            self._enc[i] = np.clip(np.rint(enc), 0, 255).astype(np.uint8)
        return self._enc[i]

    def compose(self, idx: np.ndarray) -> np.ndarray:
        """The optical bitmap for per-pixel levels ``idx`` (:func:`defocus_level`)."""
        if self.dark:
            return np.zeros_like(self.bitmap)
        present = np.unique(idx)
        out = self.level(int(present[0])).copy()
        for i in present[1:]:
            sel = idx == i
            out[sel] = self.level(int(i))[sel]
        return out


def projector_optical_bitmap(
    bitmap: np.ndarray, optics: ProjectorOptics, sigma_px: np.ndarray
) -> np.ndarray:
    """The uint8 bitmap that, through the light kernel's gamma, emits what the real
    optics would: linear light ``(b/255)^2.2`` times the vignetting, blurred per depth
    band (``sigma_px``, (Hp, Wp): each projector pixel's defocus from the depth its ray
    meets; the image is blurred at a few levels, :data:`DEFOCUS_LEVELS_PX`, and each
    pixel takes the level nearest its sigma), encoded back to 8 bits (rounded: below
    0.5 DN in the darkest tones). :class:`OpticalLevels` keeps the levels of one
    bitmap for many depths.
    """
    return OpticalLevels(bitmap, optics).compose(defocus_level(sigma_px))


@dataclass(frozen=True)
class ArmModel:
    """The Panda's joints as its controller sees and drives them (``docs/rig.md``).

    ``encoder_noise_rad``: standard deviation of a joint reading; ``offset_max_deg``:
    the controller's kinematic model has each joint's zero off by a fixed amount drawn
    uniformly in ``±offset_max_deg`` per rig (unknown to the controller);
    ``lag_s``: time constant of the joints' first-order tracking of a commanded
    velocity; ``max_velocity_rad_s``, ``max_acceleration_rad_s2``, ``max_jerk_rad_s3``:
    the Panda's joint limits (Franka Control Interface documentation, "Limits for
    Panda").
    """

    encoder_noise_rad: float = 2e-5
    offset_max_deg: float = 0.3
    rig_seed: int = 0  # which physical arm: its offsets are fixed, not per trial
    lag_s: float = 0.03
    max_velocity_rad_s: tuple = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
    max_acceleration_rad_s2: tuple = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
    max_jerk_rad_s3: tuple = (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0)

    def joint_offsets_rad(self, seed: int, n: int = 7) -> np.ndarray:
        """The rig's fixed model errors (rad), drawn from ``seed``."""
        rng = np.random.default_rng([seed, STREAM_RIG])
        return np.radians(rng.uniform(-self.offset_max_deg, self.offset_max_deg, n))


class JointTracker:
    """Joint velocities that follow a command with a first-order lag, limited in
    velocity, acceleration and jerk (one physics step at a time)."""

    def __init__(self, model: ArmModel) -> None:
        self.model = model
        self.vmax = np.asarray(model.max_velocity_rad_s)
        self.amax = np.asarray(model.max_acceleration_rad_s2)
        self.jmax = np.asarray(model.max_jerk_rad_s3)
        self.v = np.zeros(len(self.vmax))
        self.a = np.zeros(len(self.vmax))

    def reset(self) -> None:
        self.v[:] = 0.0
        self.a[:] = 0.0

    def step(self, qdot_cmd: np.ndarray, dt_s: float) -> np.ndarray:
        """The joints' velocity after one step of ``dt_s`` toward ``qdot_cmd``."""
        cmd = np.clip(qdot_cmd, -self.vmax, self.vmax)
        a_want = (cmd - self.v) / max(self.model.lag_s, dt_s)
        a_want = np.clip(a_want, -self.amax, self.amax)
        a = self.a + np.clip(a_want - self.a, -self.jmax * dt_s, self.jmax * dt_s)
        v = np.clip(self.v + a * dt_s, -self.vmax, self.vmax)
        self.a, self.v = (v - self.v) / dt_s, v
        return v


@dataclass(frozen=True)
class GripperModel:
    """The Franka Hand's fingers: ``speed_m_s`` per finger, ``force_n`` per finger
    (Franka Hand data sheet: 70 N continuous for the pair, up to 0.05 m/s a finger...
    see ``docs/rig.md``)."""

    speed_m_s: float = 0.05
    force_n: float = 35.0


# the models the residual study switches to ideal one at a time (SensorModel.with_ideal)
IDEAL_COMPONENTS = ("latency", "motion_blur", "wrist_distortion", "joint_lag", "joint_offsets",
                    "encoder_noise")  # fmt: skip


@dataclass(frozen=True)
class SensorModel:
    """Every device's model; the defaults are the documented realistic rig."""

    kinect_rgb: ColourCameraModel = field(
        default_factory=lambda: ColourCameraModel(
            distortion=LensDistortion(k1=0.2645, k2=-0.8399, p1=-0.0020, p2=0.0014, k3=0.9119)
        )
    )
    wrist: ColourCameraModel = field(
        default_factory=lambda: ColourCameraModel(
            read_noise_dn=1.5,
            shot_gain_dn=0.06,
            distortion=LensDistortion(k1=0.10, k2=-0.10),
            exposure_s=0.010,
            latency_s=0.05,
        )
    )
    projector: ProjectorOptics = field(default_factory=ProjectorOptics)
    arm: ArmModel = field(default_factory=ArmModel)
    gripper: GripperModel = field(default_factory=GripperModel)

    def with_ideal(self, components: tuple | list) -> SensorModel:
        """This model with each of ``components`` (names of :data:`IDEAL_COMPONENTS`)
        made ideal, everything else as it is: the residual study's one-at-a-time switch
        (:mod:`camproj.trials.residual_study`). ``latency``: the wrist image is the
        current one; ``motion_blur``: no exposure smear; ``wrist_distortion``: a
        pinhole wrist lens; ``joint_lag``: joints follow the commanded velocity at once
        (no lag, acceleration or jerk limit; the velocity limits stay);
        ``joint_offsets``: the controller's kinematics exact; ``encoder_noise``: exact
        encoders. Raises ValueError naming an unknown component."""
        from dataclasses import replace

        bad = [c for c in components if c not in IDEAL_COMPONENTS]
        if bad:
            raise ValueError(
                f"ideal_components: unknown {bad}, expected some of {list(IDEAL_COMPONENTS)}"
            )
        wrist, arm = self.wrist, self.arm
        if "latency" in components:
            wrist = replace(wrist, latency_s=0.0)
        if "motion_blur" in components:
            wrist = replace(wrist, exposure_s=0.0)
        if "wrist_distortion" in components:
            wrist = replace(wrist, distortion=LensDistortion())
        if "joint_lag" in components:
            n = len(arm.max_acceleration_rad_s2)
            arm = replace(arm, lag_s=0.0, max_acceleration_rad_s2=(1e9,) * n,
                          max_jerk_rad_s3=(1e12,) * n)  # fmt: skip
        if "joint_offsets" in components:
            arm = replace(arm, offset_max_deg=0.0)
        if "encoder_noise" in components:
            arm = replace(arm, encoder_noise_rad=0.0)
        return replace(self, wrist=wrist, arm=arm)

    def with_colour_noise(self, scale: float) -> SensorModel:
        """This model with both colour cameras' shot and read noise standard deviation
        times ``scale`` (:meth:`ColourCameraModel.scaled_noise`; 0: no noise); their
        drift, lens, blur and latency unchanged. The rig file's ``colour_noise_scale``
        (:meth:`camproj.sim.rig_config.RigConfig.with_overrides`) sets it; the residual
        study (:mod:`camproj.trials.residual_study`) sweeps it."""
        from dataclasses import replace

        s = float(scale)
        if not (np.isfinite(s) and s >= 0.0):
            raise ValueError(f"colour_noise_scale: expected a finite number >= 0, got {scale!r}")
        return replace(
            self, kinect_rgb=self.kinect_rgb.scaled_noise(s), wrist=self.wrist.scaled_noise(s)
        )
