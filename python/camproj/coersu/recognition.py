"""COERSU's scene analysis: features and the 5-nearest-neighbour classifier (seed 002,
Sec. 3.2, Eqs. 2-5).

Features of a segmented object (one label of the segmentation), in this order:
perimeter (pixels: crack length), area (pixels, m00 of Eq. 5), the shape features

    A = nu20 + nu02                                   (Eq. 2; Hu's phi1)
    B = (nu20 - nu02)^2 + 4 nu11^2                    (Eq. 3; Hu's phi2)

from the normalised central moments nu_pq = mu_pq / mu00^((p+q+2)/2) (Eq. 4) of the
ordinary moments m_pq (Eq. 5), and the mean red, green and blue. "Since the Euclidean
distance function treats every dimension equally", every feature is range-normalised
with the training set's minimum and maximum, x' = (x - min) / (max - min); the distance
is the weighted Euclidean sqrt(sum_k w_k (x'_k - p'_k)^2); the class is the majority of
the 5 nearest prototypes, a tie broken by the smaller summed distance of the tied
classes' neighbours (then by name). The training set: 5 poses of each of 10 objects.

Our extension beyond the seed (issue 15): :data:`FEATURES_EXTENDED` appends two more
shape features, the region's solidity (:func:`solidity`: area over the area of its convex
hull) and Hu's third invariant phi3 (:func:`hu_phi3`, the third-order moments' skew). At
1.9 mm a pixel the fork's and the spoon's seven features overlap (same steel, same
length, similar area); the spoon's wide oval bowl on a narrow handle leaves more of its
convex hull empty than the fork's narrower square head does, and puts more of its mass
at one end (a larger phi3). The fifth pass adds :func:`head_width_ratio`
(:data:`FEATURES_WIDTH`): the widest cross-section of the region's width profile along
its Eq. 7 axis over the handle's, about 2.2-3 for the spoon's bowl and 1.7-2.1 for the
fork's head in the segmented views. The seed's seven-feature classifier and the
nine-feature set stay selectable (``features=FEATURES``, ``FEATURES_EXTENDED``); a store
records which set it holds (``feature_set``, a :data:`FEATURE_SETS` key, and the
``features`` names), and :func:`check_feature_set` refuses one of another set. The
default of every user-facing entry is :data:`DEFAULT_FEATURE_SET`.

References
----------
Seed 002, Sec. 3.2, Eqs. 2-5; Hu, "Visual pattern recognition by moment invariants",
IRE Trans. Inf. Theory 8(2), 1962. Solidity: Gonzalez & Woods, *Digital Image
Processing*, regional descriptors (our addition, not in seed 002).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from camproj import _core
from camproj.coersu.feature_sets import (  # noqa: F401  (re-exported)
    DEFAULT_FEATURE_SET,
    FEATURE_SETS,
    FEATURES,
    FEATURES_EXTENDED,
    FEATURES_WIDTH,
)
from camproj.coersu.orientation import mask_axis
from camproj.errors import InputError

_MOMENT_COL = {"perimeter_px": 12, "area_px": 13, "A": 9, "B": 10, "mean_r": 14, "mean_g": 15}
_MOMENT_COL["mean_b"] = 16
K_NEIGHBOURS = 5
STORE_VERSION = 1


def solidity(mask: np.ndarray) -> float:
    """Solidity of a binary region: its area over the area of its convex hull.

    Each pixel is a unit square, so the area is the pixel count (the seed's m00) and the
    hull is the convex hull of the pixels' corners (an axis-aligned rectangle has
    solidity 1; a comb's gaps between the teeth lower it).

    Parameters
    ----------
    mask : (H, W) array, nonzero inside the region.

    Returns
    -------
    float in (0, 1]; 0 for an empty mask.

    References
    ----------
    Our extension of seed 002's Sec. 3.2 feature vector (Eqs. 2-5 give perimeter, area,
    Hu's phi1 and phi2, mean colour): a regional descriptor (Gonzalez & Woods, *Digital
    Image Processing*, "regional descriptors") that parts the fork from the spoon.
    """
    ys, xs = np.nonzero(np.asarray(mask))
    if xs.size == 0:
        return 0.0
    # the hull of the unit squares is the hull of each row's two extreme squares' corners
    order = np.lexsort((xs, ys))
    ys, xs = ys[order], xs[order]
    first = np.r_[True, ys[1:] != ys[:-1]]
    last = np.r_[ys[1:] != ys[:-1], True]
    y = np.r_[ys[first], ys[first], ys[last], ys[last]].astype(np.float32)
    x = np.r_[xs[first], xs[first], xs[last] + 1, xs[last] + 1].astype(np.float32)
    y[len(y) // 4 : len(y) // 2] += 1
    y[3 * len(y) // 4 :] += 1
    hull = cv2.convexHull(np.stack([x, y], axis=1).reshape(-1, 1, 2))
    return float(xs.size / cv2.contourArea(hull))


def hu_phi3(mask: np.ndarray) -> float:
    """Hu's third moment invariant of a binary region,
    phi3 = (eta30 - 3 eta12)^2 + (3 eta21 - eta03)^2, from its normalised central
    moments eta_pq = mu_pq / mu00^((p+q)/2 + 1) (pixel centres at integer coordinates).

    Parameters
    ----------
    mask : (H, W) array, nonzero inside the region.

    Returns
    -------
    float >= 0 (0 for a centrally symmetric region or an empty mask).

    References
    ----------
    Seed 002, Sec. 3.2, Eqs. 2-5 use Hu's first two invariants (A, B); the third is our
    extension (issue 15). Hu, "Visual pattern recognition by moment invariants", IRE
    Trans. Inf. Theory 8(2), 1962, Eq. for M3.
    """
    ys, xs = np.nonzero(np.asarray(mask))
    if xs.size == 0:
        return 0.0
    x, y = xs - xs.mean(), ys - ys.mean()
    m00 = float(xs.size)

    def eta(p: int, q: int) -> float:
        return float(np.sum(x**p * y**q)) / m00 ** ((p + q) / 2 + 1)

    e30, e21, e12, e03 = eta(3, 0), eta(2, 1), eta(1, 2), eta(0, 3)
    return (e30 - 3 * e12) ** 2 + (3 * e21 - e03) ** 2


def width_profile(mask: np.ndarray) -> np.ndarray:
    """The width profile of a binary region along its principal axis: the region turned
    about its centroid so that its Eq. 7 axis (theta = 1/2 atan2(2 mu11, mu20 - mu02)) is
    horizontal, by bilinear resampling, then the sum across of each one-pixel column
    (pixels across per pixel along), trimmed to the region's extent and oriented so that
    the heavier half comes last (the head of a spoon or a fork).

    Parameters
    ----------
    mask : (H, W) array, nonzero inside the region.

    Returns
    -------
    (n,) float array; empty for an empty mask.

    References
    ----------
    Seed 002, Sec. 3.6, Eq. 7 (the axis) and Sec. 3.2 (features of the segmented
    region); the profile itself is our extension (issue 15).
    """
    axis = mask_axis(mask)
    if axis is None:
        return np.zeros(0)
    xs, ys, cx, cy, th = axis
    x, y = xs - cx, ys - cy
    side = int(math.ceil(2.0 * float(np.hypot(x, y).max()))) + 8
    c, s = math.cos(th), math.sin(th)
    h = side / 2.0  # the centroid goes to the output's centre, the axis to +x
    M = np.array([[c, s, h - (c * cx + s * cy)], [-s, c, h - (-s * cx + c * cy)]])
    turned = cv2.warpAffine(
        (np.asarray(mask) != 0).astype(np.float32), M, (side, side), flags=cv2.INTER_LINEAR
    )
    prof = turned.sum(axis=0).astype(float)
    on = np.nonzero(prof > 0.5)[0]
    prof = prof[on.min() : on.max() + 1]
    n = prof.size
    return prof[::-1] if prof[: n // 2].sum() > prof[n - n // 2 :].sum() else prof


def head_width_ratio(mask: np.ndarray) -> float:
    """The head's width over the handle's, from :func:`width_profile` w: max(w) over the
    median of w between 10 % and 50 % of the length from the lighter end (the handle).

    A spoon's bowl (36 mm on a 12 mm handle in our models) is about 2.2-3 times its
    handle's width in the segmented image, a fork's head (24 mm) 1.7-2.1 times: the
    ratio is scale-free, and unlike the solidity it does not depend on how much of the
    hull the handle's length leaves empty. A region shorter than 10 px gives 1.

    References
    ----------
    Our extension of seed 002's Sec. 3.2 feature vector (issue 15, fifth pass), on the
    Eq. 7 principal axis of Sec. 3.6.
    """
    prof = width_profile(mask)
    n = prof.size
    if n < 10:
        return 1.0
    handle = float(np.median(prof[int(0.1 * n) : max(int(0.5 * n), int(0.1 * n) + 1)]))
    return float(prof.max() / max(handle, 1e-6))


def region_features(
    labels: np.ndarray, n: int, rgb: np.ndarray, features: Sequence[str] = FEATURES
) -> np.ndarray:
    """(n, len(features)) features of labels 1..n (``features`` order, a subset of
    :data:`FEATURES_WIDTH`): the seed's from the kernel's moments, the solidity, phi3 and
    the head's width ratio from the label mask."""
    m = _core.coersu_region_moments(labels, n, rgb)
    return features_from_moments(m, labels, features)


def features_from_moments(m: np.ndarray, labels: np.ndarray, features: Sequence[str]) -> np.ndarray:
    """The ``features`` columns of labels 1..n from the kernel's moment rows ``m`` (n, 17)."""
    bad = [f for f in features if f not in FEATURES_WIDTH]
    if bad:
        raise ValueError(f"features: unknown {bad}, expected names of {FEATURES_WIDTH}")
    out = np.zeros((m.shape[0], len(features)))
    for j, f in enumerate(features):
        if f == "solidity":
            out[:, j] = [solidity(labels == i + 1) for i in range(m.shape[0])]
        elif f == "phi3":
            out[:, j] = [hu_phi3(labels == i + 1) for i in range(m.shape[0])]
        elif f == "head_width_ratio":
            out[:, j] = [head_width_ratio(labels == i + 1) for i in range(m.shape[0])]
        else:
            out[:, j] = m[:, _MOMENT_COL[f]]
    return out


@dataclass
class PrototypeStore:
    """The training prototypes: features (N, F), their class names, the feature weights
    and the training range (min, max per feature) used to normalise; ``feature_names``
    says which features the columns are (the seed's seven, :data:`FEATURES`, or
    :data:`FEATURES_EXTENDED`)."""

    features: np.ndarray
    names: list
    weights: np.ndarray | None = None
    range_min: np.ndarray | None = None
    range_max: np.ndarray | None = None
    feature_names: tuple = FEATURES

    def __post_init__(self) -> None:
        self.feature_names = tuple(self.feature_names)
        if self.feature_names not in FEATURE_SETS.values():
            raise ValueError(f"feature_names: expected one of {list(FEATURE_SETS.values())}")
        nf = len(self.feature_names)
        self.features = np.asarray(self.features, dtype=float).reshape(-1, nf)
        self.names = [str(s) for s in self.names]
        self.weights = np.ones(nf) if self.weights is None else self.weights
        self.weights = np.asarray(self.weights, dtype=float)
        if len(self.names) != self.features.shape[0]:
            raise ValueError("names: one per prototype row")
        if self.weights.shape != (nf,) or np.any(self.weights < 0):
            raise ValueError(f"weights: expected {nf} numbers >= 0")
        if self.range_min is None:
            self.range_min = self.features.min(axis=0) if len(self.names) else np.zeros(nf)
        if self.range_max is None:
            self.range_max = self.features.max(axis=0) if len(self.names) else np.ones(nf)
        self.range_min = np.asarray(self.range_min, dtype=float)
        self.range_max = np.asarray(self.range_max, dtype=float)

    def normalise(self, x: np.ndarray) -> np.ndarray:
        """Range normalisation (x - min) / (max - min); a constant feature spans 1."""
        span = self.range_max - self.range_min
        span = np.where(span > 0, span, 1.0)
        return (np.asarray(x, dtype=float) - self.range_min) / span

    def distances(self, x: np.ndarray) -> np.ndarray:
        """Weighted Euclidean distance of one feature vector to every prototype."""
        d = self.normalise(self.features) - self.normalise(x)[None, :]
        return np.sqrt((self.weights[None, :] * d * d).sum(axis=1))

    def classify(self, x: np.ndarray, k: int = K_NEIGHBOURS) -> tuple[str, dict]:
        """(class name, details) of one feature vector by k-NN majority vote."""
        if not self.names:
            raise ValueError("the prototype store is empty")
        d = self.distances(x)
        order = np.argsort(d, kind="stable")[: min(k, d.size)]
        votes: dict = {}
        for i in order:
            n, s = votes.get(self.names[i], (0, 0.0))
            votes[self.names[i]] = (n + 1, s + float(d[i]))
        best = min(votes.items(), key=lambda kv: (-kv[1][0], kv[1][1], kv[0]))[0]
        return best, {"votes": votes, "neighbours": [self.names[i] for i in order]}

    # -- JSON ---------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "version": STORE_VERSION,
            "feature_set": feature_set_name(self.feature_names),
            "features": list(self.feature_names),
            "weights": self.weights.tolist(),
            "range_min": self.range_min.tolist(),
            "range_max": self.range_max.tolist(),
            "prototypes": [
                {"name": n, "features": f.tolist()} for n, f in zip(self.names, self.features)
            ],
        }

    def save(self, path: str | os.PathLike) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n", encoding="utf-8")

    @staticmethod
    def from_dict(d: object, source: str | None = None) -> PrototypeStore:
        """Check and build a store; a bad field raises :class:`InputError` naming it."""
        if not isinstance(d, dict):
            raise InputError("store", "expected a JSON object", source)
        if d.get("version") != STORE_VERSION:
            raise InputError(
                "version", f"expected {STORE_VERSION}, got {d.get('version')!r}", source
            )
        sets = [list(f) for f in FEATURE_SETS.values()]
        if d.get("features") not in sets:
            raise InputError("features", f"expected one of {sets}", source)
        fnames = tuple(d["features"])
        nf = len(fnames)
        named = d.get("feature_set", feature_set_name(fnames))  # absent in older stores
        if named not in FEATURE_SETS or FEATURE_SETS[named] != fnames:
            raise InputError("feature_set", f"{named!r} does not name the features listed", source)

        def vec(key: str) -> np.ndarray:
            v = d.get(key)
            ok = isinstance(v, list) and len(v) == nf
            if not ok or not all(_finite(x) for x in v):
                raise InputError(key, f"expected {nf} finite numbers", source)
            return np.array(v, dtype=float)

        weights, lo, hi = vec("weights"), vec("range_min"), vec("range_max")
        if np.any(weights < 0):
            raise InputError("weights", "must be >= 0", source)
        protos = d.get("prototypes")
        if not isinstance(protos, list):
            raise InputError("prototypes", "expected a list", source)
        names, feats = [], []
        for i, p in enumerate(protos):
            if not isinstance(p, dict) or not isinstance(p.get("name"), str):
                raise InputError(f"prototypes[{i}].name", "expected a string", source)
            f = p.get("features")
            if not isinstance(f, list) or len(f) != nf or not all(map(_finite, f)):
                raise InputError(f"prototypes[{i}].features", f"expected {nf} numbers", source)
            names.append(p["name"])
            feats.append(f)
        return PrototypeStore(np.array(feats).reshape(-1, nf), names, weights, lo, hi, fnames)

    @staticmethod
    def load(path: str | os.PathLike) -> PrototypeStore:
        source = str(path)
        try:
            d = json.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise InputError("store", f"cannot read: {exc}", source) from exc
        except json.JSONDecodeError as exc:
            raise InputError("json", f"not valid JSON: {exc.msg}", source) from exc
        return PrototypeStore.from_dict(d, source)


def feature_set_name(feature_names: Sequence[str]) -> str:
    """The :data:`FEATURE_SETS` key of ``feature_names`` (a store's columns)."""
    for k, v in FEATURE_SETS.items():
        if tuple(feature_names) == v:
            return k
    raise ValueError(f"features: {list(feature_names)} is none of {list(FEATURE_SETS)}")


def feature_columns(features: str) -> tuple:
    """The columns of the feature set named ``features``; :class:`InputError` naming
    ``features`` when it is none of :data:`FEATURE_SETS`."""
    if features not in FEATURE_SETS:
        raise InputError("features", f"expected one of {list(FEATURE_SETS)}, got {features!r}")
    return FEATURE_SETS[features]


def check_feature_set(store: PrototypeStore, features: str, source: str | None = None) -> None:
    """Raise :class:`InputError` naming ``features`` when ``store`` was trained with
    another feature set than ``features`` (a :data:`FEATURE_SETS` key): its distances
    would compare other columns than the scene's."""
    feature_columns(features)
    held = feature_set_name(store.feature_names)
    if held != features:
        raise InputError(
            "features",
            f"the prototypes were trained with the {held!r} feature set, not {features!r}"
            f" (train again, or pass --coersu-features {held})",
            source,
        )


def loo_accuracy(store: PrototypeStore, weights: np.ndarray, k: int = K_NEIGHBOURS) -> float:
    """Leave-one-out accuracy of ``store``'s own prototypes under ``weights`` (each
    prototype classified by the k-NN vote of the others, ties by summed distance)."""
    x = store.normalise(store.features)
    sq = (x[:, None, :] - x[None, :, :]) ** 2
    return float(_loo_accuracies(sq, store.names, np.asarray(weights, float)[None, :], k)[0])


def _loo_accuracies(sq: np.ndarray, names: list, W: np.ndarray, k: int) -> np.ndarray:
    classes = sorted(set(names))
    y = np.array([classes.index(n) for n in names])
    n = len(names)
    out = np.zeros(len(W))
    for i, w in enumerate(W):
        d = np.sqrt(sq @ w)
        d[np.arange(n), np.arange(n)] = np.inf  # leave the prototype itself out
        nb = np.argsort(d, axis=1, kind="stable")[:, :k]
        nd = np.take_along_axis(d, nb, axis=1)
        onehot = y[nb][:, :, None] == np.arange(len(classes))[None, None, :]
        count = onehot.sum(axis=1)
        dist = (onehot * nd[:, :, None]).sum(axis=1)
        score = count * 1e6 - dist  # most votes, then the smaller summed distance
        score[count == 0] = -np.inf
        out[i] = np.mean(np.argmax(score, axis=1) == y)
    return out


def fit_weights(store: PrototypeStore, levels: Sequence[float] = (0.0, 1.0, 3.0)) -> np.ndarray:
    """The feature weights of the weighted Euclidean distance (Sec. 3.2), chosen on the
    training prototypes alone: every combination of ``levels`` per feature (3^7 = 2187 by
    default for the seed's seven features, 3^9 = 19683 with the solidity and phi3, 3^10 =
    59049 with the head width ratio; all-zero excluded) scored by leave-one-out 5-NN
    accuracy; the best, ties going to the combination nearest to equal weights (then the
    first in grid order)."""
    nf = len(store.feature_names)
    grid = np.array(np.meshgrid(*[levels] * nf, indexing="ij")).reshape(nf, -1).T
    grid = grid[grid.sum(axis=1) > 0]
    x = store.normalise(store.features)
    sq = (x[:, None, :] - x[None, :, :]) ** 2
    acc = _loo_accuracies(sq, store.names, grid, K_NEIGHBOURS)
    far = np.linalg.norm(grid - 1.0, axis=1)
    best = min(range(len(grid)), key=lambda i: (-acc[i], far[i], i))
    return grid[best].astype(float)


def _finite(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def train(
    samples: Sequence[tuple[str, np.ndarray]],
    weights: Sequence[float] | None = None,
    features: Sequence[str] = FEATURES,
) -> PrototypeStore:
    """A :class:`PrototypeStore` from (name, features) training samples (the seed's 50:
    5 poses of 10 objects); the range is the samples'; ``features`` names their columns."""
    names = [s[0] for s in samples]
    nf = len(features)
    feats = np.array([np.asarray(s[1], dtype=float) for s in samples]).reshape(-1, nf)
    w = None if weights is None else np.asarray(weights, dtype=float)
    return PrototypeStore(feats, names, w, feature_names=tuple(features))
