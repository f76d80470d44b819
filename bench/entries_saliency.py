"""Bench entries of the saliency family (cpp/include/camproj/saliency.hpp).

``opencv_saliency`` is the OpenCV-Python peer: the same model (Itti et al. 1998 with the
disparity feature of seed §3.3 and the weights of seed §2.2) written the way one would with
OpenCV: cv2.pyrDown for the pyramids, cv2.filter2D with the full 9x9 Gabor kernels,
cv2.resize INTER_LINEAR for the across-scale maps and cv2.dilate for the 3x3 maxima of N(.),
numpy for the per-pixel feature formulas; the disparity (scaled to [0, 1]) goes through the
same pyramid and centre-surround maps as the intensity. It is not bit-exact (OpenCV rounds
differently, so N(.) may pick slightly different local maxima), but it computes the same maps.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np
from harness import Case, cv2, entry

from camproj import _core
from camproj.reference import saliency as ref

_F = np.float32


def _normalize_cv(m: np.ndarray, floor: float) -> np.ndarray:
    """N(.) with cv2.dilate for the 3x3 maxima (same rule as ref.normalize)."""
    mx = float(m.max())
    if not mx > floor:
        return np.zeros_like(m)
    dil = cv2.dilate(m, np.ones((3, 3), np.uint8))  # the border does not count
    cand = (m >= dil) & (m > _F(ref.LOCAL_MAX_FRACTION * _F(mx)))
    ys, xs = np.nonzero(cand)
    p = np.pad(m, 1, constant_values=-1.0)
    v = m[ys, xs]
    keep = (v > p[ys, xs]) & (v > p[ys, xs + 1]) & (v > p[ys, xs + 2]) & (v > p[ys + 1, xs])
    q = (v[keep] / _F(mx)).astype(np.float64)
    mbar = (float(q.sum()) - 1.0) / (q.size - 1) if q.size > 1 else 0.0
    return m * _F((1.0 - mbar) ** 2 / mx)


def opencv_saliency(
    rgb: np.ndarray, disparity: np.ndarray, weight_tau: float = 0.5
) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The OpenCV-Python peer of camproj._core.saliency (see the module docstring)."""
    H, W = ref.check_inputs(rgb, disparity, weight_tau)
    feats = ref.level0_features(rgb) + (ref.disparity_feature(disparity),)
    pyr = []
    for f in feats:
        levels = [f]
        for _ in range(1, ref.LEVELS):
            levels.append(cv2.pyrDown(levels[-1]))
        pyr.append(levels)
    I_, R_, G_, B_, Y_, D_ = pyr
    lv = range(ref.OUTPUT_LEVEL, ref.LEVELS)
    kernels = ref.gabor_kernels_2d()
    chans = {
        "I": {lev: I_[lev] for lev in lv},
        "D": {lev: D_[lev] for lev in lv},
        "RG": {lev: cv2.subtract(R_[lev], G_[lev]) for lev in lv},
        "BY": {lev: cv2.subtract(B_[lev], Y_[lev]) for lev in lv},
    }
    for deg in ref.ORIENTATIONS_DEG:
        chans[f"O{deg}"] = {
            lev: np.abs(cv2.filter2D(I_[lev], cv2.CV_32F, kernels[deg])) for lev in lv
        }
    size2 = (W // 4, H // 4)

    def feature_sum(names: Tuple[str, ...]) -> np.ndarray:
        acc = np.zeros(size2[::-1], np.float32)
        for name in names:
            ch = chans[name]
            for c, s in ref.PAIRS:
                cen = ch[c]
                up = cv2.resize(ch[s], cen.shape[::-1], interpolation=cv2.INTER_LINEAR)
                fm = cv2.absdiff(cen, up)
                if c != ref.OUTPUT_LEVEL:
                    fm = cv2.resize(fm, size2, interpolation=cv2.INTER_LINEAR)
                acc += _normalize_cv(fm, ref.FEATURE_FLOOR)
        return ref.scale_to_unit(acc)

    cons = np.stack(
        [
            feature_sum(("I",)),
            feature_sum(("RG", "BY")),
            feature_sum(tuple(f"O{deg}" for deg in ref.ORIENTATIONS_DEG)),
            feature_sum(("D",)),
        ]
    )
    weights = np.array([ref.feature_weight(m, weight_tau) for m in cons], np.float32)
    sal = np.tensordot(weights, cons, axes=1).astype(np.float32)
    smax = float(sal.max())
    if smax > 0:
        sal /= _F(smax)
    return sal, cons, weights


@entry("saliency_640x480")
def _saliency() -> Case:
    """Saliency map of a rendered-like 640x480 table-top frame (boxes, a sphere, a
    cylinder on a beige table; object-only disparity): 9-level pyramids, 48 centre-surround
    feature maps, N(.), the seed §2.2 weights; outputs at 160x120."""
    rgb, disp = ref.synthetic_table_scene(480, 640, seed=0)
    peers = {}
    note = "peer: cv2.pyrDown/filter2D/resize/dilate + numpy"
    if cv2 is not None and hasattr(cv2, "saliency"):
        # opencv-contrib's own static saliency models on the same frame (colour only: they
        # have no depth channel): spectral residual (Hou and Zhang, CVPR 2007) and fine
        # grained (Montabone and Soto, 2010)
        bgr = np.ascontiguousarray(rgb[:, :, ::-1])
        sr = cv2.saliency.StaticSaliencySpectralResidual_create()
        fg = cv2.saliency.StaticSaliencyFineGrained_create()
        peers["contrib_spectral_residual"] = lambda: sr.computeSaliency(bgr)
        peers["contrib_fine_grained"] = lambda: fg.computeSaliency(bgr)
        note += "; contrib: cv2.saliency spectral residual, fine grained (colour only)"
    else:
        note += "; cv2.saliency absent (opencv-contrib-python-headless not installed)"
    return Case(
        cpp=lambda: _core.saliency(rgb, disp),
        reference=lambda: ref.saliency(rgb, disp),
        peer=None if cv2 is None else (lambda: opencv_saliency(rgb, disp)),
        peers=peers,
        note=note,
        input_bytes=rgb.nbytes + disp.nbytes,
    )
