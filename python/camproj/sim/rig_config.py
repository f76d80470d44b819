"""Geometry and optics of the simulated rig, in the table frame.

The table frame (docs/frames.md): origin at the centre of the table-top surface, z up,
y pointing away from the camera-projector rig, x completing a right-handed frame. The
PyBullet world coincides with it, so the table top is the plane z = 0.

The layout follows the seed's Fig. 2: a Kinect-like RGB-D camera and a DLP projector
side by side in front of the table, tilted down toward it; a 7-dof arm with a wrist
camera opposite them, beyond the workspace; the person at the right of the table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from camproj.errors import SceneError
from camproj.frames import look_at
from camproj.rig.protocols import Intrinsics
from camproj.sim.sensors import SENSOR_MODES, SensorModel


@dataclass(frozen=True)
class ViewConfig:
    """A pinhole device on the rig: pose by position and aim point in the table frame."""

    position_table: tuple[float, float, float]
    target_table: tuple[float, float, float]
    width_px: int
    height_px: int
    hfov_deg: float

    @property
    def intrinsics(self) -> Intrinsics:
        return Intrinsics.from_hfov(self.width_px, self.height_px, self.hfov_deg)

    @property
    def T_table_view(self) -> np.ndarray:
        """Pose of the device's optical frame (OpenCV axes) in the table frame."""
        return look_at(np.array(self.position_table), np.array(self.target_table))


@dataclass(frozen=True)
class LightingConfig:
    """Room light and projector brightness (relative radiometric units).

    ``room_gain`` scales the renderer's room-lit image (1 = as rendered);
    ``projector_irradiance`` is the irradiance of a full-white projector pixel on a
    surface 1 m away at normal incidence, in units where 1 saturates a white surface;
    ``projector_black_level`` is the fraction of white a DLP still emits for black.
    """

    room_gain: float = 1.0
    projector_irradiance: float = 1.6
    projector_black_level: float = 0.002
    # A lamp over the table (issue #20's uneven lighting): the room light is scaled by
    # lamp_floor + (1 - lamp_floor) exp(-r² / 2 lamp_sigma_m²), r the distance in the table
    # plane from (lamp_x_m, lamp_y_m) of the surface point seen; lamp_sigma_m = 0: no lamp.
    lamp_x_m: float = 0.0
    lamp_y_m: float = 0.0
    lamp_sigma_m: float = 0.0
    lamp_floor: float = 1.0


TABLECLOTH_PATTERNS = ("stripes", "checks")


@dataclass(frozen=True)
class TableclothConfig:
    """A printed tablecloth (issue #20): tiles of ``rgba`` over the table colour, flat
    (visual only, ``TABLECLOTH_LIFT_M`` above the top), stripes or checks of period
    ``period_m`` turned by ``yaw_deg`` about the table's z axis."""

    pattern: str = "stripes"
    period_m: float = 0.06
    rgba: tuple[float, float, float, float] = (0.55, 0.10, 0.12, 1.0)
    yaw_deg: float = 0.0


TABLECLOTH_KEYS = {"pattern", "period_m", "rgba", "yaw_deg"}
TABLECLOTH_LIFT_M = 0.0008  # a printed cloth is this thick: far below the table margin


@dataclass(frozen=True)
class RigConfig:
    table_size_m: tuple[float, float] = (1.0, 1.0)  # x, y extents of the table top
    table_thickness_m: float = 0.04
    table_height_m: float = 0.75  # table top above the floor
    table_rgba: tuple[float, float, float, float] = (0.72, 0.66, 0.56, 1.0)
    # default workspace on the table (x range, y range), metres
    workspace_x_m: tuple[float, float] = (-0.25, 0.25)
    workspace_y_m: tuple[float, float] = (-0.15, 0.15)
    kinect: ViewConfig = field(
        default_factory=lambda: ViewConfig((0.0, -0.72, 0.52), (0.0, 0.0, 0.0), 640, 480, 62.0)
    )
    projector: ViewConfig = field(
        default_factory=lambda: ViewConfig((0.16, -0.70, 0.58), (0.0, -0.03, 0.0), 1280, 800, 45.0)
    )
    # shadow map resolution rendered from the projector's pose (same frustum)
    projector_shadow_px: tuple[int, int] = (640, 400)
    wrist_camera_px: tuple[int, int] = (640, 480)
    wrist_camera_hfov_deg: float = 70.0
    arm_base_table: tuple[float, float, float] = (0.0, 0.43, 0.0)
    arm_base_yaw_deg: float = -90.0  # the arm faces the camera-projector rig
    handover_table: tuple[float, float, float] = (0.38, 0.05, 0.30)
    person_radius_m: float = 0.5  # reduced-speed zone around the hand-over location
    lighting: LightingConfig = field(default_factory=LightingConfig)
    tablecloth: TableclothConfig | None = None  # a patterned cloth on the table (issue #20)
    # "realistic": every device's sensor/actuator model on (camproj.sim.sensors,
    # docs/rig.md); "ideal": exact renders, joints and gripper, for comparison
    sensors: str = "realistic"
    sensor_model: SensorModel = field(default_factory=SensorModel)

    @property
    def realistic(self) -> bool:
        return self.sensors == "realistic"

    def with_sensors(self, mode: str | None) -> RigConfig:
        """This configuration in sensor mode ``mode`` (None: unchanged)."""
        if mode is None:
            return self
        if mode not in SENSOR_MODES:
            raise SceneError("sensors", f"expected one of {list(SENSOR_MODES)}, got {mode!r}")
        return replace(self, sensors=mode)

    def with_overrides(self, rig: dict, source: str | None = None) -> RigConfig:
        """Apply a scene file's optional ``camera``, ``projector``, ``lighting`` and
        ``sensors`` (``"realistic"`` or ``"ideal"``) and ``colour_noise_scale`` (the
        colour cameras' noise σ times this, ≥ 0, default 1) keys.

        Raises :class:`SceneError` naming the offending field.
        """
        cfg = self
        for key in ("camera", "projector"):
            if key in rig:
                base = cfg.kinect if key == "camera" else cfg.projector
                view = _override_view(base, rig[key], key, source)
                cfg = replace(cfg, **{"kinect" if key == "camera" else "projector": view})
        if "lighting" in rig:
            cfg = replace(cfg, lighting=_override_lighting(cfg.lighting, rig["lighting"], source))
        if "tablecloth" in rig:
            cfg = replace(cfg, tablecloth=_tablecloth(rig["tablecloth"], source))
        if "sensors" in rig:
            mode = rig["sensors"]
            if not isinstance(mode, str) or mode not in SENSOR_MODES:
                raise SceneError(
                    "sensors", f"expected one of {list(SENSOR_MODES)}, got {mode!r}", source
                )
            cfg = replace(cfg, sensors=mode)
        if "colour_noise_scale" in rig:
            # both colour cameras' shot + read noise times this factor (default 1: the
            # documented cameras, docs/rig.md); realistic mode only (ideal has none)
            scale = rig["colour_noise_scale"]
            ok = isinstance(scale, (int, float)) and not isinstance(scale, bool)
            if not (ok and _finite(scale) and scale >= 0):
                raise SceneError(
                    "colour_noise_scale", f"expected a finite number >= 0, got {scale!r}", source
                )
            cfg = replace(cfg, sensor_model=cfg.sensor_model.with_colour_noise(scale))
        if "ideal_components" in rig:
            # the residual study's switch: these realistic models made ideal (issue 13)
            comps = rig["ideal_components"]
            if not (isinstance(comps, list) and all(isinstance(c, str) for c in comps)):
                raise SceneError("ideal_components", f"expected a list of names, got {comps!r}")
            try:
                cfg = replace(cfg, sensor_model=cfg.sensor_model.with_ideal(comps))
            except ValueError as e:
                raise SceneError("ideal_components", str(e), source) from None
        return cfg


VIEW_KEYS = {"position_table", "target_table", "hfov_deg", "resolution_px"}
LIGHTING_KEYS = {"room_gain", "projector_irradiance", "projector_black_level"}
LIGHTING_KEYS |= {"lamp_x_m", "lamp_y_m", "lamp_sigma_m", "lamp_floor"}


def _finite(v: int | float) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond the float range
        return False


def _vec3(value: object, field_name: str, source: str | None) -> tuple[float, float, float]:
    ok = isinstance(value, (list, tuple)) and len(value) == 3
    ok = ok and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and _finite(v) for v in value
    )
    if not ok:
        raise SceneError(field_name, "expected three finite numbers [x, y, z] in metres", source)
    return tuple(float(v) for v in value)  # type: ignore[return-value]


def _positive(value: object, field_name: str, source: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise SceneError(field_name, "expected a positive number", source)
    if not _finite(value):
        raise SceneError(field_name, f"expected a finite number, got {value!r}", source)
    return float(value)


def _override_view(base: ViewConfig, spec: object, key: str, source: str | None) -> ViewConfig:
    if not isinstance(spec, dict):
        raise SceneError(key, "expected an object", source)
    for k in spec:
        if k not in VIEW_KEYS:
            raise SceneError(f"{key}.{k}", f"unknown key (allowed: {sorted(VIEW_KEYS)})", source)
    view = base
    if "position_table" in spec:
        pos = _vec3(spec["position_table"], f"{key}.position_table", source)
        view = replace(view, position_table=pos)
    if "target_table" in spec:
        view = replace(
            view, target_table=_vec3(spec["target_table"], f"{key}.target_table", source)
        )
    if "hfov_deg" in spec:
        hfov = _positive(spec["hfov_deg"], f"{key}.hfov_deg", source)
        if hfov >= 170:
            raise SceneError(f"{key}.hfov_deg", "must be below 170 degrees", source)
        view = replace(view, hfov_deg=hfov)
    if "resolution_px" in spec:
        r = spec["resolution_px"]
        if not (
            isinstance(r, list) and len(r) == 2 and all(isinstance(v, int) and v >= 16 for v in r)
        ):
            raise SceneError(
                f"{key}.resolution_px", "expected [width, height], integers >= 16", source
            )
        view = replace(view, width_px=r[0], height_px=r[1])
    d = np.subtract(view.target_table, view.position_table)
    if np.linalg.norm(d) < 1e-6 or np.linalg.norm(np.cross(d, [0, 0, 1])) < 1e-6:
        raise SceneError(
            key, "the device must look at a target that is not straight below it", source
        )
    return view


def _override_lighting(base: LightingConfig, spec: object, source: str | None) -> LightingConfig:
    if not isinstance(spec, dict):
        raise SceneError("lighting", "expected an object", source)
    values = {}
    for k, v in spec.items():
        if k not in LIGHTING_KEYS:
            raise SceneError(
                f"lighting.{k}", f"unknown key (allowed: {sorted(LIGHTING_KEYS)})", source
            )
        if k in ("projector_black_level", "lamp_floor"):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v < 1:
                raise SceneError(f"lighting.{k}", "expected a number in [0, 1)", source)
            values[k] = float(v)
        elif k in ("lamp_x_m", "lamp_y_m"):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
                raise SceneError(f"lighting.{k}", "expected a finite number (metres)", source)
            values[k] = float(v)
        else:
            values[k] = _positive(v, f"lighting.{k}", source)
    return replace(base, **values)


def _tablecloth(spec: object, source: str | None) -> TableclothConfig:
    if not isinstance(spec, dict):
        raise SceneError("tablecloth", "expected an object", source)
    values: dict = {}
    for k, v in spec.items():
        if k not in TABLECLOTH_KEYS:
            raise SceneError(
                f"tablecloth.{k}", f"unknown key (allowed: {sorted(TABLECLOTH_KEYS)})", source
            )
        if k == "pattern":
            if v not in TABLECLOTH_PATTERNS:
                raise SceneError(
                    f"tablecloth.{k}", f"expected one of {TABLECLOTH_PATTERNS}", source
                )
            values[k] = v
        elif k == "period_m":
            values[k] = _positive(v, f"tablecloth.{k}", source)
            if values[k] < 0.01:
                raise SceneError(f"tablecloth.{k}", "expected at least 0.01 m", source)
        elif k == "yaw_deg":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
                raise SceneError(f"tablecloth.{k}", "expected a finite number (degrees)", source)
            values[k] = float(v)
        else:
            ok = isinstance(v, (list, tuple)) and len(v) == 4
            ok = ok and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) and 0 <= c <= 1 for c in v
            )
            if not ok:
                raise SceneError(f"tablecloth.{k}", "expected four numbers in [0, 1]", source)
            values[k] = tuple(float(c) for c in v)
    return TableclothConfig(**values)
