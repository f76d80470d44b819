"""Numpy twin of the saliency kernel ``camproj._core.saliency``.

Itti-Koch-Niebur saliency (Itti, Koch & Niebur 1998, IEEE PAMI 20(11), "A model of
saliency-based visual attention for rapid scene analysis") with the pre-processed disparity
as a fourth feature (seed section 3.3) and the information-theoretic feature map weighting
of seed section 2.2 (``p(M)``, ``W(M) = -log p(M)``, ``S = sum_i W(M_i) M_i``).

Every step below is written out in the same float32 operations, in the same order, as
cpp/src/saliency.cpp, so the twin reproduces the C++ maps bit for bit (the only sums whose
order differs are the ``p(M)`` sums, in float64: the weights agree to float rounding).
The math (sizes for a 640x480 input in brackets):

1. Level-0 features from ``rgb`` (H, W, 3) uint8, with ``s = r8 + g8 + b8`` (an integer):
   intensity ``I = float(s) * float32(1 / 765)``; colour, where ``10 s >= max(s)`` and ``s > 0``
   (``I >= 0.1 max I``): ``inv = 3 / float(s)``, ``r = r8 inv``, ``g = g8 inv``,
   ``b = b8 inv`` (``r8 / 255`` normalised by ``I``), else ``r = g = b = 0``;
   ``R = r - (g + b) 0.5``, ``G = g - (r + b) 0.5``, ``B = b - (r + g) 0.5``,
   ``Y = ((r + g) 0.5 - |r - g| 0.5) - b``, negatives set to 0.
   Disparity: a value ``d`` is valid when ``FLT_MIN <= d <= 1e30`` (NaN, inf, negatives,
   zero, denormals and absurdly large values count as 0; the cap keeps the sums finite);
   ``D = d * float32(1 / max d)`` over the valid values (``disparity_feature``; 0 when none
   is valid): the disparity's units are arbitrary, and on I's [0, 1] scale the feature-map
   floor of step 5 means the same for D as for I.
2. Gaussian pyramid, levels 0..8 [640x480 ... 3x2], ``pyr_down``: the 5-tap binomial
   ``[1, 4, 6, 4, 1]`` with decimation, border reflect-101 (what cv2.pyrDown computes; size
   ``((w + 1) // 2, (h + 1) // 2)``), horizontal pass first then vertical, each pass
   ``((a0 + a4) + (a1 + a3) * 4) + a2 * 6`` and the result times ``1 / 256``. Pyramids of
   I, R, G, B, Y and D to level 8.
3. Per level ``l`` in 2..8: ``RG = R - G``, ``BY = B - Y``; orientation: the real part of
   four 9x9 Gabor filters (see ``gabor_kernels``) on ``I_l``, absolute response, computed
   separably (a 9-tap horizontal pass, then a 9-tap vertical pass, taps accumulated in
   order, border reflect-101).
4. Centre-surround pairs ``(c, s)`` = (2,5) (2,6) (3,6) (3,7) (4,7) (4,8). ``up`` is
   bilinear resizing with cv2.resize INTER_LINEAR half-pixel centres (``resize``).
   Intensity ``|I_c - up(I_s)|``; colour ``|RG_c - up(RG_s)|`` and ``|BY_c - up(BY_s)|``
   (the centre-surround difference of each opponency, as Itti's own code does; the
   paper's ``|(R-G)(c) - (G-R)(s)|`` reads as a sum, which lights up any uniform colour);
   orientation ``|O_c - up(O_s)|``; disparity ``|D_c - up(D_s)|`` (as the intensity):
   6 + 12 + 24 + 6 feature maps.
5. Each feature map is brought to level 2 (``up``, when ``c > 2``), normalised with
   ``normalize(map, FEATURE_FLOOR)`` and summed, channel by channel (I; RG then BY;
   0, 45, 90, 135 degrees; D) and pair by pair in the order above, into the intensity,
   colour, orientation and disparity conspicuity maps, each then scaled to [0, 1]
   (``scale_to_unit``; seed 2.2 normalises "to the same scale" and lets the IT weights
   decide; Itti's N would suppress a map with several similar objects). Why the
   disparity goes through centre-surround rather than serving as ``D_2`` itself: the
   pre-processed disparity is object-only (zero but on the objects), so nearly all of
   its mass lies above ``tau * max``, ``p(M) ~ 1`` and ``W = -log p(M) ~ 0`` (0.05 on
   ``synthetic_table_scene``, against 0.9 to 2.6 for the other maps): depth would hardly
   count, against seed 3.3's intent (isolate the objects out of the table plane). Its
   centre-surround maps have the structure of the other features' maps, so the IT
   weights compare like with like (W 0.90 there).
6. Weights ``W_i = feature_weight(M_i, weight_tau)`` and
   ``S = ((W0 M0 + W1 M1) + W2 M2) + W3 M3``, divided by its maximum when that is > 0.
"""

from __future__ import annotations

import math
from typing import Dict, List, Tuple

import numpy as np

from camproj.reference._checks import require as _require

LEVELS = 9  # pyramid levels 0..8
OUTPUT_LEVEL = 2  # the maps are returned at level 2, (H / 4, W / 4)
PAIRS = ((2, 5), (2, 6), (3, 6), (3, 7), (4, 7), (4, 8))  # (centre, surround)
GABOR_RADIUS = 4  # 9x9 kernels
GABOR_SIGMA = 2.0  # Gaussian envelope, pixels of the pyramid level
GABOR_LAMBDA = 4.0  # wavelength, pixels of the pyramid level
ORIENTATIONS_DEG = (0, 45, 90, 135)
LOCAL_MAX_FRACTION = np.float32(0.05)  # a local maximum must exceed 0.05 * max
FEATURE_FLOOR = np.float32(1e-4)  # a feature map whose max is <= this is zero
COLOUR_LUMA_DIVISOR = 10  # colour only where I >= max(I) / 10
MIN_SIZE = 64
INV_765 = np.float32(1.0 / 765.0)  # I = float(s) * float32(1 / 765)
MAX_DISPARITY = np.float32(1e30)  # valid disparities: FLT_MIN <= d <= 1e30

_F = np.float32
_FLT_MIN = np.float32(np.finfo(np.float32).tiny)


# ---------------------------------------------------------------------------- primitives
def reflect101(idx: np.ndarray, n: int) -> np.ndarray:
    """Reflect-101 border (OpenCV's BORDER_REFLECT_101 / BORDER_DEFAULT) for any index."""
    idx = np.asarray(idx, np.int64)
    if n == 1:
        return np.zeros_like(idx)
    period = 2 * n - 2
    i = np.mod(idx, period)
    return np.where(i >= n, period - i, i)


def _five(a0: np.ndarray, a1: np.ndarray, a2: np.ndarray, a3: np.ndarray, a4: np.ndarray):
    return ((a0 + a4) + (a1 + a3) * _F(4)) + a2 * _F(6)


def pyr_down(a: np.ndarray) -> np.ndarray:
    """One pyramid step: [1,4,6,4,1]/16 in x then y, decimation, reflect-101, float32."""
    h, w = a.shape
    xd = 2 * np.arange((w + 1) // 2)
    cols = [reflect101(xd + k, w) for k in range(-2, 3)]
    t = _five(*(a[:, c] for c in cols))
    yd = 2 * np.arange((h + 1) // 2)
    rows = [reflect101(yd + k, h) for k in range(-2, 3)]
    return _five(*(t[r] for r in rows)) * _F(1.0 / 256.0)


def _linear_table(ns: int, nd: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Source indices and weights of bilinear resizing ``ns -> nd`` along one axis."""
    scale = ns / nd
    f = ((np.arange(nd, dtype=np.float64) + 0.5) * scale - 0.5).astype(np.float32)
    i0 = np.floor(f).astype(np.int64)
    fr = f - i0.astype(np.float32)
    edge = (i0 < 0) | (i0 >= ns - 1)
    i0 = np.clip(i0, 0, ns - 1)
    fr = np.where(edge, _F(0), fr)
    i1 = np.minimum(i0 + 1, ns - 1)
    return i0, i1, _F(1) - fr, fr


def resize(a: np.ndarray, shape: Tuple[int, int]) -> np.ndarray:
    """Bilinear resize to ``shape`` = (h, w): horizontal pass, then vertical.

    Pixel centres at ``(d + 0.5) * ns / nd - 0.5`` (cv2.resize INTER_LINEAR), the sample
    clamped to the first / last pixel outside them (weight pair (1, 0)).
    """
    hd, wd = shape
    hs, ws = a.shape
    x0, x1, ax0, ax1 = _linear_table(ws, wd)
    t = a[:, x0] * ax0 + a[:, x1] * ax1
    y0, y1, by0, by1 = _linear_table(hs, hd)
    return t[y0] * by0[:, None] + t[y1] * by1[:, None]


def _seq_sum(values: List[float]) -> float:
    """Left-to-right float64 sum (the C++ order)."""
    total = 0.0
    for v in values:
        total = total + v
    return total


def gabor_kernels() -> Dict[str, np.ndarray]:
    """The 1-D factors of the four 9x9 Gabor kernels (float32) and the DC term ``kappa45``.

    Envelope ``g(x) = exp(-x^2 / (2 sigma^2))`` normalised to sum 1 over x = -4..4
    (sigma = 2), isotropic (gamma = 1), wave number ``k = 2 pi / lambda`` (lambda = 4),
    phase 0 (the real, even part), made exactly zero-mean (Gaussian-weighted DC removed):

    * 0 deg (modulated along x): ``K0(y, x) = g(y) h0(x)``, ``h0 = g (cos(k x) - kappa0)``,
      ``kappa0 = sum g cos(k x)``;
    * 90 deg (along y): ``K90(y, x) = h0(y) g(x)``;
    * 45 / 135 deg (along x + y / y - x), with ``a = k / sqrt 2``, ``gc = g cos(a x)``,
      ``gs = g sin(a x)``: ``K45 = gc gc^T - gs gs^T - kappa45 g g^T`` and
      ``K135 = gc gc^T + gs gs^T - kappa45 g g^T`` (cos(a(x + y)) and cos(a(y - x))
      expanded), ``kappa45 = (sum gc)^2 - (sum gs)^2``.

    The kernels are symmetric, so correlation and convolution agree. Their scale does not
    matter: N(.) rescales every map.
    """
    # scalar libm calls and left-to-right sums in float64, exactly as the C++ computes them
    xs = [float(x) for x in range(-GABOR_RADIUS, GABOR_RADIUS + 1)]
    g = [math.exp(-(x * x) / (2.0 * GABOR_SIGMA * GABOR_SIGMA)) for x in xs]
    total = _seq_sum(g)
    g = [v / total for v in g]
    k = 2.0 * math.pi / GABOR_LAMBDA
    kappa0 = _seq_sum([gv * math.cos(k * x) for gv, x in zip(g, xs)])
    h0 = [gv * (math.cos(k * x) - kappa0) for gv, x in zip(g, xs)]
    a = k / math.sqrt(2.0)
    gc = [gv * math.cos(a * x) for gv, x in zip(g, xs)]
    gs = [gv * math.sin(a * x) for gv, x in zip(g, xs)]
    sc, ss = _seq_sum(gc), _seq_sum(gs)
    kappa45 = sc * sc - ss * ss
    g, h0, gc, gs = (np.array(v, np.float64) for v in (g, h0, gc, gs))
    return {
        "g": g.astype(np.float32),
        "h0": h0.astype(np.float32),
        "gc": gc.astype(np.float32),
        "gs": gs.astype(np.float32),
        "kappa45": np.float32(kappa45),
    }


def gabor_kernels_2d() -> Dict[int, np.ndarray]:
    """The four 9x9 Gabor kernels as full float32 matrices (``K[y, x]``), for OpenCV peers."""
    k = gabor_kernels()
    g, h0, gc, gs = (k[n].astype(np.float64) for n in ("g", "h0", "gc", "gs"))
    kap = float(k["kappa45"])
    return {
        0: np.outer(g, h0).astype(np.float32),
        45: (np.outer(gc, gc) - np.outer(gs, gs) - kap * np.outer(g, g)).astype(np.float32),
        90: np.outer(h0, g).astype(np.float32),
        135: (np.outer(gc, gc) + np.outer(gs, gs) - kap * np.outer(g, g)).astype(np.float32),
    }


def _hconv9(a: np.ndarray, k: np.ndarray) -> np.ndarray:
    h, w = a.shape
    p = a[:, reflect101(np.arange(-GABOR_RADIUS, w + GABOR_RADIUS), w)]
    out = k[0] * p[:, 0:w]
    for j in range(1, 2 * GABOR_RADIUS + 1):
        out = out + k[j] * p[:, j : j + w]
    return out


def _vconv9(a: np.ndarray, k: np.ndarray) -> np.ndarray:
    h, w = a.shape
    p = a[reflect101(np.arange(-GABOR_RADIUS, h + GABOR_RADIUS), h)]
    out = k[0] * p[0:h]
    for j in range(1, 2 * GABOR_RADIUS + 1):
        out = out + k[j] * p[j : j + h]
    return out


def orientation_maps(intensity: np.ndarray) -> Tuple[np.ndarray, ...]:
    """``|Gabor_theta * I|`` for theta = 0, 45, 90, 135 degrees (separable evaluation)."""
    k = gabor_kernels()
    hg = _hconv9(intensity, k["g"])
    hh = _hconv9(intensity, k["h0"])
    hc = _hconv9(intensity, k["gc"])
    hs = _hconv9(intensity, k["gs"])
    o0 = np.abs(_vconv9(hh, k["g"]))
    o90 = np.abs(_vconv9(hg, k["h0"]))
    c = _vconv9(hc, k["gc"])
    s = _vconv9(hs, k["gs"])
    gg = _vconv9(hg, k["g"])
    kap = k["kappa45"]
    o45 = np.abs((c - s) - kap * gg)
    o135 = np.abs((c + s) - kap * gg)
    return o0, o45, o90, o135


def normalize(m: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """Itti's map normalisation N(.) of a non-negative float32 map.

    With ``mx = max(m)``: a map with ``mx <= floor`` is all zeros. A local maximum is a
    pixel ``v > 0.05 mx`` that is ``>`` its 8-neighbours before it in raster order (up-left,
    up, up-right, left) and ``>=`` those after it (right, down-left, down, down-right);
    neighbours outside the map do not count. A plateau of equal values so yields one local
    maximum (its first pixel), and the first pixel equal to ``mx`` always is one.
    ``mbar`` is the mean of ``v / mx`` (float32 quotients, summed in float64, which is exact
    here) over the local maxima except that global one (0 without others). Returns
    ``m * float32((1 - mbar)**2 / mx)``: the map scaled to [0, 1] times ``(1 - mbar)**2``.
    """
    mx = np.float32(m.max())
    if not mx > np.float32(floor):
        return np.zeros_like(m)
    h, w = m.shape
    p = np.full((h + 2, w + 2), -1.0, np.float32)
    p[1:-1, 1:-1] = m
    lm = m > LOCAL_MAX_FRACTION * mx
    lm &= m > p[0:h, 0:w]
    lm &= m > p[0:h, 1 : w + 1]
    lm &= m > p[0:h, 2:]
    lm &= m > p[1 : h + 1, 0:w]
    lm &= m >= p[1 : h + 1, 2:]
    lm &= m >= p[2:, 0:w]
    lm &= m >= p[2:, 1 : w + 1]
    lm &= m >= p[2:, 2:]
    q = (m[lm] / mx).astype(np.float64)
    n = q.size
    mbar = (float(q.sum()) - 1.0) / (n - 1) if n > 1 else 0.0
    scale = np.float32((1.0 - mbar) * (1.0 - mbar) / float(mx))
    return m * scale


def scale_to_unit(m: np.ndarray) -> np.ndarray:
    """A conspicuity map brought to [0, 1] (seed 2.2's "same scale"); zeros stay zeros."""
    mx = np.float32(m.max())
    if not mx > 0:
        return np.zeros_like(m)
    return m * np.float32(1.0 / float(mx))


def feature_weight(m: np.ndarray, tau: float) -> float:
    """Seed section 2.2: ``p(M) = sum M_tau / sum M`` with ``M_tau = M`` where
    ``M > float32(tau) * max M`` (else 0), ``W(M) = -log p(M)`` (natural log); 0 for a map
    with ``sum M = 0`` (and for ``p = 1``)."""
    m = np.asarray(m, np.float32)
    total = float(m.sum(dtype=np.float64))
    if not total > 0:
        return 0.0
    thr = np.float32(tau) * np.float32(m.max())
    above = float(np.where(m > thr, m, _F(0)).sum(dtype=np.float64))
    p = above / total
    return float(-np.log(p)) if p < 1.0 else 0.0


# --------------------------------------------------------------------------------- model
def check_inputs(rgb: object, disparity: object, weight_tau: float) -> Tuple[int, int]:
    """Validate the arguments of ``saliency``; returns (H, W)."""
    rgb = _require(rgb, "rgb", np.uint8, 3)
    if rgb.shape[2] != 3:
        raise ValueError(f"rgb: axis 2 must have length 3, got shape {rgb.shape}")
    disparity = _require(disparity, "disparity", np.float32, 2)
    H, W = rgb.shape[:2]
    if disparity.shape != (H, W):
        raise ValueError(f"disparity: shape {disparity.shape} must be (H, W) of rgb's {rgb.shape}")
    if H % 4 or W % 4 or H < MIN_SIZE or W < MIN_SIZE:
        raise ValueError(
            f"rgb: height and width must be multiples of 4 and >= {MIN_SIZE}, got {H}x{W}"
        )
    if not (0.0 <= weight_tau and np.float32(weight_tau) < 1):
        raise ValueError(f"weight_tau: must be in [0, 1), got {weight_tau}")
    return H, W


def level0_features(rgb: np.ndarray) -> Tuple[np.ndarray, ...]:
    """I, R, G, B, Y at level 0 (step 1), float32."""
    c = rgb.astype(np.int32)
    s = c[..., 0] + c[..., 1] + c[..., 2]
    inten = s.astype(np.float32) * INV_765
    ok = (COLOUR_LUMA_DIVISOR * s >= int(s.max())) & (s > 0)
    inv = np.where(ok, _F(3) / np.maximum(s, 1).astype(np.float32), _F(0))
    r = c[..., 0].astype(np.float32) * inv
    g = c[..., 1].astype(np.float32) * inv
    b = c[..., 2].astype(np.float32) * inv
    half = _F(0.5)
    R = r - (g + b) * half
    G = g - (r + b) * half
    B = b - (r + g) * half
    Y = ((r + g) * half - np.abs(r - g) * half) - b
    R, G, B, Y = (np.where(x > 0, x, _F(0)) for x in (R, G, B, Y))
    return inten, R, G, B, Y


def sanitize_disparity(disparity: np.ndarray) -> np.ndarray:
    """Valid values (``FLT_MIN <= d <= 1e30``) kept, others (NaN, inf, <= 0, ...) 0 (step 1)."""
    with np.errstate(invalid="ignore"):
        ok = (disparity >= _FLT_MIN) & (disparity <= MAX_DISPARITY)
    return np.where(ok, disparity, _F(0)).astype(np.float32)


def disparity_feature(disparity: np.ndarray) -> np.ndarray:
    """The level-0 disparity feature ``D`` (step 1): the valid disparities scaled by
    ``float32(1 / max)`` to [0, 1], the scale of ``I`` (zeros where nothing is valid)."""
    return scale_to_unit(sanitize_disparity(disparity))


def saliency(
    rgb: np.ndarray, disparity: np.ndarray, *, weight_tau: float = 0.5
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Saliency map of an RGB image and its pre-processed disparity (see the module doc).

    rgb (H, W, 3) uint8 RGB; disparity (H, W) float32, object-only (0 elsewhere, any
    positive scale: it is scaled to [0, 1]; NaN / inf / negative count as 0); H and W
    multiples of 4 and >= 64.
    Returns ``(saliency (H/4, W/4) float32 in [0, 1], conspicuity (4, H/4, W/4) float32
    [intensity, colour, orientation, disparity], weights (4,) float32)``. Raises TypeError
    for a wrong dtype and ValueError for a wrong shape, size, layout or ``weight_tau``
    outside [0, 1).
    """
    H, W = check_inputs(rgb, disparity, weight_tau)
    feats = level0_features(rgb)
    pyr = []  # pyr[f][lev]: the pyramid of feature f in (I, R, G, B, Y, D)
    for f in feats:
        levels = [f]
        for _ in range(1, LEVELS):
            levels.append(pyr_down(levels[-1]))
        pyr.append(levels)
    levels = [disparity_feature(disparity)]
    for _ in range(1, LEVELS):
        levels.append(pyr_down(levels[-1]))
    pyr.append(levels)
    I_, R_, G_, B_, Y_, D_ = pyr
    lv = range(OUTPUT_LEVEL, LEVELS)
    chans = {
        "I": {lev: I_[lev] for lev in lv},
        "D": {lev: D_[lev] for lev in lv},
        "RG": {lev: R_[lev] - G_[lev] for lev in lv},
        "BY": {lev: B_[lev] - Y_[lev] for lev in lv},
    }
    ori = {lev: orientation_maps(I_[lev]) for lev in lv}
    for t, deg in enumerate(ORIENTATIONS_DEG):
        chans[f"O{deg}"] = {lev: ori[lev][t] for lev in lv}
    out_shape = (H // 4, W // 4)

    def feature_sum(names: Tuple[str, ...]) -> np.ndarray:
        acc = np.zeros(out_shape, np.float32)
        for name in names:
            ch = chans[name]
            for c, s in PAIRS:
                up = resize(ch[s], ch[c].shape)
                fm = np.abs(ch[c] - up)
                if c != OUTPUT_LEVEL:
                    fm = resize(fm, out_shape)
                acc = acc + normalize(fm, FEATURE_FLOOR)
        return scale_to_unit(acc)

    cons = np.stack(
        [
            feature_sum(("I",)),
            feature_sum(("RG", "BY")),
            feature_sum(tuple(f"O{deg}" for deg in ORIENTATIONS_DEG)),
            feature_sum(("D",)),
        ]
    )
    weights = np.array([feature_weight(m, weight_tau) for m in cons], np.float32)
    sal = weights[0] * cons[0]
    for i in range(1, 4):
        sal = sal + weights[i] * cons[i]
    smax = np.float32(sal.max())
    if smax > 0:
        sal = sal / smax
    return sal.astype(np.float32), cons.astype(np.float32), weights


# ------------------------------------------------------------------------ synthetic scene
def synthetic_table_scene(
    height: int = 480, width: int = 640, seed: int = 0
) -> Tuple[np.ndarray, np.ndarray]:
    """A rendered-like table-top frame for tests and benchmarks: ``(rgb, disparity)``.

    A pale wall above a beige table (shading gradient, fine texture, sensor noise), with a
    red box, a blue box, a green box (lit top face, darker front face), a yellow shaded
    sphere and a white cylinder. ``disparity`` (float32, pixels) is what seed Fig. 3(d)
    feeds the model: nonzero on the objects only (table and wall removed), larger for
    nearer objects, with a little noise. Object geometry scales with the image size.
    """
    rng = np.random.default_rng(seed)
    H, W = height, width
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    v, u = y / H, x / W
    img = np.empty((H, W, 3))
    horizon = 0.32
    wall = v < horizon
    img[wall] = (0.80, 0.82, 0.86)
    img[wall] *= (0.85 + 0.15 * v[wall] / horizon)[:, None]
    table = ~wall
    t = (v[table] - horizon) / (1 - horizon)
    img[table] = np.array([0.80, 0.69, 0.52]) * (0.82 + 0.18 * t)[:, None]
    img[table] *= (1 + 0.03 * np.sin(u[table] * 90 + 7 * t))[:, None]  # wood grain
    disp = np.zeros((H, W))
    base_disp = 40.0  # disparity of the table's far edge, pixels

    def box(u0: float, v0: float, u1: float, v1: float, top: float, col: Tuple) -> None:
        """Front face [u0, u1] x [v0 + top, v1], lit top face [u0, u1] x [v0, v0 + top]."""
        col = np.asarray(col)
        front = (u >= u0) & (u < u1) & (v >= v0 + top) & (v < v1)
        lid = (u >= u0) & (u < u1) & (v >= v0) & (v < v0 + top)
        img[front] = col * 0.8
        img[lid] = np.minimum(col * 1.15 + 0.05, 1.0)
        near = base_disp * (1 + 0.8 * v1)  # a box standing nearer has a larger disparity
        disp[front] = near * (1 + 0.05 * (v[front] - v0))
        disp[lid] = near * (0.97 + 0.03 * (v[lid] - v0) / top)

    box(0.12, 0.42, 0.27, 0.66, 0.06, (0.80, 0.10, 0.08))
    box(0.58, 0.38, 0.70, 0.55, 0.04, (0.10, 0.22, 0.75))
    box(0.38, 0.55, 0.48, 0.82, 0.05, (0.12, 0.62, 0.20))
    # sphere
    cu, cv, r = 0.82, 0.72, 0.075
    d2 = ((u - cu) * W) ** 2 + ((v - cv) * H) ** 2
    rp = r * H
    ball = d2 < rp * rp
    nz = np.sqrt(np.clip(1 - d2 / (rp * rp), 0, 1))
    lx, ly = -((u - cu) * W) / rp, -((v - cv) * H) / rp
    shade = np.clip(0.25 + 0.75 * (0.5 * nz + 0.35 * lx + 0.45 * ly), 0.15, 1.0)
    img[ball] = np.array([0.92, 0.80, 0.10]) * shade[ball][:, None]
    disp[ball] = base_disp * (1 + 0.8 * (cv + r)) * (1 + 0.08 * nz[ball])
    # cylinder (a white mug seen from the side)
    cyl = (np.abs(u - 0.33) < 0.035) & (v > 0.36) & (v < 0.50)
    shade = 0.75 + 0.25 * np.cos((u - 0.33) / 0.035 * np.pi / 2)
    img[cyl] = (0.93 * shade[cyl])[:, None] * np.ones(3)
    disp[cyl] = base_disp * (1 + 0.8 * 0.5) * (1 + 0.02 * np.cos((u[cyl] - 0.33) / 0.035))
    img += rng.normal(0.0, 0.008, img.shape)  # sensor noise
    rgb = np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)
    disp = np.where(disp > 0, disp + rng.normal(0.0, 0.1, disp.shape), 0.0)
    return rgb, np.maximum(disp, 0.0).astype(np.float32)
