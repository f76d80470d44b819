"""Analytic synthetic scenes for the light kernel's tests and benchmark (no PyBullet).

A finite table plane (``z = 0`` of the scene frame ``s``) with an optional axis-aligned box
standing on it, seen obliquely by a camera and lit by a projector offset from the camera.
Depth maps are ray cast exactly in float64 with numpy, for the camera (z-depth along its
optical axis) and for the projector (its shadow map), together with the ground truth the
tests check against: surface points, normals and which surface each pixel sees.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Tuple

import numpy as np

from camproj.frames import inv_T, look_at
from camproj.rig.protocols import Intrinsics

HIT_NONE, HIT_PLANE, HIT_BOX = 0, 1, 2


@dataclass(frozen=True)
class Box:
    """Axis-aligned box in the scene frame, ``lo`` / ``hi`` corners in metres."""

    lo: Tuple[float, float, float]
    hi: Tuple[float, float, float]


@dataclass
class RayHits:
    """Ray-cast result for one view: ``depth`` (H,W) float64 optical z-depth (0 = no hit),
    ``points_s`` (H,W,3) hit points in the scene frame, ``normals_s`` (H,W,3) outward unit
    normals in the scene frame and ``hit`` (H,W) int (HIT_NONE / HIT_PLANE / HIT_BOX)."""

    depth: np.ndarray
    points_s: np.ndarray
    normals_s: np.ndarray
    hit: np.ndarray


def _ray_box(o: np.ndarray, d: np.ndarray, box: Box) -> Tuple[np.ndarray, np.ndarray]:
    """Slab test: entry distance (inf for a miss) and the index of the entry face's axis."""
    lo = np.asarray(box.lo, float)
    hi = np.asarray(box.hi, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - o) / d
        t2 = (hi - o) / d
    tmin = np.minimum(t1, t2)
    tmax = np.maximum(t1, t2)
    # a ray parallel to a slab: inside it -> (-inf, inf), outside -> empty
    par = d == 0
    inside = (o >= lo) & (o <= hi)
    tmin = np.where(par, np.where(inside, -np.inf, np.inf), tmin)
    tmax = np.where(par, np.where(inside, np.inf, -np.inf), tmax)
    t_in = tmin.max(axis=-1)
    t_out = tmax.min(axis=-1)
    axis = tmin.argmax(axis=-1)
    hit = (t_in <= t_out) & (t_in > 1e-9)
    return np.where(hit, t_in, np.inf), axis


def raycast(
    intr: Intrinsics,
    T_s_o: np.ndarray,
    plane_half: Tuple[float, float],
    box: Box | None,
) -> RayHits:
    """Ray cast a pinhole view with pose ``T_s_o`` (optical frame in the scene frame)."""
    u = np.arange(intr.width, dtype=float)
    v = np.arange(intr.height, dtype=float)
    a = (u[None, :] - intr.cx) / intr.fx
    b = (v[:, None] - intr.cy) / intr.fy
    ray_o = np.stack(np.broadcast_arrays(a, b, np.ones_like(a)), axis=-1)  # z = 1
    R = T_s_o[:3, :3]
    o = T_s_o[:3, 3]
    d = ray_o @ R.T  # scene-frame direction, t = optical depth
    depth = np.full(d.shape[:2], np.inf)
    hit = np.zeros(d.shape[:2], int)
    normals = np.zeros(d.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_plane = -o[2] / d[..., 2]
    p = o + t_plane[..., None] * d
    on_plane = (
        (t_plane > 1e-9)
        & (np.abs(p[..., 0]) <= plane_half[0])
        & (np.abs(p[..., 1]) <= plane_half[1])
    )
    depth = np.where(on_plane, t_plane, depth)
    hit[on_plane] = HIT_PLANE
    normals[on_plane] = (0.0, 0.0, 1.0) if o[2] > 0 else (0.0, 0.0, -1.0)
    if box is not None:
        t_box, axis = _ray_box(o, d, box)
        closer = t_box < depth
        depth = np.where(closer, t_box, depth)
        hit[closer] = HIT_BOX
        n = np.zeros(d.shape)
        ii, jj = np.nonzero(closer)
        ax = axis[ii, jj]
        n[ii, jj, ax] = -np.sign(d[ii, jj, ax])
        normals[closer] = n[closer]
    points = o + np.where(np.isfinite(depth), depth, 0.0)[..., None] * d
    depth = np.where(np.isfinite(depth), depth, 0.0)
    return RayHits(depth, points, normals, hit)


def segment_hits_box(p0: np.ndarray, p1: np.ndarray, box: Box, eps: float = 1e-6) -> np.ndarray:
    """True where the open segment p0 -> p1 ((..., 3) each) passes through the box."""
    d = p1 - p0
    t, _ = _ray_box(p0 + eps * d, d, box)
    return t < 1.0 - eps


def pattern_bitmap(width: int, height: int, rgb: bool = True, seed: int = 0) -> np.ndarray:
    """A structured test bitmap: smooth colour gradients, a checkerboard and random blocks."""
    rng = np.random.default_rng(seed)
    u = np.arange(width)[None, :] / max(width - 1, 1)
    v = np.arange(height)[:, None] / max(height - 1, 1)
    r = 0.5 + 0.5 * np.sin(2 * np.pi * (1.5 * u + 0.3 * v))
    g = 0.5 + 0.5 * np.cos(2 * np.pi * (0.7 * u - 1.2 * v))
    checker = ((np.arange(width)[None, :] // 24 + np.arange(height)[:, None] // 24) % 2).astype(
        float
    )
    blocks = rng.random((height // 16 + 1, width // 16 + 1))
    blocks = np.kron(blocks, np.ones((16, 16)))[:height, :width]
    bl = np.where(u < 0.5, checker, blocks)
    img = np.stack([r, g, bl], axis=-1)
    img = np.clip(np.round(255 * img), 0, 255).astype(np.uint8)
    if not rgb:
        img = np.ascontiguousarray(img[..., 1])
    return img


@dataclass
class SyntheticScene:
    """All inputs of ``composite_projector`` plus the analytic ground truth.

    ``points_s`` (H,W,3): hit points in the scene frame (table plane z = 0).
    Camera-frame quantities: ``points_c`` (H,W,3) float64, ``normals_c`` (H,W,3) float64,
    ``hit`` (H,W). ``proj_uv`` (H,W,2): exact projector coordinates of ``points_c``.
    ``shadowed`` (H,W) bool: the segment to the projector centre passes through the box.
    """

    room: np.ndarray
    albedo: np.ndarray
    depth_m: np.ndarray
    K_cam: np.ndarray
    T_p_c: np.ndarray
    shadow_depth_m: np.ndarray
    K_shadow: np.ndarray
    K_proj: np.ndarray
    proj: Intrinsics
    cam: Intrinsics
    points_s: np.ndarray
    points_c: np.ndarray
    normals_c: np.ndarray
    hit: np.ndarray
    proj_uv: np.ndarray
    proj_z: np.ndarray
    shadowed: np.ndarray
    proj_centre_c: np.ndarray
    box: Box | None = field(default=None)

    def args(self, bitmap: np.ndarray) -> tuple:
        """The positional arguments of composite_projector for ``bitmap``."""
        return (
            self.room,
            self.albedo,
            self.depth_m,
            self.K_cam,
            self.T_p_c,
            self.shadow_depth_m,
            self.K_shadow,
            bitmap,
            self.K_proj,
        )

    def analytic_irradiance(self, emitted: float, projector_irradiance: float = 1.6) -> np.ndarray:
        """``P * e * cos / r**2`` from the exact geometry, ignoring shadows and frustum."""
        lvec = self.proj_centre_c - self.points_c
        r = np.linalg.norm(lvec, axis=-1)
        cos = np.maximum(0.0, np.einsum("hwk,hwk->hw", self.normals_c, lvec) / np.maximum(r, 1e-12))
        with np.errstate(divide="ignore"):
            return np.where(self.hit > 0, projector_irradiance * emitted * cos / r**2, 0.0)


def make_scene(
    cam: Intrinsics | None = None,
    proj: Intrinsics | None = None,
    shadow_size: Tuple[int, int] | None = None,
    box: Box | None = Box((-0.08, -0.02, 0.0), (0.06, 0.10, 0.12)),
    cam_position: Tuple[float, float, float] = (0.05, -0.72, 0.80),
    cam_target: Tuple[float, float, float] = (0.0, 0.08, 0.0),
    proj_position: Tuple[float, float, float] = (0.50, -0.45, 0.72),
    proj_target: Tuple[float, float, float] = (0.0, 0.05, 0.0),
    plane_half: Tuple[float, float] = (0.55, 0.40),
) -> SyntheticScene:
    """A table plane (tilted with respect to both views), an optional box, a Kinect-like
    640x480 camera and an 800x600 projector offset from it; ``shadow_size`` (Ws, Hs) sets
    the shadow map's resolution (same frustum as the projector; default: the projector's)."""
    cam = cam or Intrinsics.from_hfov(640, 480, 58.0)
    proj = proj or Intrinsics.from_hfov(800, 600, 38.0)
    sw, sh = shadow_size or (proj.width, proj.height)
    shadow = proj.scaled(sw, sh)
    T_s_c = look_at(np.array(cam_position), np.array(cam_target), np.array([0.0, 0.0, 1.0]))
    T_s_p = look_at(np.array(proj_position), np.array(proj_target), np.array([0.0, 0.0, 1.0]))
    T_p_c = inv_T(T_s_p) @ T_s_c

    view = raycast(cam, T_s_c, plane_half, box)
    shadow_view = raycast(shadow, T_s_p, plane_half, box)

    T_c_s = inv_T(T_s_c)
    points_c = view.points_s @ T_c_s[:3, :3].T + T_c_s[:3, 3]
    normals_c = view.normals_s @ T_c_s[:3, :3].T
    pp = points_c @ T_p_c[:3, :3].T + T_p_c[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        proj_uv = np.stack(
            [
                proj.fx * pp[..., 0] / pp[..., 2] + proj.cx,
                proj.fy * pp[..., 1] / pp[..., 2] + proj.cy,
            ],
            axis=-1,
        )
    centre_s = T_s_p[:3, 3]
    if box is not None:
        shadowed = segment_hits_box(
            view.points_s, np.broadcast_to(centre_s, view.points_s.shape), box
        )
        shadowed &= view.hit > 0
    else:
        shadowed = np.zeros(view.hit.shape, bool)

    # albedo: a two-colour 5 cm checker on the table, a red box, nothing elsewhere
    ps = view.points_s
    check = ((np.floor(ps[..., 0] / 0.05) + np.floor(ps[..., 1] / 0.05)) % 2).astype(bool)
    albedo = np.zeros(view.hit.shape + (3,), np.uint8)
    albedo[(view.hit == HIT_PLANE) & check] = (205, 195, 175)
    albedo[(view.hit == HIT_PLANE) & ~check] = (120, 140, 165)
    albedo[view.hit == HIT_BOX] = (185, 60, 50)
    # room light: a dim overhead source plus ambient, in linear units, gamma-encoded
    shade = 0.08 + 0.22 * np.clip(view.normals_s[..., 2], 0.0, 1.0)
    lin = (albedo / 255.0) ** 2.2 * shade[..., None]
    room = np.round(255.0 * lin ** (1 / 2.2)).astype(np.uint8)
    room[view.hit == HIT_NONE] = (28, 30, 34)

    return SyntheticScene(
        room=np.ascontiguousarray(room),
        albedo=np.ascontiguousarray(albedo),
        depth_m=view.depth.astype(np.float32),
        K_cam=cam.K,
        T_p_c=T_p_c,
        shadow_depth_m=shadow_view.depth.astype(np.float32),
        K_shadow=shadow.K,
        K_proj=proj.K,
        proj=proj,
        cam=cam,
        points_s=view.points_s,
        points_c=points_c,
        normals_c=normals_c,
        hit=view.hit,
        proj_uv=proj_uv,
        proj_z=pp[..., 2],
        shadowed=shadowed,
        proj_centre_c=inv_T(T_p_c)[:3, 3],
        box=box,
    )
