"""A Kinect-like depth sensor model applied to the renderer's exact z-buffer.

The seed's rig measures depth with a Kinect (structured infrared light, seed Sec. 3.1
and 3.2); its depth map is not the renderer's exact buffer. This model gives what such
a sensor returns, seeded and documented in ``docs/rig.md``:

1. **Range**: no reading (0) nearer than ``min_range_m`` or beyond ``max_range_m``.
2. **IR shadow**: the infrared emitter sits ``baseline_m`` to one side of the IR camera,
   so surfaces it cannot light just beside a depth edge return nothing. Row by row, a
   pixel is shadowed when a nearer surface already covers its position in the
   emitter's view (its column there, ``u - f b / Z``, exceeds the minimum of the pixels
   to its right by more than half a pixel): a band on the left of each nearer object.
3. **Edge dropout**: at depth discontinuities (a neighbour's depth differs by more than
   ``edge_jump_rel`` of Z) readings are lost with probability ``edge_dropout``.
4. **Axial noise** growing with Z²: Gaussian with sigma(Z) = a + b (Z - 0.4)², the fit of
   Nguyen, Izadi and Lovell (3DIMPVT 2012) for the Kinect v1, a = 1.2 mm, b = 1.9 mm/m².
5. **Disparity quantisation**: the Kinect reports disparity in 1/8 pixel steps, so
   Z = f b / (round(8 f b / Z) / 8): steps of about Z² / (8 f b) (2.9 mm at 1 m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KinectDepthModel:
    focal_px: float = 580.0  # IR camera focal length
    baseline_m: float = 0.075  # IR emitter to IR camera
    min_range_m: float = 0.5
    max_range_m: float = 4.0
    sigma_a_m: float = 0.0012
    sigma_b_per_m: float = 0.0019
    subpixel_steps: int = 8
    edge_jump_rel: float = 0.04
    edge_dropout: float = 0.5
    ir_shadow: bool = True

    def sigma_m(self, z_m: np.ndarray) -> np.ndarray:
        """Axial noise standard deviation (metres) at depth ``z_m``, before quantisation."""
        return self.sigma_a_m + self.sigma_b_per_m * (np.asarray(z_m) - 0.4) ** 2

    def quantisation_step_m(self, z_m: np.ndarray) -> np.ndarray:
        """Depth step (metres) of one disparity quantum at depth ``z_m``."""
        return np.asarray(z_m) ** 2 / (self.subpixel_steps * self.focal_px * self.baseline_m)

    def apply(self, depth_m: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Return the sensor's reading of the exact depth ``depth_m`` (0 = nothing there).

        ``depth_m`` is (H, W) float, metres along the optical axis; the result is float32
        with 0 where the sensor has no reading.
        """
        z = np.asarray(depth_m, dtype=np.float64)
        valid = np.isfinite(z) & (z >= self.min_range_m) & (z <= self.max_range_m)
        zc = np.where(valid, z, 0.0)
        if self.ir_shadow:
            valid &= ~self._ir_shadow(zc, valid)
        valid &= ~self._edge_dropout(zc, valid, rng)
        fb = self.focal_px * self.baseline_m
        noisy = zc + rng.standard_normal(z.shape) * self.sigma_m(zc)
        noisy = np.where(valid & (noisy > 0), noisy, 1.0)
        disparity = np.round(self.subpixel_steps * fb / noisy) / self.subpixel_steps
        out = np.where(valid & (disparity > 0), fb / np.maximum(disparity, 1e-9), 0.0)
        out[(out < self.min_range_m) | (out > self.max_range_m)] = 0.0
        return out.astype(np.float32)

    def _ir_shadow(self, z: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Pixels the IR emitter cannot light (it sits to the right of the camera)."""
        cols = np.arange(z.shape[1], dtype=np.float64)[None, :]
        # column of each surface point in the emitter's view (emitter at +baseline on x)
        q = np.where(
            valid, cols - self.focal_px * self.baseline_m / np.where(valid, z, 1.0), -np.inf
        )
        # a pixel is hidden from the emitter when a pixel to its right maps at or left of
        # it in the emitter's view: that nearer surface blocks the emitter's ray
        q_rev = q[:, ::-1]
        run_min = np.minimum.accumulate(np.where(np.isfinite(q_rev), q_rev, np.inf), axis=1)
        prev_min = np.concatenate([np.full((z.shape[0], 1), np.inf), run_min[:, :-1]], axis=1)
        hidden_rev = np.isfinite(q_rev) & (q_rev > prev_min + 0.5)
        return hidden_rev[:, ::-1]

    def _edge_dropout(
        self, z: np.ndarray, valid: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        edge = np.zeros(z.shape, dtype=bool)
        thr = self.edge_jump_rel * z
        for axis in (0, 1):
            d = np.abs(np.diff(z, axis=axis))
            both = np.logical_and(
                np.take(valid, range(z.shape[axis] - 1), axis=axis),
                np.take(valid, range(1, z.shape[axis]), axis=axis),
            )
            jump = (d > np.take(thr, range(z.shape[axis] - 1), axis=axis)) | ~both
            if axis == 0:
                edge[:-1] |= jump
                edge[1:] |= jump
            else:
                edge[:, :-1] |= jump
                edge[:, 1:] |= jump
        return edge & valid & (rng.random(z.shape) < self.edge_dropout)
