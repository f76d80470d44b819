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

References
----------
Seed 002, Sec. 3.2, Eqs. 2-5; Hu, "Visual pattern recognition by moment invariants",
IRE Trans. Inf. Theory 8(2), 1962.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from camproj import _core
from camproj.errors import InputError

FEATURES = ("perimeter_px", "area_px", "A", "B", "mean_r", "mean_g", "mean_b")
_MOMENT_COL = {"perimeter_px": 12, "area_px": 13, "A": 9, "B": 10, "mean_r": 14, "mean_g": 15}
_MOMENT_COL["mean_b"] = 16
K_NEIGHBOURS = 5
STORE_VERSION = 1


def region_features(labels: np.ndarray, n: int, rgb: np.ndarray) -> np.ndarray:
    """(n, 7) features of labels 1..n (:data:`FEATURES` order) from their moments."""
    m = _core.coersu_region_moments(labels, n, rgb)
    return m[:, [_MOMENT_COL[f] for f in FEATURES]]


@dataclass
class PrototypeStore:
    """The training prototypes: features (N, 7), their class names, the feature weights
    and the training range (min, max per feature) used to normalise."""

    features: np.ndarray
    names: list
    weights: np.ndarray = field(default_factory=lambda: np.ones(len(FEATURES)))
    range_min: np.ndarray | None = None
    range_max: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.features = np.asarray(self.features, dtype=float).reshape(-1, len(FEATURES))
        self.names = [str(s) for s in self.names]
        self.weights = np.asarray(self.weights, dtype=float)
        if len(self.names) != self.features.shape[0]:
            raise ValueError("names: one per prototype row")
        if self.weights.shape != (len(FEATURES),) or np.any(self.weights < 0):
            raise ValueError(f"weights: expected {len(FEATURES)} numbers >= 0")
        if self.range_min is None:
            self.range_min = self.features.min(axis=0) if len(self.names) else np.zeros(7)
        if self.range_max is None:
            self.range_max = self.features.max(axis=0) if len(self.names) else np.ones(7)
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
            "features": list(FEATURES),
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
        if d.get("features") != list(FEATURES):
            raise InputError("features", f"expected {list(FEATURES)}", source)

        def vec(key: str) -> np.ndarray:
            v = d.get(key)
            ok = isinstance(v, list) and len(v) == len(FEATURES)
            if not ok or not all(_finite(x) for x in v):
                raise InputError(key, f"expected {len(FEATURES)} finite numbers", source)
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
            if not isinstance(f, list) or len(f) != len(FEATURES) or not all(map(_finite, f)):
                raise InputError(
                    f"prototypes[{i}].features", f"expected {len(FEATURES)} numbers", source
                )
            names.append(p["name"])
            feats.append(f)
        return PrototypeStore(np.array(feats).reshape(-1, len(FEATURES)), names, weights, lo, hi)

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
    default, all-zero excluded) scored by leave-one-out 5-NN accuracy; the best, ties
    going to the combination nearest to equal weights (then the first in grid order)."""
    grid = np.array(np.meshgrid(*[levels] * len(FEATURES), indexing="ij")).reshape(7, -1).T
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
    samples: Sequence[tuple[str, np.ndarray]], weights: Sequence[float] | None = None
) -> PrototypeStore:
    """A :class:`PrototypeStore` from (name, features) training samples (the seed's 50:
    5 poses of 10 objects); the range is the samples'."""
    names = [s[0] for s in samples]
    feats = np.array([np.asarray(s[1], dtype=float) for s in samples]).reshape(-1, len(FEATURES))
    w = np.ones(len(FEATURES)) if weights is None else np.asarray(weights, dtype=float)
    return PrototypeStore(feats, names, w)
