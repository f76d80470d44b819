"""Defects of real depth recordings, beyond the Kinect model of ``depth_model.py``.

The rig's :class:`~camproj.sim.depth_model.KinectDepthModel` gives range limits, the IR
shadow, edge dropout, axial noise and disparity quantisation. Recordings of real rooms
are harsher (Khoshelham and Elberink, Sensors 2012; Mallick, Das and Majumdar, IEEE
Sensors J. 2014, the Kinect's noise and missing-data survey). :class:`RealDefects` adds,
seeded and in this order, to a captured frame (colour and depth):

1. **Far clutter**: ``clutter`` fronto-parallel boxes (walls, chairs, cabinets) at
   ``clutter_depth_m``, ``clutter_size_px`` wide and high, each a flat saturated colour
   with texture noise; a box replaces the frame only where it is nearer than what the
   frame shows there or where the frame has no reading (a z-buffer test), so it never
   stands in front of the table's near part.
2. **Large holes**: ``holes`` elliptical blobs of no reading, radii ``hole_radius_px``
   (shiny or black surfaces the IR pattern does not return from), anywhere; and the
   pixels darker than ``dark_level`` (0-255 grey) lose their reading with probability
   ``dark_dropout``.
3. **Flying pixels**: where a 4-neighbour is nearer by more than ``edge_jump_m``, the far
   pixel is, with probability ``flying_prob``, replaced by a depth between the two
   (a uniform mix, 10 % to 90 %): the mixed returns at object borders.
4. **Speckle**: a ``speckle_fraction`` of all pixels gets a uniform random depth in
   ``speckle_depth_m``.

``apply`` is a pure function of the frame and the generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from camproj.rig.protocols import RGBDFrame


@dataclass(frozen=True)
class RealDefects:
    clutter: int = 4
    clutter_depth_m: tuple[float, float] = (1.3, 3.5)
    clutter_size_px: tuple[int, int] = (40, 180)
    holes: int = 8
    hole_radius_px: tuple[int, int] = (4, 16)
    dark_level: int = 35
    dark_dropout: float = 0.6
    edge_jump_m: float = 0.04
    flying_prob: float = 0.7
    speckle_fraction: float = 0.002
    speckle_depth_m: tuple[float, float] = (0.5, 4.0)

    def apply(self, frame: RGBDFrame, rng: np.random.Generator) -> RGBDFrame:
        rgb = frame.rgb.copy()
        z = np.asarray(frame.depth_m, dtype=np.float32).copy()
        H, W = z.shape
        # 1. far clutter
        for _ in range(self.clutter):
            w, h = rng.integers(*self.clutter_size_px, size=2, endpoint=True)
            u0, v0 = int(rng.integers(0, max(W - w, 1))), int(rng.integers(0, max(H - h, 1)))
            zc = np.float32(rng.uniform(*self.clutter_depth_m))
            colour = rng.integers(0, 256, size=3)
            win = (slice(v0, v0 + h), slice(u0, u0 + w))
            show = (z[win] == 0) | (z[win] > zc)
            tex = rng.normal(0.0, 12.0, size=(*show.shape, 1))
            patch = np.clip(colour[None, None, :] + tex, 0, 255).astype(np.uint8)
            rgb[win][show] = patch[show]
            z[win][show] = zc
        # 2. large holes and dark surfaces
        vv, uu = np.mgrid[0:H, 0:W]
        for _ in range(self.holes):
            cu, cv = rng.uniform(0, W), rng.uniform(0, H)
            ru, rv = rng.uniform(*self.hole_radius_px, size=2)
            z[((uu - cu) / ru) ** 2 + ((vv - cv) / rv) ** 2 <= 1.0] = 0.0
        grey = rgb.astype(np.float32).mean(axis=2)
        z[(grey < self.dark_level) & (rng.random(z.shape) < self.dark_dropout)] = 0.0
        # 3. flying pixels at depth edges (the far pixel of a 4-neighbour jump)
        flying = z.copy()
        hit = np.zeros(z.shape, bool)
        for dv, du in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            nb = np.zeros_like(z)
            src = (slice(max(dv, 0), H + min(dv, 0)), slice(max(du, 0), W + min(du, 0)))
            dst = (slice(max(-dv, 0), H + min(-dv, 0)), slice(max(-du, 0), W + min(-du, 0)))
            nb[dst] = z[src]
            edge = (z > 0) & (nb > 0) & (z - nb > self.edge_jump_m) & ~hit
            edge &= rng.random(z.shape) < self.flying_prob
            t = rng.uniform(0.1, 0.9, size=z.shape).astype(np.float32)
            flying[edge] = nb[edge] + t[edge] * (z[edge] - nb[edge])
            hit |= edge
        z = flying
        # 4. speckle
        sp = rng.random(z.shape) < self.speckle_fraction
        z[sp] = rng.uniform(*self.speckle_depth_m, size=int(sp.sum())).astype(np.float32)
        return RGBDFrame(rgb=rgb, depth_m=z.astype(np.float32), intrinsics=frame.intrinsics)
