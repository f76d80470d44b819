"""``--rerun FILE.rrd``: a 3-D recording of a session with the Rerun SDK (``camproj[rerun]``).

One module logs for every session (``detect``, ``select``, ``grasp``, the COERSU and
gross-to-fine commands, one trial of a study), on one timeline ``frame`` (a sequence
that each logged moment advances). The 3-D root ``world`` is the Kinect's optical
frame ``w`` (OpenCV axes, docs/frames.md), so everything is shown as the system sees
it: the Kinect's colour and depth (``world/kinect/image/{rgb,depth}``), the coloured
point cloud (``world/cloud``), the table plane (``world/table``), each object's frame
and footprint (``world/objects/N``, ``world/footprints/N``), the patterns on the table
(``world/patterns/N``) and the projector with its bitmap (``world/projector``), the
wrist view with the tracked and goal points (``world/wrist/image/...``), the camera's
and tool's trajectories (``world/trajectory/{camera,tool}``), the arm's links
(``world/arm``) and the errors as time series (``errors/...``).

Poses of the wrist camera, tool and arm come from the arm's encoders through the
hand–eye calibration's ``T_w_a`` (the system's estimate, not the simulator's truth);
the arm's link origins are read from the simulated arm where it offers them. Rerun is
imported only when a recording is asked for; without the package the command stops
with one line naming ``--rerun`` and the extra to install. Open a recording with
``rerun FILE.rrd``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from camproj.errors import InputError
from camproj.rig.protocols import Intrinsics, RGBDFrame

TIMELINE = "frame"
CLOUD_STRIDE = 2  # every 2nd pixel of each axis goes into the point cloud
TABLE_HALF_M = 0.4  # the drawn table patch's half-size
JPEG_QUALITY = 90  # the wrist views' compression
ARM_LINKS = 9  # the simulated Panda's base (-1) to its hand (link 8)


def _import_rerun() -> object:
    try:
        import rerun as rr
    except ImportError as e:
        raise InputError(
            "--rerun", "needs the Rerun SDK: pip install 'camproj[rerun]' (rerun-sdk)"
        ) from e
    return rr


def check_path(path: str | Path) -> None:
    """Refuse, before any work, a ``--rerun`` that is not a FILE.rrd or that this
    environment cannot write (the SDK missing)."""
    if Path(path).suffix != ".rrd":
        raise InputError("--rerun", f"expected a FILE.rrd, got {str(path)!r}")
    _import_rerun()


class Recording:
    """A Rerun recording written to ``path`` (None: a recording that logs nothing, so
    sessions call the same methods either way). Use as a context manager."""

    def __init__(self, path: str | Path | None, name: str = "camproj") -> None:
        self.path = None if path is None else Path(path)
        self.rr = None
        self.stream = None
        self.frame = -1
        self._traj: dict[str, list] = {}
        if self.path is None:
            return
        check_path(self.path)
        rr = _import_rerun()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rr = rr
        self.stream = rr.RecordingStream(f"camproj_{name}")
        self.stream.save(str(self.path))
        self.stream.log("world", rr.ViewCoordinates.RDF, static=True)

    def __bool__(self) -> bool:
        return self.stream is not None

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.stream is not None:
            self.stream.flush()
            self.stream.disconnect()
            self.stream = None

    # -- time --------------------------------------------------------------------------
    def tick(self) -> int:
        """Advance the ``frame`` timeline by one; returns the new index."""
        self.frame += 1
        if self:
            self.stream.set_time(TIMELINE, sequence=self.frame)
        return self.frame

    def _log(self, entity: str, *archetypes: object, static: bool = False) -> None:
        self.stream.log(entity, *archetypes, static=static)  # one row for them all

    # -- the Kinect --------------------------------------------------------------------
    def _pinhole(self, intr: Intrinsics) -> object:
        return self.rr.Pinhole(
            focal_length=[intr.fx, intr.fy], principal_point=[intr.cx, intr.cy],
            width=intr.width, height=intr.height,
        )  # fmt: skip

    def kinect(self, frame: RGBDFrame, cloud: bool = True) -> None:
        """The Kinect's colour and depth at the root's origin, and the coloured cloud."""
        if not self:
            return
        rr = self.rr
        self._log("world/kinect/image", self._pinhole(frame.intrinsics), static=True)
        self._log("world/kinect/image/rgb", rr.Image(frame.rgb))
        self._log("world/kinect/image/depth", rr.DepthImage(frame.depth_m, meter=1.0))
        if cloud:
            pts, cols = cloud_points(frame, CLOUD_STRIDE)
            self._log("world/cloud", rr.Points3D(pts, colors=cols, radii=0.001))

    def table(self, T_w_table: np.ndarray, half_m: float = TABLE_HALF_M) -> None:
        """The table plane as a square patch centred on the table frame's origin."""
        if not self:
            return
        c = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [-1, -1, 0]]) * half_m
        corners = _apply(T_w_table, c)
        self._log("world/table", self.rr.LineStrips3D([corners], colors=[[120, 120, 120]]))

    def detections(self, det: object) -> None:
        """Each object's frame (x1 x2 x3 at its mean), its size and its footprint."""
        if not self:
            return
        rr = self.rr
        for o in det.objects:
            T = o.T_w_o
            self._log(f"world/objects/{o.number}",
                      rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]),
                      rr.TransformAxes3D(0.05),
                      rr.Boxes3D(half_sizes=[0.5 * np.asarray(o.extent_m)]))  # fmt: skip
            fp = np.asarray(o.footprint_w, dtype=float)
            if len(fp):
                ring = np.vstack([fp, fp[:1]])
                self._log(f"world/footprints/{o.number}", rr.LineStrips3D([ring]))

    # -- the projector -------------------------------------------------------------------
    def patterns(self, shown: object, T_w_p: np.ndarray, projector: Intrinsics) -> None:
        """The numbered patterns on the table (3-D segments) and the projector's pose
        and bitmap."""
        if not self:
            return
        rr = self.rr
        for p in shown.patterns:
            if p.shown:
                self._log(f"world/patterns/{p.number}",
                          rr.LineStrips3D(np.asarray(p.segments_w, dtype=float),
                                          colors=[[255, 255, 255]]))  # fmt: skip
        self._log("world/projector",
                  rr.Transform3D(translation=T_w_p[:3, 3], mat3x3=T_w_p[:3, :3]))  # fmt: skip
        self._log("world/projector/image", self._pinhole(projector), static=True)
        self._log("world/projector/image/bitmap", rr.Image(_rgb(shown.bitmap)))

    # -- the arm and the wrist camera ----------------------------------------------------
    def wrist(self, rgb: np.ndarray | None, intr: Intrinsics, T_w_c: np.ndarray | None,
              tracked_px: np.ndarray | None, goal_px: np.ndarray | None) -> None:  # fmt: skip
        """The wrist view at its pose, its tracked points (green) and the goal's (red)."""
        if not self:
            return
        rr = self.rr
        if T_w_c is not None:
            self._log("world/wrist", rr.Transform3D(translation=T_w_c[:3, 3], mat3x3=T_w_c[:3, :3]))
            self._trajectory("camera", T_w_c[:3, 3])
        self._log("world/wrist/image", self._pinhole(intr), static=True)
        if rgb is not None:  # JPEG: a servo logs a view per control step
            self._log("world/wrist/image/rgb", rr.Image(_rgb(rgb)).compress(JPEG_QUALITY))
        if tracked_px is not None:
            self._log("world/wrist/image/tracked",
                      rr.Points2D(np.asarray(tracked_px, float).reshape(-1, 2),
                                  colors=[[0, 255, 0]], radii=3))  # fmt: skip
        if goal_px is not None:
            self._log("world/wrist/image/goal",
                      rr.Points2D(np.asarray(goal_px, float).reshape(-1, 2),
                                  colors=[[255, 0, 0]], radii=3))  # fmt: skip

    def tool(self, T_w_t: np.ndarray) -> None:
        if self:
            self._trajectory("tool", T_w_t[:3, 3])

    def arm(self, links_w: np.ndarray) -> None:
        """The arm's link origins (N, 3), Kinect frame, as a chain."""
        if self and len(links_w):
            pts = np.asarray(links_w, dtype=float)
            self._log("world/arm", self.rr.LineStrips3D([pts], colors=[[255, 140, 0]]),
                      self.rr.Points3D(pts, radii=0.01))  # fmt: skip

    def _trajectory(self, name: str, p: np.ndarray) -> None:
        path = self._traj.setdefault(name, [])
        path.append(np.asarray(p, dtype=float))
        if len(path) >= 2:
            self._log(f"world/trajectory/{name}", self.rr.LineStrips3D([np.array(path)]))

    # -- anything else -------------------------------------------------------------------
    def scalar(self, name: str, value: float | None) -> None:
        """One sample of the time series ``errors/NAME``."""
        if self and value is not None and np.isfinite(value):
            self._log(f"errors/{name}", self.rr.Scalars(float(value)))

    def image(self, entity: str, img: np.ndarray) -> None:
        if self:
            self._log(entity, self.rr.Image(_rgb(img)))

    def points2d(self, entity: str, px: np.ndarray, labels: list[str] | None = None) -> None:
        if self:
            self._log(entity, self.rr.Points2D(np.asarray(px, float).reshape(-1, 2),
                                               labels=labels, radii=4))  # fmt: skip

    def text(self, entity: str, line: str) -> None:
        if self:
            self._log(entity, self.rr.TextLog(line))


def cloud_points(frame: RGBDFrame, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The frame's valid depth pixels back-projected (seed Sec. 2.1, ``m = Z K⁻¹ p``) to
    (N, 3) points in the camera frame (m), with their (N, 3) uint8 colours."""
    i = frame.intrinsics
    d = frame.depth_m[::stride, ::stride].astype(np.float64)
    v, u = np.mgrid[0 : frame.depth_m.shape[0] : stride, 0 : frame.depth_m.shape[1] : stride]
    ok = np.isfinite(d) & (d > 0)
    z = d[ok]
    pts = np.stack([(u[ok] - i.cx) * z / i.fx, (v[ok] - i.cy) * z / i.fy, z], axis=1)
    return pts, frame.rgb[::stride, ::stride][ok]


def arm_links_w(arm: object, T_w_a: np.ndarray | None) -> np.ndarray:
    """The arm's link origins in the Kinect frame, where the arm offers them (the
    simulated one: its links' poses in the arm's frame) and ``T_w_a`` is known."""
    world, uid = getattr(arm, "world", None), getattr(arm, "uid", None)
    if T_w_a is None or world is None or uid is None or not hasattr(world, "link_pose"):
        return np.zeros((0, 3))
    links = [world.link_pose(uid, k)[:3, 3] for k in range(-1, ARM_LINKS)]
    return _apply(T_w_a, np.array(links))


def _apply(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    return p @ T[:3, :3].T + T[:3, 3]


def _rgb(img: np.ndarray) -> np.ndarray:
    a = np.asarray(img)
    if a.dtype != np.uint8:
        a = np.clip(a, 0, 255).astype(np.uint8)
    return a
