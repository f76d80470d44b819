"""The system calibration (seed Sec. 3.1, 3.2): what perception uses instead of truth.

A :class:`Calibration` holds the Kinect RGB intrinsics and distortion, the projector's
intrinsics (the projector as an inverse camera), the projector's pose ``T_p_w`` (it maps
Kinect-frame points into the projector frame; its rotation and translation are the
seed's ``R_p``, ``T_p``), and the table plane ``π`` in the Kinect frame ``w``.

The table plane is stored as ``plane_w = [n, d]`` with ``|n| = 1`` and ``n`` pointing up
(toward the camera), so that ``n·X + d`` is the height above the table, in metres, of a
Kinect-frame point ``X``: the seed's ``M^T π`` with ``π`` scaled and signed that way (its
Sec. 3.3 table removal, ``M^T π <= 0``, is then "height <= 0").

``T_w_table`` is the calibration's **own** table frame, computed from images and depth
alone: origin where the Kinect's optical axis meets ``π``, ``z = n`` (up), ``x`` the
Kinect's x axis projected onto ``π``, ``y = z × x`` (away from the camera). On the
default rig, whose Kinect looks at the table's centre with its x axis level, it
coincides with the simulator's table frame up to the calibration's error; in general it
is a different frame with the same plane.

Files are JSON (:meth:`Calibration.save`, :meth:`Calibration.load`); a malformed file
raises :class:`camproj.errors.InputError` naming the field at fault.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from camproj.errors import REASONS, CalibrationError, CamprojError, InputError  # noqa: F401
from camproj.frames import inv_T, transform_points
from camproj.rig.protocols import Intrinsics, RGBDFrame

FORMAT = "camproj-calibration"
VERSION = 1


@dataclass(frozen=True, eq=False)
class Calibration:
    """Intrinsics, projector pose and table plane of the camera-projector system.

    ``kinect``/``kinect_dist``: the Kinect RGB camera's pinhole intrinsics and its
    OpenCV distortion ``(k1, k2, p1, p2, k3)``. ``projector``/``projector_dist``: the
    same for the projector (an inverse camera). ``T_p_w``: 4x4, ``p_p = T_p_w p_w``.
    ``plane_w``: ``[nx, ny, nz, d]``, unit ``n`` up, ``n·X + d`` = height above the
    table (m). ``T_w_table``: the calibration's own table frame (module docstring).
    ``rms_kinect_px``, ``rms_projector_px``: reprojection RMS of the two solves.
    ``info``: provenance (views used, point counts, ...), free-form JSON.
    """

    kinect: Intrinsics
    kinect_dist: np.ndarray
    projector: Intrinsics
    projector_dist: np.ndarray
    T_p_w: np.ndarray
    plane_w: np.ndarray
    T_w_table: np.ndarray
    rms_kinect_px: float
    rms_projector_px: float
    info: dict = field(default_factory=dict)

    # -- geometry ---------------------------------------------------------------------
    @property
    def normal_w(self) -> np.ndarray:
        """Unit normal of the table plane in the Kinect frame, pointing up."""
        return np.asarray(self.plane_w[:3], dtype=float)

    @property
    def T_w_p(self) -> np.ndarray:
        """Pose of the projector in the Kinect frame."""
        return inv_T(self.T_p_w)

    @property
    def T_table_w(self) -> np.ndarray:
        """Pose of the Kinect in the calibration's table frame."""
        return inv_T(self.T_w_table)

    def height_above_table(self, X_w: np.ndarray) -> np.ndarray:
        """Height (m) above the table plane of Kinect-frame points ``X_w`` (..., 3)."""
        X = np.asarray(X_w, dtype=float)
        return X @ self.plane_w[:3] + self.plane_w[3]

    def deproject(self, uv: np.ndarray, z_m: np.ndarray) -> np.ndarray:
        """Kinect-frame points (N, 3) of distorted Kinect pixels ``uv`` (N, 2) at depth
        ``z_m`` (N,) along the optical axis (seed Eq. 1, ``M = [x z, y z, z]``)."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        xy = cv2.undistortPoints(uv, self.kinect.K, self.kinect_dist).reshape(-1, 2)
        z = np.asarray(z_m, dtype=float).reshape(-1)
        return np.column_stack([xy[:, 0] * z, xy[:, 1] * z, z])

    def undistort_frame(self, frame: RGBDFrame) -> RGBDFrame:
        """The Kinect frame as a pinhole camera of intrinsics ``kinect`` would see it: the
        colour resampled bilinearly and the registered depth by nearest sample (depth is
        not interpolated across edges) through the estimated distortion ``kinect_dist``
        (``cv2.initUndistortRectifyMap``, computed once per calibration). The stages after
        capture (detection, its C++ kernels, the pattern design) take pinhole pixels;
        with zero distortion the frame is returned as it is. The seed's Eq. 1 lifts
        undistorted pixels (Sec. 3.1)."""
        if not np.any(self.kinect_dist):
            return frame
        h, w = frame.depth_m.shape
        key = (w, h)
        maps = self.__dict__.setdefault("_undistort_maps", {})
        if key not in maps:
            maps[key] = cv2.initUndistortRectifyMap(
                self.kinect.K, self.kinect_dist, None, self.kinect.K, (w, h), cv2.CV_32FC1
            )
        mx, my = maps[key]
        rgb = cv2.remap(frame.rgb, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        depth = cv2.remap(frame.depth_m, mx, my, cv2.INTER_NEAREST, borderValue=0.0)
        return RGBDFrame(rgb=rgb, depth_m=depth, intrinsics=self.kinect)

    def pixel_rays(self, uv: np.ndarray) -> np.ndarray:
        """Kinect-frame rays ``[x, y, 1]`` (N, 3) of distorted Kinect pixels ``uv``."""
        return self.deproject(uv, np.ones(len(np.asarray(uv).reshape(-1, 2))))

    def intersect_table(self, uv: np.ndarray, height_m: float = 0.0) -> np.ndarray:
        """Kinect-frame points (N, 3) where the rays of pixels ``uv`` meet the plane
        ``height_m`` above the table (NaN where a ray is parallel to it or behind)."""
        rays = self.pixel_rays(uv)
        denom = rays @ self.plane_w[:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (height_m - self.plane_w[3]) / denom
        s = np.where((np.abs(denom) > 1e-12) & (s > 0), s, np.nan)
        return rays * s[:, None]

    def project_to_projector(self, X_w: np.ndarray) -> np.ndarray:
        """Projector pixels (N, 2) that light the Kinect-frame points ``X_w`` (N, 3)."""
        X = np.asarray(X_w, dtype=np.float64).reshape(-1, 3)
        rvec, _ = cv2.Rodrigues(self.T_p_w[:3, :3])
        uv, _ = cv2.projectPoints(
            X, rvec, self.T_p_w[:3, 3].copy(), self.projector.K, self.projector_dist
        )
        return uv.reshape(-1, 2)

    def table_to_w(self, X_table: np.ndarray) -> np.ndarray:
        """Points in the calibration's table frame to the Kinect frame."""
        return transform_points(self.T_w_table, X_table)

    # -- files ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "version": VERSION,
            "kinect": self.kinect.to_dict(),
            "kinect_dist": [float(v) for v in self.kinect_dist],
            "projector": self.projector.to_dict(),
            "projector_dist": [float(v) for v in self.projector_dist],
            "T_p_w": np.asarray(self.T_p_w, dtype=float).tolist(),
            "plane_w": [float(v) for v in self.plane_w],
            "T_w_table": np.asarray(self.T_w_table, dtype=float).tolist(),
            "rms_kinect_px": float(self.rms_kinect_px),
            "rms_projector_px": float(self.rms_projector_px),
            "info": _jsonable(self.info),
        }

    @staticmethod
    def from_dict(data: object, source: str | None = None) -> Calibration:
        """Parse :meth:`to_dict`'s output; raises :class:`InputError` naming the field."""
        if not isinstance(data, dict):
            raise InputError("(top level)", "expected a JSON object", source)
        fmt = data.get("format", FORMAT)
        if fmt != FORMAT:
            raise InputError("format", f"expected {FORMAT!r}, got {fmt!r}", source)
        version = data.get("version", VERSION)
        if version != VERSION:
            raise InputError("version", f"unsupported version {version!r}", source)
        known = {
            "format", "version", "kinect", "kinect_dist", "projector", "projector_dist",
            "T_p_w", "plane_w", "T_w_table", "rms_kinect_px", "rms_projector_px", "info",
        }  # fmt: skip
        for k in data:
            if k not in known:
                raise InputError(str(k), f"unknown key (allowed: {sorted(known)})", source)
        kinect = _intrinsics(data, "kinect", source)
        projector = _intrinsics(data, "projector", source)
        kinect_dist = _array(data, "kinect_dist", (5,), source)
        projector_dist = _array(data, "projector_dist", (5,), source)
        T_p_w = _rigid(data, "T_p_w", source)
        T_w_table = _rigid(data, "T_w_table", source)
        plane = _array(data, "plane_w", (4,), source)
        if abs(np.linalg.norm(plane[:3]) - 1.0) > 1e-6:
            raise InputError("plane_w", "the normal [0:3] must have unit length", source)
        if plane[3] <= 0:
            raise InputError(
                "plane_w", "d must be positive (the Kinect lies above the table)", source
            )
        if abs(float(T_w_table[:3, 2] @ plane[:3]) - 1.0) > 1e-6:
            raise InputError("T_w_table", "its z axis must be the plane's normal", source)
        rms_k = _number(data, "rms_kinect_px", source)
        rms_p = _number(data, "rms_projector_px", source)
        info = data.get("info", {})
        if not isinstance(info, dict):
            raise InputError("info", "expected an object", source)
        return Calibration(
            kinect=kinect,
            kinect_dist=kinect_dist,
            projector=projector,
            projector_dist=projector_dist,
            T_p_w=T_p_w,
            plane_w=plane,
            T_w_table=T_w_table,
            rms_kinect_px=rms_k,
            rms_projector_px=rms_p,
            info=info,
        )

    def save(self, path: str | Path) -> None:
        """Write the calibration as JSON (atomically: a whole file or none)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        tmp.replace(path)

    @staticmethod
    def load(path: str | Path) -> Calibration:
        """Read a calibration file; raises :class:`InputError` for a malformed one."""
        source = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as e:
            raise InputError("(file)", f"cannot read: {e.strerror or e}", source) from e
        except UnicodeDecodeError as e:
            raise InputError("(file)", f"not UTF-8 text: {e.reason}", source) from e
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise InputError("(file)", f"not valid JSON: {e}", source) from e
        return Calibration.from_dict(data, source)


# -- parsing helpers -------------------------------------------------------------------
def _is_number(v: object) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond the float range
        return False


def _get(data: dict, key: str, source: str | None) -> object:
    if key not in data:
        raise InputError(key, "required field is missing", source)
    return data[key]


def _number(data: dict, key: str, source: str | None) -> float:
    v = _get(data, key, source)
    if not _is_number(v):
        raise InputError(key, f"expected a finite number, got {v!r}", source)
    return float(v)


def _array(data: dict, key: str, shape: tuple[int, ...], source: str | None) -> np.ndarray:
    v = _get(data, key, source)
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError, OverflowError):
        a = None
    if a is None or a.shape != shape or _has_non_numbers(v):
        want = " x ".join(str(s) for s in shape)
        raise InputError(key, f"expected a {want} array of numbers", source)
    if not np.all(np.isfinite(a)):
        raise InputError(key, "values must be finite", source)
    return a


def _has_non_numbers(v: object) -> bool:
    if isinstance(v, list):
        return any(_has_non_numbers(x) for x in v)
    return not _is_number(v)


def _rigid(data: dict, key: str, source: str | None) -> np.ndarray:
    T = _array(data, key, (4, 4), source)
    R = T[:3, :3]
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-9):
        raise InputError(key, "the last row must be [0, 0, 0, 1]", source)
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise InputError(key, "the upper-left 3 x 3 must be a rotation", source)
    return T


def _intrinsics(data: dict, key: str, source: str | None) -> Intrinsics:
    v = _get(data, key, source)
    if not isinstance(v, dict):
        raise InputError(key, "expected an object with width, height, fx, fy, cx, cy", source)
    vals = {}
    for k in ("width", "height"):
        x = v.get(k)
        if k not in v:
            raise InputError(f"{key}.{k}", "required field is missing", source)
        if isinstance(x, bool) or not isinstance(x, int) or x < 1:
            raise InputError(f"{key}.{k}", f"expected a positive integer, got {x!r}", source)
        vals[k] = x
    for k in ("fx", "fy", "cx", "cy"):
        if k not in v:
            raise InputError(f"{key}.{k}", "required field is missing", source)
        x = v[k]
        if not _is_number(x):
            raise InputError(f"{key}.{k}", f"expected a finite number, got {x!r}", source)
        if k in ("fx", "fy") and x <= 0:
            raise InputError(f"{key}.{k}", f"must be positive, got {x!r}", source)
        vals[k] = float(x)
    extra = set(v) - {"width", "height", "fx", "fy", "cx", "cy"}
    if extra:
        raise InputError(f"{key}.{sorted(extra)[0]}", "unknown key", source)
    return Intrinsics(**vals)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    return x
