"""The projector's light in every simulated camera view.

For each rendered camera frame: the room-lit render, a per-pixel albedo, the exact
depth, and a depth map rendered from the projector's pose (its shadow map) go to the
C++ kernel ``camproj._core.composite_projector``, which adds the light of the bitmap
now shown, with shadows, fall-off and saturation (see ``cpp/include/camproj/light.hpp``;
the projector is the dual of a pinhole camera, seed Sec. 2.1). The Kinect's depth is
untouched: it measures in the infrared.

In realistic mode the bitmap first goes through the projector's optics (vignetting and
depth-dependent defocus, :func:`camproj.sim.sensors.projector_optical_bitmap`, with each
projector pixel's distance from the shadow map); the kernel is the same in both modes.
"""

from __future__ import annotations

import cv2
import numpy as np
import pybullet as pb

from camproj import _core
from camproj.frames import inv_T
from camproj.rig.protocols import Intrinsics
from camproj.sim.render import RenderedView
from camproj.sim.sensors import OpticalLevels, defocus_level
from camproj.sim.world import SimWorld


class AlbedoTable:
    """Surface reflectance per (body, link), from the visual shapes' colours.

    PyBullet's segmentation code is ``uid + ((link + 1) << 24)``; the lookup is one
    fancy index. Textured links (a URDF without an rgba override) take the room-lit
    colour itself, brightened by the inverse of the renderer's mean room shading.
    """

    TEXTURED_GAIN = 1.2

    def __init__(self, world: SimWorld) -> None:
        c = world.client
        n_bodies = pb.getNumBodies(physicsClientId=c)
        uids = [pb.getBodyUniqueId(i, physicsClientId=c) for i in range(n_bodies)]
        max_links = max(pb.getNumJoints(u, physicsClientId=c) for u in uids) + 1
        self.lut = np.zeros((max(uids) + 1, max_links + 1, 3), dtype=np.uint8)
        self.textured = np.zeros((max(uids) + 1, max_links + 1), dtype=bool)
        for u in uids:
            data = pb.getVisualShapeData(
                u, pb.VISUAL_SHAPE_DATA_TEXTURE_UNIQUE_IDS, physicsClientId=c
            )
            for d in data:
                link, rgba = d[1], d[7]
                self.lut[u, link + 1] = np.round(np.clip(rgba[:3], 0, 1) * 255).astype(np.uint8)
                if len(d) > 8 and d[8] >= 0:
                    self.textured[u, link + 1] = True
        # flat tables indexed by 1 + uid * links + (link + 1); entry 0 is "no surface"
        self._flat = np.concatenate([np.zeros((1, 3), np.uint8), self.lut.reshape(-1, 3)])
        self._flat_textured = np.concatenate([[False], self.textured.reshape(-1)])
        self._any_textured = bool(self.textured.any())
        gain = np.round(np.arange(256) * self.TEXTURED_GAIN)
        self._gain_lut = np.clip(gain, 0, 255).astype(np.uint8)

    def image(self, view: RenderedView) -> np.ndarray:
        seg = view.segmentation
        n_uid, n_link = self.textured.shape
        uid = np.minimum(seg & 0xFFFFFF, n_uid - 1)
        link1 = np.minimum(seg >> 24, n_link - 1)
        code = np.where(seg >= 0, uid * n_link + link1 + 1, 0)  # 0: no surface
        albedo = np.take(self._flat, code, axis=0)
        if self._any_textured:
            tex = np.take(self._flat_textured, code)
            if tex.any():
                albedo = np.where(tex[:, :, None], self._gain_lut[view.rgb], albedo)
        return albedo


class ProjectorLight:
    """Composites the projector's light into views of one world.

    The shadow map is re-rendered only when the world's geometry changed
    (``SimWorld.version``).
    """

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        rig = world.rig
        self.T_table_p = rig.projector.T_table_view
        self.K_proj = rig.projector.intrinsics.K
        self.shadow_intr = rig.projector.intrinsics.scaled(*rig.projector_shadow_px)
        self._shadow_version = -1
        self._shadow: np.ndarray | None = None
        self._albedo = AlbedoTable(world)
        self._albedo_version = world.scene_version
        self.optics = rig.sensor_model.projector if rig.realistic else None
        if self.optics is not None:
            # focused on the table where the projector's axis meets it, unless configured
            axis, centre = self.T_table_p[:3, 2], self.T_table_p[:3, 3]
            table_m = float(-centre[2] / axis[2]) if axis[2] < 0 else 1.0
            self.focus_m = self.optics.focus_m or table_m
        self._optical: tuple = (None, -1, None)
        self._levels: OpticalLevels | None = None  # the shown bitmap's blur levels
        self._level_idx: np.ndarray | None = None  # per bitmap pixel, for the shadow map
        self._level_version = -1

    def optical_bitmap(self, bitmap: np.ndarray) -> np.ndarray:
        """What the kernel composites for ``bitmap``: itself in ideal mode, else the
        bitmap through the projector's optics (cached per bitmap and geometry)."""
        if self.optics is None:
            return bitmap
        shadow = self.shadow_map()
        cached, version, out = self._optical
        if cached is bitmap and version == self._shadow_version:
            return out
        levels = self._levels
        if levels is None or levels.bitmap is not bitmap:
            levels = self._levels = OpticalLevels(bitmap, self.optics)
        if self._level_version != self._shadow_version:
            # each projector pixel's defocus level, at the shadow map's resolution, then
            # spread to the bitmap's by nearest neighbour (the same pixels as resizing the
            # depth first: the level is a per-pixel function of the depth)
            sigma = np.where(
                shadow > 0,
                self.optics.blur_sigma_px(shadow, float(self.K_proj[0, 0]), self.focus_m), 0.0,
            )  # fmt: skip
            h, w = bitmap.shape[:2]
            idx = defocus_level(sigma)
            self._level_idx = cv2.resize(idx, (w, h), interpolation=cv2.INTER_NEAREST)
            self._level_version = self._shadow_version
        out = levels.compose(self._level_idx)
        self._optical = (bitmap, self._shadow_version, out)
        return out

    def shadow_map(self) -> np.ndarray:
        if self._shadow_version != self.world.version or self._shadow is None:
            self._shadow = self.world.renderer.render_depth(self.T_table_p, self.shadow_intr)
            self._shadow_version = self.world.version
        return self._shadow

    def composite(
        self, view: RenderedView, T_table_cam: np.ndarray, intr: Intrinsics, bitmap: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Camera image with the projector's light; returns (rgb uint8, irradiance float32)."""
        light = self.world.rig.lighting
        if self._albedo_version != self.world.scene_version:
            self._albedo = AlbedoTable(self.world)
            self._albedo_version = self.world.scene_version
        T_p_c = inv_T(self.T_table_p) @ T_table_cam
        room = view.rgb if light.lamp_sigma_m <= 0 else lamp_lit(view, T_table_cam, intr, light)
        return _core.composite_projector(
            room,
            self._albedo.image(view),
            view.depth_m,
            intr.K,
            np.ascontiguousarray(T_p_c),
            self.shadow_map(),
            self.shadow_intr.K,
            self.optical_bitmap(bitmap),
            self.K_proj,
            room_gain=light.room_gain,
            projector_irradiance=light.projector_irradiance,
            black_level=light.projector_black_level,
        )


def lamp_lit(
    view: RenderedView, T_table_cam: np.ndarray, intr: Intrinsics, light: object
) -> np.ndarray:
    """The room-lit image under a lamp over the table (``LightingConfig``'s lamp): each
    pixel's linear room light ``(v / 255)^2.2`` scaled by ``floor + (1 - floor) exp(-r² /
    2 σ²)``, r the table-plane distance of the surface seen from the lamp's (x, y); pixels
    without depth get the floor. Re-encoded to uint8 (clipped: a hot spot saturates)."""
    z = view.depth_m.astype(np.float64)
    H, W = z.shape
    K = intr.K
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    X = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1)
    P = X @ T_table_cam[:3, :3].T + T_table_cam[:3, 3]
    r2 = (P[..., 0] - light.lamp_x_m) ** 2 + (P[..., 1] - light.lamp_y_m) ** 2
    f = light.lamp_floor
    s = f + (1.0 - f) * np.exp(-r2 / (2.0 * light.lamp_sigma_m**2))
    s = np.where(z > 0, s, f)
    lin = (view.rgb.astype(np.float64) / 255.0) ** 2.2 * s[..., None]
    return np.clip(np.round(255.0 * lin ** (1 / 2.2)), 0, 255).astype(np.uint8)
