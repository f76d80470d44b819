"""Offscreen rendering of a pinhole view with PyBullet.

PyBullet's EGL renderer plugin (hardware OpenGL through Mesa, about 50 ms a 640x480
frame on a 2-core machine) is used when it loads, the TinyRenderer (CPU, about 146 ms)
otherwise; ``CAMPROJ_RENDERER=tiny|egl|auto`` forces a choice. Which one ran is logged
and recorded in :attr:`Renderer.name`.

The projection matrix is built from the pinhole intrinsics so that a rendered pixel
(u, v) is the OpenCV pixel (u, v): pixel centres at integer coordinates, x right, y
down, z forward (seed Sec. 2.1, ``p = K m``).
"""

from __future__ import annotations

import importlib.util
import logging
import os
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from camproj.frames import inv_T
from camproj.rig.protocols import Intrinsics
from camproj.sim._quiet import quiet_fds

log = logging.getLogger("camproj.render")

NEAR_M = 0.02
FAR_M = 6.0
# OpenCV optical axes (x right, y down, z forward) -> OpenGL eye axes (x right, y up, z back)
_CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass
class RenderedView:
    """One rendered view: colour under room light, metric z-depth, segmentation.

    ``depth_m`` is 0 where no surface lies within the far plane. ``segmentation``
    holds PyBullet's object-and-link code (uid + ((link + 1) << 24)), -1 for nothing.
    """

    rgb: np.ndarray  # (H, W, 3) uint8
    depth_m: np.ndarray  # (H, W) float32
    segmentation: np.ndarray  # (H, W) int32


# PyBullet's TinyRenderer rasterises half a pixel off OpenGL's convention (measured:
# +0.5 px in u, -0.5 px in v; tests/test_render.py holds both renderers to the model)
TINY_PIXEL_OFFSET = (-0.5, 0.5)


def projection_matrix(
    intr: Intrinsics,
    near_m: float = NEAR_M,
    far_m: float = FAR_M,
    pixel_offset: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """OpenGL projection matrix reproducing the pinhole ``intr`` exactly.

    ``pixel_offset`` shifts the principal point to undo a rasteriser's own offset.
    """
    W, H = intr.width, intr.height
    cx, cy = intr.cx + pixel_offset[0], intr.cy + pixel_offset[1]
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * intr.fx / W
    P[0, 2] = 1.0 - 2.0 * (cx + 0.5) / W
    P[1, 1] = 2.0 * intr.fy / H
    P[1, 2] = 2.0 * (cy + 0.5) / H - 1.0
    P[2, 2] = -(far_m + near_m) / (far_m - near_m)
    P[2, 3] = -2.0 * far_m * near_m / (far_m - near_m)
    P[3, 2] = -1.0
    return P


def view_matrix(T_table_view: np.ndarray) -> np.ndarray:
    """OpenGL view matrix of an optical frame whose pose in the world is ``T_table_view``."""
    return _CV_TO_GL @ inv_T(T_table_view)


def _gl(M: np.ndarray) -> list[float]:
    return M.T.reshape(-1).tolist()  # PyBullet takes column-major 4x4 matrices


def _metric_depth(zbuf: object, H: int, W: int) -> np.ndarray:
    """OpenGL's [0, 1] depth buffer as metric z-depth (float32, m; 0 beyond the far
    plane), computed in float64 in place: ``far near / (far - (far - near) z)``."""
    z = np.reshape(np.asarray(zbuf, dtype=np.float64), (H, W))
    far = z >= 1.0 - 1e-7
    depth = np.multiply(z, FAR_M - NEAR_M)
    np.subtract(FAR_M, depth, out=depth)
    np.divide(FAR_M * NEAR_M, depth, out=depth)
    depth[far] = 0.0
    return depth.astype(np.float32)


class Renderer:
    """Renders pinhole views of one PyBullet client."""

    def __init__(self, client: int, choice: str | None = None) -> None:
        self.client = client
        choice = (choice or os.environ.get("CAMPROJ_RENDERER", "auto")).lower()
        if choice not in ("auto", "egl", "tiny"):
            raise ValueError(f"CAMPROJ_RENDERER must be auto, egl or tiny, got {choice!r}")
        self.name = "tiny"
        self._plugin = -1
        if choice in ("auto", "egl"):
            self._plugin = self._load_egl()
            if self._plugin >= 0:
                self.name = "egl"
            elif choice == "egl":
                raise RuntimeError("CAMPROJ_RENDERER=egl but PyBullet's EGL plugin did not load")
        log.info("renderer: %s", "EGL (hardware OpenGL)" if self.name == "egl" else "TinyRenderer")

    def _load_egl(self) -> int:
        # (importlib, not pkgutil.get_loader: deprecated in Python 3.12, gone in 3.14)
        spec = importlib.util.find_spec("eglRenderer")
        if spec is None or spec.origin is None:
            return -1
        try:
            with quiet_fds():  # the plugin prints its GL vendor report
                return pb.loadPlugin(spec.origin, "_eglRendererPlugin", physicsClientId=self.client)
        except Exception:  # noqa: BLE001 - any failure means: fall back to TinyRenderer
            return -1

    def render(self, T_table_view: np.ndarray, intr: Intrinsics) -> RenderedView:
        egl = self.name == "egl"
        renderer = pb.ER_BULLET_HARDWARE_OPENGL if egl else pb.ER_TINY_RENDERER
        offset = (0.0, 0.0) if egl else TINY_PIXEL_OFFSET
        with quiet_fds():  # the EGL plugin reports its GL vendor on some calls
            _, _, rgba, zbuf, seg = self._get_image(T_table_view, intr, renderer, offset)
        H, W = intr.height, intr.width
        rgb = np.ascontiguousarray(np.reshape(rgba, (H, W, 4))[:, :, :3], dtype=np.uint8)
        seg = np.reshape(np.asarray(seg), (H, W)).astype(np.int32)
        return RenderedView(rgb, _metric_depth(zbuf, H, W), seg)

    def render_depth(self, T_table_view: np.ndarray, intr: Intrinsics) -> np.ndarray:
        """Only the metric z-depth of the view (float32, 0 where nothing lies within the
        far plane): the same depth as :meth:`render`'s, without the segmentation mask's
        pass (a shadow map needs no more)."""
        egl = self.name == "egl"
        renderer = pb.ER_BULLET_HARDWARE_OPENGL if egl else pb.ER_TINY_RENDERER
        offset = (0.0, 0.0) if egl else TINY_PIXEL_OFFSET
        with quiet_fds():
            _, _, _, zbuf, _ = self._get_image(
                T_table_view, intr, renderer, offset, pb.ER_NO_SEGMENTATION_MASK
            )
        return _metric_depth(zbuf, intr.height, intr.width)

    def _get_image(
        self, T_table_view: np.ndarray, intr: Intrinsics, renderer: int,
        offset: tuple[float, float], flags: int = pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
    ) -> tuple:  # fmt: skip
        return pb.getCameraImage(
            intr.width,
            intr.height,
            viewMatrix=_gl(view_matrix(T_table_view)),
            projectionMatrix=_gl(projection_matrix(intr, pixel_offset=offset)),
            renderer=renderer,
            shadow=0,
            lightDirection=[0.3, -0.4, 1.0],
            lightAmbientCoeff=0.65,
            lightDiffuseCoeff=0.35,
            lightSpecularCoeff=0.02,
            flags=flags,
            physicsClientId=self.client,
        )

    def close(self) -> None:
        if self._plugin >= 0:
            try:
                with quiet_fds():
                    pb.unloadPlugin(self._plugin, physicsClientId=self.client)
            except Exception:  # noqa: BLE001 - the client may be gone already
                pass
            self._plugin = -1
