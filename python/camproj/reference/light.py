"""Numpy twin of the projector-light compositing kernel ``camproj._core.composite_projector``.

The projector is implemented as the dual of a pinhole camera (seed section 2.1, "projecting
out"): a ray leaves the projector centre through pixel ``(up, vp)`` of the bitmap it shows
(seed section 3.4) and lights the first surface it meets. The kernel works backwards from
each camera pixel: back-project it, project the 3D point into the projector to find the
texel that lights it, test it against the projector's shadow map, and add the irradiance.

Per camera pixel ``(u, v)`` with a valid depth ``z`` (finite, > 0):

1. ``X = z * ((u - cx) / fx, (v - cy) / fy, 1)`` in the camera frame.
2. Normal from the back-projected neighbours: horizontally ``du = X(u+1) - X(u-1)`` when both
   neighbours are valid and ``|z_nb - z| <= DEPTH_JUMP_REL * z``, else the one-sided
   difference with the one valid, non-jumping neighbour, else none; vertically ``dv`` the
   same. ``n = normalize(du x dv)``, flipped so that ``n . X <= 0``. Without ``du`` or
   ``dv`` (or with a zero / non-finite cross product) ``n = -X / |X|``.
3. ``Xp = T_p_c @ X``; ``Xp.z <= 1e-6`` gets no projector light.
4. ``(up, vp)`` = ``K_proj`` projection of ``Xp``; outside ``[-0.5, Wp - 0.5] x
   [-0.5, Hp - 0.5]`` no light. The emission ``e(b) = black_level + (1 - black_level) *
   (b / 255) ** 2.2`` is applied per texel *before* the bilinear interpolation (light mixes
   linearly), clamped to the edge texels, per channel (a grey bitmap feeds all three).
5. Shadow test, 3x3 percentage-closer filtering around the nearest shadow-map texel
   ``(floor(us + 0.5), floor(vs + 0.5))`` of the ``K_shadow`` projection: a texel inside the
   map is lit when it holds no occluder (depth 0, negative or non-finite) or
   ``Xp.z <= d + (shadow_bias_m + shadow_bias_rel * Xp.z)``; ``lit`` = lit / inside
   (1 when no texel is inside).
6. Projector centre ``c = -R.T @ t``; ``r = |c - X|``; ``cos = max(0, n . (c - X) / r)``.
7. ``E_ch = (projector_irradiance * cos / r**2 * lit) * e_ch``: the irradiance.
8. ``out = encode(room_gain * lin(room) + lin(albedo) * E)`` with ``lin(v) = (v / 255)**2.2``
   (256-entry table) and ``encode`` clipping to [0, 1] (saturating, never wrapping) and
   indexing a 4096-entry table at ``int(x * 4095 + 0.5)`` holding
   ``floor(255 * (i / 4095) ** (1 / 2.2) + 0.5)``.

Pixels with invalid depth get ``E = 0`` and ``out = encode(room_gain * lin(room))``.
Geometry and colour are float32, evaluated in the same order as the C++ code; the tables are
computed in float64 and stored as float32 / uint8, exactly as in C++.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from camproj.reference._checks import require as _require

DEPTH_JUMP_REL = np.float32(0.05)
MIN_PROJECTOR_DEPTH = np.float32(1e-6)
GAMMA = 2.2
ENCODE_LUT_SIZE = 4096

_F = np.float32
_FMAX = np.float32(np.finfo(np.float32).max)


def linear_lut() -> np.ndarray:
    """``lin(v) = (v / 255) ** 2.2`` for v = 0..255, float32."""
    return ((np.arange(256, dtype=np.float64) / 255.0) ** GAMMA).astype(np.float32)


def emission_lut(black_level: float) -> np.ndarray:
    """``e(b) = black_level + (1 - black_level) * (b / 255) ** 2.2``, float32."""
    b = np.arange(256, dtype=np.float64) / 255.0
    return (black_level + (1.0 - black_level) * b**GAMMA).astype(np.float32)


def encode_lut() -> np.ndarray:
    """``floor(255 * (i / 4095) ** (1 / 2.2) + 0.5)`` for i = 0..4095, uint8."""
    i = np.arange(ENCODE_LUT_SIZE, dtype=np.float64) / (ENCODE_LUT_SIZE - 1)
    return np.floor(255.0 * i ** (1.0 / GAMMA) + 0.5).astype(np.uint8)


def encode(x: np.ndarray, enc: np.ndarray | None = None) -> np.ndarray:
    """Linear float32 -> 8-bit code: clip to [0, 1] (NaN -> 1), then the 4096-entry table."""
    enc = encode_lut() if enc is None else enc
    x = np.where(x < 1, x, _F(1))
    x = np.where(x > 0, x, _F(0))
    idx = (x * _F(ENCODE_LUT_SIZE - 1) + _F(0.5)).astype(np.int32)
    return enc[idx]


def _pinhole(K: np.ndarray, name: str) -> Tuple[float, float, float, float]:
    if not np.all(np.isfinite(K)):
        raise ValueError(f"{name}: must be finite")
    if K[0, 1] != 0 or K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
        raise ValueError(f"{name}: must be a pinhole matrix [[fx,0,cx],[0,fy,cy],[0,0,1]]")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise ValueError(f"{name}: fx and fy must be > 0")
    return float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])


def _check(
    T: np.ndarray,
    room_gain: float,
    projector_irradiance: float,
    black_level: float,
    shadow_bias_m: float,
    shadow_bias_rel: float,
) -> None:
    if not np.all(np.isfinite(T)):
        raise ValueError("T_p_c: must be finite")
    if T[3, 0] != 0 or T[3, 1] != 0 or T[3, 2] != 0 or T[3, 3] != 1:
        raise ValueError("T_p_c: last row must be [0, 0, 0, 1]")
    R = T[:3, :3]
    if not (np.abs(R.T @ R - np.eye(3)).max() <= 1e-5 and np.linalg.det(R) > 0):
        raise ValueError(
            "T_p_c: rotation block must be orthonormal with determinant +1 (a rigid transform)"
        )
    # finite in float32, the precision the kernel works in
    if not (0 <= room_gain <= _FMAX):
        raise ValueError("room_gain: must be finite (as a float32) and >= 0")
    if not (0 <= projector_irradiance <= _FMAX):
        raise ValueError("projector_irradiance: must be finite (as a float32) and >= 0")
    if not (0 <= black_level <= 1):
        raise ValueError("black_level: must be in [0, 1]")
    if not np.isfinite(shadow_bias_m):
        raise ValueError("shadow_bias_m: must be finite")
    if not np.isfinite(shadow_bias_rel):
        raise ValueError("shadow_bias_rel: must be finite")


def _valid(z: np.ndarray) -> np.ndarray:
    return (z > 0) & (z <= _FMAX)


def _difference(
    z: np.ndarray,
    P: Tuple[np.ndarray, np.ndarray, np.ndarray],
    zm: np.ndarray,
    Pm: Tuple[np.ndarray, np.ndarray, np.ndarray],
    zq: np.ndarray,
    Pq: Tuple[np.ndarray, np.ndarray, np.ndarray],
) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Central / one-sided difference Pq - Pm around P (step 2); returns (dx, dy, dz, has)."""
    jump = DEPTH_JUMP_REL * z
    okm = _valid(zm) & (np.abs(zm - z) <= jump)
    okq = _valid(zq) & (np.abs(zq - z) <= jump)
    both = okm & okq
    only_q = okq & ~okm
    d = []
    for p, pm, pq in zip(P, Pm, Pq):
        d.append(np.where(both, pq - pm, np.where(only_q, pq - p, p - pm)))
    return d[0], d[1], d[2], okm | okq


def composite_projector(
    room: np.ndarray,
    albedo: np.ndarray,
    depth_m: np.ndarray,
    K_cam: np.ndarray,
    T_p_c: np.ndarray,
    shadow_depth_m: np.ndarray,
    K_shadow: np.ndarray,
    bitmap: np.ndarray,
    K_proj: np.ndarray,
    *,
    room_gain: float = 1.0,
    projector_irradiance: float = 1.6,
    black_level: float = 0.002,
    shadow_bias_m: float = 0.004,
    shadow_bias_rel: float = 0.005,
    out: np.ndarray | None = None,
    irradiance_out: np.ndarray | None = None,
) -> Tuple[np.ndarray, np.ndarray]:
    """Composite the projector's light onto a camera image; returns ``(out, irradiance)``.

    Same arguments, defaults, errors and math as ``camproj._core.composite_projector``
    (see the module docstring): room, albedo (H,W,3) uint8; depth_m (H,W) float32;
    K_cam, K_shadow, K_proj (3,3) float64; T_p_c (4,4) float64 (p_p = T_p_c @ p_c);
    shadow_depth_m (Hs,Ws) float32; bitmap (Hp,Wp) or (Hp,Wp,3) uint8; optional writable
    out (H,W,3) uint8 and irradiance_out (H,W,3) float32.
    """
    room = _require(room, "room", np.uint8, (-1, -1, 3))
    albedo = _require(albedo, "albedo", np.uint8, (-1, -1, 3))
    depth_m = _require(depth_m, "depth_m", np.float32, (-1, -1))
    K_cam = _require(K_cam, "K_cam", np.float64, (3, 3))
    T_p_c = _require(T_p_c, "T_p_c", np.float64, (4, 4))
    shadow_depth_m = _require(shadow_depth_m, "shadow_depth_m", np.float32, (-1, -1))
    K_shadow = _require(K_shadow, "K_shadow", np.float64, (3, 3))
    rgb = isinstance(bitmap, np.ndarray) and bitmap.ndim == 3
    bitmap = _require(bitmap, "bitmap", np.uint8, (-1, -1, 3) if rgb else (-1, -1))
    K_proj = _require(K_proj, "K_proj", np.float64, (3, 3))
    H, W = room.shape[:2]
    if albedo.shape != room.shape:
        raise ValueError(f"albedo: shape {albedo.shape} must equal room's shape {room.shape}")
    if depth_m.shape != (H, W):
        raise ValueError(f"depth_m: shape {depth_m.shape} must be (H, W) of room's {room.shape}")
    if bitmap.shape[0] < 1 or bitmap.shape[1] < 1:
        raise ValueError(f"bitmap: must not be empty, got shape {bitmap.shape}")
    if shadow_depth_m.shape[0] < 1 or shadow_depth_m.shape[1] < 1:
        raise ValueError(f"shadow_depth_m: must not be empty, got shape {shadow_depth_m.shape}")
    if out is not None:
        out = _require(out, "out", np.uint8, (H, W, 3), writable=True)
    if irradiance_out is not None:
        irradiance_out = _require(
            irradiance_out, "irradiance_out", np.float32, (H, W, 3), writable=True
        )
    fx, fy, cx, cy = _pinhole(K_cam, "K_cam")
    fxs, fys, cxs, cys = _pinhole(K_shadow, "K_shadow")
    fxp, fyp, cxp, cyp = _pinhole(K_proj, "K_proj")
    _check(T_p_c, room_gain, projector_irradiance, black_level, shadow_bias_m, shadow_bias_rel)
    # The same byte-range overlap rules as the C++ core (out may be room or albedo itself).
    inputs = (room, albedo, depth_m, shadow_depth_m, bitmap)
    if irradiance_out is not None and any(
        np.may_share_memory(irradiance_out, a) for a in (*inputs, out) if a is not None
    ):
        raise ValueError("irradiance_out: must not share memory with an input or with out")
    if out is not None:
        for k, a in enumerate(inputs):
            same = k < 2 and a.ctypes.data == out.ctypes.data
            if not same and np.may_share_memory(out, a):
                raise ValueError(
                    "out: must be room, albedo, or a buffer that shares no memory with the inputs"
                )

    lin = linear_lut()
    emit = emission_lut(black_level)
    enc = encode_lut()
    gain = _F(room_gain)
    room_lin = gain * lin[room]
    albedo_lin = lin[albedo]

    # 1. back-projection, per-column / per-row terms in float64 then float32 (as in C++)
    ax = ((np.arange(W, dtype=np.float64) - cx) / fx).astype(np.float32)
    by = ((np.arange(H, dtype=np.float64) - cy) / fy).astype(np.float32)
    z = depth_m
    valid = _valid(z)
    with np.errstate(all="ignore"):
        Xg = z * ax[None, :]
        Yg = z * by[:, None]
        Zg = z

        # 3. projector frame
        R = T_p_c[:3, :3]
        t = T_p_c[:3, 3]
        Rf = R.astype(np.float32)
        tf = t.astype(np.float32)
        c = (-R.T @ t).astype(np.float32)
        xp = Rf[0, 0] * Xg + Rf[0, 1] * Yg + Rf[0, 2] * Zg + tf[0]
        yp = Rf[1, 0] * Xg + Rf[1, 1] * Yg + Rf[1, 2] * Zg + tf[1]
        zp = Rf[2, 0] * Xg + Rf[2, 1] * Yg + Rf[2, 2] * Zg + tf[2]
        sel = valid & (zp > MIN_PROJECTOR_DEPTH)

        # 4. projector pixel ("projecting out", seed section 2.1)
        iz = _F(1) / zp
        xn = xp * iz
        yn = yp * iz
        up = _F(fxp) * xn + _F(cxp)
        vp = _F(fyp) * yn + _F(cyp)
        Hp, Wp = bitmap.shape[:2]
        sel &= (up >= _F(-0.5)) & (up <= _F(Wp - 0.5)) & (vp >= _F(-0.5)) & (vp <= _F(Hp - 0.5))

        # From here on, work on the selected pixels only.
        vi, ui = np.nonzero(sel)
        zs = z[vi, ui]
        X, Y, Z = Xg[vi, ui], Yg[vi, ui], zs
        zps, xns, yns, ups, vps = zp[vi, ui], xn[vi, ui], yn[vi, ui], up[vi, ui], vp[vi, ui]

        # 5. shadow test, 3x3 percentage-closer filtering
        Hs, Ws = shadow_depth_m.shape
        us = _F(fxs) * xns + _F(cxs)
        vs = _F(fys) * yns + _F(cys)
        inb = (us > _F(-4)) & (us < _F(Ws + 4)) & (vs > _F(-4)) & (vs < _F(Hs + 4))
        iu = np.floor(np.where(inb, us, 0) + _F(0.5)).astype(np.int64)
        iv = np.floor(np.where(inb, vs, 0) + _F(0.5)).astype(np.int64)
        q = _F(shadow_bias_m) + _F(shadow_bias_rel) * zps
        n_in = np.zeros(zs.shape, np.int64)
        n_lit = np.zeros(zs.shape, np.int64)
        for dv in (-1, 0, 1):
            sv = iv + dv
            for du in (-1, 0, 1):
                su = iu + du
                inside = inb & (su >= 0) & (su < Ws) & (sv >= 0) & (sv < Hs)
                d = shadow_depth_m[np.clip(sv, 0, Hs - 1), np.clip(su, 0, Ws - 1)]
                occluded = (d > 0) & (d <= _FMAX) & (zps > d + q)
                n_in += inside
                n_lit += inside & ~occluded
        lit = np.where(
            n_in > 0, n_lit.astype(np.float32) / np.maximum(n_in, 1).astype(np.float32), _F(1)
        )

        # 2. normal from the back-projected neighbours
        zpad = np.zeros((H + 2, W + 2), np.float32)
        zpad[1:-1, 1:-1] = z
        axp = np.zeros(W + 2, np.float32)
        axp[1:-1] = ax
        byp = np.zeros(H + 2, np.float32)
        byp[1:-1] = by
        zl, zr = zpad[vi + 1, ui], zpad[vi + 1, ui + 2]
        zu, zd = zpad[vi, ui + 1], zpad[vi + 2, ui + 1]
        b = by[vi]
        a = ax[ui]
        dux, duy, duz, has_u = _difference(
            zs, (X, Y, Z), zl, (zl * axp[ui], zl * b, zl), zr, (zr * axp[ui + 2], zr * b, zr)
        )
        bu, bd = byp[vi], byp[vi + 2]
        dvx, dvy, dvz, has_v = _difference(
            zs, (X, Y, Z), zu, (zu * a, zu * bu, zu), zd, (zd * a, zd * bd, zd)
        )
        cxn = duy * dvz - duz * dvy
        cyn = duz * dvx - dux * dvz
        czn = dux * dvy - duy * dvx
        cc = cxn * cxn + cyn * cyn + czn * czn
        use = has_u & has_v & (cc > 0) & (cc <= _FMAX)
        flip = cxn * X + cyn * Y + czn * Z > 0
        nx = np.where(use, np.where(flip, -cxn, cxn), -X)
        ny = np.where(use, np.where(flip, -cyn, cyn), -Y)
        nz = np.where(use, np.where(flip, -czn, czn), -Z)
        inv_n = _F(1) / np.sqrt(nx * nx + ny * ny + nz * nz)
        nx = nx * inv_n
        ny = ny * inv_n
        nz = nz * inv_n

        # 6. incidence and distance to the projector centre
        lx = c[0] - X
        ly = c[1] - Y
        lz = c[2] - Z
        r2 = lx * lx + ly * ly + lz * lz
        r = np.sqrt(r2)
        cosi = (nx * lx + ny * ly + nz * lz) / r
        cosi = np.where(cosi > 0, cosi, _F(0))

        # 7. irradiance; 4. bilinear emission with the gamma applied per texel (seed 3.4)
        g = _F(projector_irradiance) * cosi / r2 * lit
        x0 = np.floor(ups).astype(np.int64)
        y0 = np.floor(vps).astype(np.int64)
        fxw = ups - x0.astype(np.float32)
        fyw = vps - y0.astype(np.float32)
        gxw = _F(1) - fxw
        gyw = _F(1) - fyw
        xa, xb = np.maximum(x0, 0), np.minimum(x0 + 1, Wp - 1)
        ya, yb = np.maximum(y0, 0), np.minimum(y0 + 1, Hp - 1)
        eb = emit[bitmap]
        if not rgb:
            eb = eb[:, :, None]
        gx1, fx1, gy1, fy1 = gxw[:, None], fxw[:, None], gyw[:, None], fyw[:, None]
        e = gy1 * (gx1 * eb[ya, xa] + fx1 * eb[ya, xb]) + fy1 * (
            gx1 * eb[yb, xa] + fx1 * eb[yb, xb]
        )
        E = g[:, None] * e  # (N, 1) or (N, 3)

    irr = np.zeros((H, W, 3), np.float32)
    # pixels with cos = 0 or lit = 0 get E = 0 exactly (as in C++, where they are "unlit")
    irr[vi, ui] = np.where((g > 0)[:, None], E, _F(0))
    # 8. colour
    out_lin = room_lin + albedo_lin * irr
    result = encode(out_lin, enc)
    if out is None:
        out = result
    else:
        out[...] = result
    if irradiance_out is None:
        irradiance_out = irr
    else:
        irradiance_out[...] = irr
    return out, irradiance_out
