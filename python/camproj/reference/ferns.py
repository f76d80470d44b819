"""Numpy twin of ``camproj._core.ferns_train`` / ``ferns_classify`` (cpp/include/camproj/ferns.hpp).

Random ferns (Özuysal, Calonder, Lepetit and Fua, TPAMI 2010): each template keypoint is a
class; its appearance is learnt from many random affine views of the template; a fern is
S binary comparisons of box-smoothed intensities at random offset pairs around the
keypoint, and its S bits index a class-conditional histogram. With a Dirichlet prior u
the stored log-probabilities are log((N_mfc + u) / (N_c + 2^S u)); a query keypoint is
given the class of largest sum of log-probabilities over the ferns (their
semi-naive Bayesian classifier). Seed 003 §III-B uses ferns as the real-time matcher of fine motion.

All random draws (the comparison pairs, the warps) are inputs; the warp, the box sums and
the counting do the same operations as the C++, so the counts are equal exactly and the
log-probabilities to float32 rounding of ``log``.

References
----------
M. Özuysal, M. Calonder, V. Lepetit and P. Fua, "Fast keypoint recognition using random
ferns", IEEE TPAMI 32(3):448-461, 2010.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from camproj.reference._checks import require as _require


def warp(template: np.ndarray, A: np.ndarray, background: int = 0) -> np.ndarray:
    """The template seen through the affine map A (template pixel -> image pixel), bilinear,
    ``background`` outside; values rounded as floor(v + 0.5)."""
    T = _require(template, "template", np.uint8, 2)
    _check_image(T, "template")
    T = T.astype(np.float64)
    A = _require(A, "A", np.float64, (2, 3))
    a, b, c, d = A[0, 0], A[0, 1], A[1, 0], A[1, 1]
    det = a * d - b * c
    if not abs(det) > 1e-12 or not np.all(np.isfinite(A)):
        raise ValueError("warps: each affine map must be finite and invertible")
    i00, i01, i10, i11 = d / det, -b / det, -c / det, a / det
    i02 = -(i00 * A[0, 2] + i01 * A[1, 2])
    i12 = -(i10 * A[0, 2] + i11 * A[1, 2])
    H, W = T.shape
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    xs = (i00 * u + i01 * v) + i02
    ys = (i10 * u + i11 * v) + i12
    x0, y0 = np.floor(xs), np.floor(ys)
    ok = (x0 >= 0) & (y0 >= 0) & (x0 + 1 <= W - 1) & (y0 + 1 <= H - 1)
    fx, fy = xs - x0, ys - y0
    xi = np.where(ok, x0, 0).astype(np.int64)
    yi = np.where(ok, y0, 0).astype(np.int64)
    val = (
        (((1.0 - fx) * (1.0 - fy)) * T[yi, xi] + (fx * (1.0 - fy)) * T[yi, xi + 1])
        + ((1.0 - fx) * fy) * T[yi + 1, xi]
        + (fx * fy) * T[yi + 1, xi + 1]
    )
    out = np.clip(np.floor(val + 0.5), 0, 255).astype(np.uint8)
    out[~ok] = background
    return out


def _integral(im: np.ndarray) -> np.ndarray:
    S = np.zeros((im.shape[0] + 1, im.shape[1] + 1), np.int64)
    S[1:, 1:] = np.cumsum(np.cumsum(im.astype(np.int64), axis=0), axis=1)
    return S


def _box(S: np.ndarray, x: np.ndarray, y: np.ndarray, r: int) -> np.ndarray:
    return S[y + r + 1, x + r + 1] - S[y - r, x + r + 1] - S[y + r + 1, x - r] + S[y - r, x - r]


def _indices(S: np.ndarray, pairs: np.ndarray, x: np.ndarray, y: np.ndarray, r: int) -> np.ndarray:
    """(n, M) fern indices of keypoints (x, y)."""
    M, Sd = pairs.shape[:2]
    f = np.zeros((len(x), M), np.int64)
    for s in range(Sd):
        p = pairs[:, s]  # (M, 4)
        b1 = _box(S, x[:, None] + p[None, :, 0], y[:, None] + p[None, :, 1], r)
        b2 = _box(S, x[:, None] + p[None, :, 2], y[:, None] + p[None, :, 3], r)
        f = (f << 1) | (b1 < b2)
    return f


MAX_RADIUS = 1024  # patch_radius and box_radius, as the kernel
MAX_PIXELS = 1 << 26  # template and image
MAX_MODEL_ENTRIES = 1 << 26  # M * 2^S * C


def _check_image(im: np.ndarray, name: str) -> None:
    if im.shape[0] * im.shape[1] > MAX_PIXELS:
        raise ValueError(f"{name}: at most 2^26 pixels, got {im.shape[0]} x {im.shape[1]}")


def _inside(x: np.ndarray, y: np.ndarray, margin: int, W: int, H: int) -> np.ndarray:
    return (x - margin >= 0) & (y - margin >= 0) & (x + margin <= W - 1) & (y + margin <= H - 1)


@dataclass
class FernsModel:
    """Trained ferns: ``counts`` and ``log_prob`` are (M, 2^S, C)."""

    pairs: np.ndarray
    depth: int
    patch_radius: int
    box_radius: int
    prior: float
    keypoints: np.ndarray
    counts: np.ndarray
    class_samples: np.ndarray
    log_prob: np.ndarray

    @property
    def n_ferns(self) -> int:
        return self.pairs.shape[0]

    @property
    def n_classes(self) -> int:
        return self.keypoints.shape[0]


def ferns_train(
    template: np.ndarray,
    keypoints: np.ndarray,
    pairs: np.ndarray,
    warps: np.ndarray,
    *,
    patch_radius: int = 15,
    box_radius: int = 2,
    prior: float = 1.0,
    background: int = 0,
) -> FernsModel:
    """Train M ferns of S comparisons on the template keypoints under the given warps.

    Parameters
    ----------
    template : (H, W) uint8
    keypoints : (C, 2) int32, template keypoints (x, y): the classes.
    pairs : (M, S, 4) int32 offsets (dx1, dy1, dx2, dy2) in [-patch_radius, patch_radius].
    warps : (W, 2, 3) float64 affine maps, template pixel -> warped pixel.
    patch_radius, box_radius : patch half size and box-smoothing half size, px.
    prior : Dirichlet prior u.
    background : value outside the warped template.

    Returns
    -------
    FernsModel
    """
    T = _require(template, "template", np.uint8, 2)
    kp = _require(keypoints, "keypoints", np.int32, (-1, 2))
    pairs = _require(pairs, "pairs", np.int32, (-1, -1, 4))
    warps = _require(warps, "warps", np.float64, (-1, 2, 3))
    if not 0 < prior <= 1e30:
        raise ValueError(f"prior: must be in (0, 1e30], got {prior}")
    M, Sd = pairs.shape[:2]
    if not 1 <= Sd <= 16:
        raise ValueError("depth: must be in [1, 16]")
    if M < 1 or kp.shape[0] < 1 or warps.shape[0] < 1:
        raise ValueError("pairs, keypoints, warps: M, C and W must be >= 1")
    if not 1 <= patch_radius <= MAX_RADIUS:
        raise ValueError(f"patch_radius: must be in [1, {MAX_RADIUS}], got {patch_radius}")
    if not 0 <= box_radius <= MAX_RADIUS:
        raise ValueError(f"box_radius: must be in [0, {MAX_RADIUS}], got {box_radius}")
    _check_image(T, "template")
    if M * (1 << Sd) * kp.shape[0] > MAX_MODEL_ENTRIES:
        raise ValueError("pairs, keypoints: M * 2^S * C model entries, at most 2^26")
    if pairs.min() < -patch_radius or pairs.max() > patch_radius:  # not abs: INT32_MIN
        raise ValueError("pairs: offsets must lie in [-patch_radius, patch_radius]")
    C, F = kp.shape[0], 1 << Sd
    H, W = T.shape
    counts = np.zeros((M, F, C), np.int64)
    samples = np.zeros(C, np.int64)
    margin = patch_radius + box_radius
    kx, ky = kp[:, 0].astype(np.float64), kp[:, 1].astype(np.float64)
    for A in warps:
        im = warp(T, np.ascontiguousarray(A), background)
        S = _integral(im)
        with np.errstate(invalid="ignore", over="ignore"):  # tested as floats, cast if inside
            xd = np.floor((A[0, 0] * kx + A[0, 1] * ky) + A[0, 2] + 0.5)
            yd = np.floor((A[1, 0] * kx + A[1, 1] * ky) + A[1, 2] + 0.5)
            ok = _inside(xd, yd, margin, W, H)
        x, y = xd[ok].astype(np.int64), yd[ok].astype(np.int64)
        cls = np.nonzero(ok)[0]
        f = _indices(S, pairs, x, y, box_radius)
        for m in range(M):
            np.add.at(counts[m], (f[:, m], cls), 1)
        samples[cls] += 1
    log_prob = np.log((counts + prior) / (samples[None, None, :] + F * prior)).astype(np.float32)
    return FernsModel(pairs, Sd, patch_radius, box_radius, prior, kp, counts, samples, log_prob)


def ferns_classify(model: FernsModel, image: np.ndarray, keypoints: np.ndarray) -> dict:
    """Class (-1 where the patch leaves the image), score (best sum of log-probabilities,
    float32 in fern order) and margin (best minus second) of each query keypoint."""
    im = _require(image, "image", np.uint8, 2)
    kp = _require(keypoints, "keypoints", np.int32, (-1, 2))
    _check_image(im, "image")
    H, W = im.shape
    x, y = kp[:, 0].astype(np.int64), kp[:, 1].astype(np.int64)
    ok = _inside(x, y, model.patch_radius + model.box_radius, W, H)
    n = len(x)
    cls = np.full(n, -1, np.int32)
    score = np.full(n, -np.inf, np.float32)
    margin = np.zeros(n, np.float32)
    if ok.any():
        f = _indices(_integral(im), model.pairs, x[ok], y[ok], model.box_radius)
        acc = np.zeros((len(f), model.n_classes), np.float32)
        for m in range(model.n_ferns):
            acc += model.log_prob[m, f[:, m], :]
        best = np.argmax(acc, axis=1)
        top = acc[np.arange(len(f)), best]
        if model.n_classes > 1:
            rest = acc.copy()
            rest[np.arange(len(f)), best] = -np.inf
            second = rest.max(axis=1)
        else:
            second = top
        cls[ok], score[ok], margin[ok] = best, top, top - second
    return {"cls": cls, "score": score, "margin": margin}
