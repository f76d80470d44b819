"""Numpy twin of ``camproj._core.VocabTree`` / ``VocabDatabase`` (cpp/include/camproj/vocab.hpp).

The vocabulary tree of Nistér and Stewénius (CVPR 2006), used by seed 003 §III-B to
retrieve a template image from a large database ("SRVT"): hierarchical k-means (k-means++
seeding, a fixed number of Lloyd steps per node, splitmix64 draws seeded per node), TF-IDF
weights w_i = ln(N / N_i) on every node below the root, L1-normalised vectors and the L1
distance accumulated over inverted files,
``|q - d|_1 = 2 + sum_{i: q_i != 0, d_i != 0} (|q_i - d_i| - |q_i| - |d_i|)``.

The squared distances are accumulated coordinate by coordinate in double arithmetic, the
k-means++ running sums and the cluster sums in point order, exactly as the C++ does, so
the tree (centres and node table) equals the C++ one bit for bit; retrieval distances
agree to rounding (the inverted-file sums run in another order).

References
----------
D. Nistér and H. Stewénius, "Scalable recognition with a vocabulary tree", CVPR 2006.
D. Arthur and S. Vassilvitskii, "k-means++: the advantages of careful seeding", SODA 2007.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from camproj.reference._checks import require as _require
from camproj.reference.plane import splitmix64

_MASK64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
MAX_ITERATIONS = 1000  # Lloyd steps per node, as the kernel


def _dist2(X: np.ndarray, C: np.ndarray) -> np.ndarray:
    """sum_j (x_j - c_j)^2 in coordinate order, double: (n, k)."""
    acc = np.zeros((X.shape[0], C.shape[0]))
    for j in range(X.shape[1]):
        t = X[:, j, None] - C[None, :, j]
        acc += t * t
    return acc


@dataclass
class VocabTree:
    """The tree: ``centres`` (n_nodes x dim, float64, root row zero), ``first`` (first
    child or -1), ``count`` (children), ``depth`` (root 0)."""

    dim: int
    branching: int
    levels: int
    centres: np.ndarray
    first: np.ndarray
    count: np.ndarray
    depth: np.ndarray

    @property
    def n_nodes(self) -> int:
        return len(self.first)

    @staticmethod
    def build(
        descriptors: np.ndarray,
        *,
        branching: int = 10,
        levels: int = 5,
        iterations: int = 10,
        seed: int = 0,
    ) -> VocabTree:
        """Hierarchical k-means over N x D float32 descriptors.

        Parameters
        ----------
        descriptors : (N, D) float32
        branching, levels : k and L of the tree (at most k^L leaves).
        iterations : Lloyd steps per node after the k-means++ seeding.
        seed : the draws of node i come from splitmix64 seeded with
            seed + (i + 1) * 0x9E3779B97F4A7C15.

        Returns
        -------
        VocabTree
        """
        X = _require(descriptors, "descriptors", np.float32, 2)
        if branching < 2:
            raise ValueError("branching: must be >= 2")
        if levels < 1:
            raise ValueError("levels: must be >= 1")
        if sum(branching**level for level in range(min(levels, 31) + 1)) >= 2**31:
            raise ValueError("branching, levels: the full tree must have fewer than 2^31 nodes")
        if not 0 <= iterations <= MAX_ITERATIONS:
            raise ValueError(f"iterations: must be in [0, {MAX_ITERATIONS}]")
        if X.shape[0] < 1 or X.shape[1] < 1 or not np.all(np.isfinite(X)):
            raise ValueError("descriptors: must be finite, at least one row and one column")
        Xd = X.astype(np.float64)
        dim = X.shape[1]
        centres = [np.zeros(dim)]
        first, count, depth = [-1], [0], [0]

        def split(node: int, idx: np.ndarray) -> None:
            n = len(idx)
            k = branching
            if depth[node] >= levels or n <= k:
                return
            state = (seed + (node + 1) * _GOLDEN) & _MASK64
            P = Xd[idx]
            C = np.zeros((k, dim))
            state, r = splitmix64(state)
            C[0] = P[r % n]
            D2 = _dist2(P, C[:1])[:, 0]
            for c in range(1, k):
                cum = np.cumsum(D2)
                total = cum[-1]
                if not total > 0.0:
                    state, r = splitmix64(state)
                    pick = r % n
                else:
                    state, r = splitmix64(state)
                    u = float(r >> 11) * 2.0**-53
                    above = np.nonzero(cum > u * total)[0]
                    pick = int(above[0]) if len(above) else n - 1
                C[c] = P[pick]
                D2 = np.minimum(D2, _dist2(P, C[c : c + 1])[:, 0])
            for _ in range(iterations):
                label = np.argmin(_dist2(P, C), axis=1)
                sums = np.zeros((k, dim))
                np.add.at(sums, label, P)
                cnt = np.bincount(label, minlength=k)
                nz = cnt > 0
                C[nz] = sums[nz] / cnt[nz, None]
            label = np.argmin(_dist2(P, C), axis=1)
            f = len(first)
            first[node] = f
            count[node] = k
            for c in range(k):
                first.append(-1)
                count.append(0)
                depth.append(depth[node] + 1)
                centres.append(C[c].copy())
            for c in range(k):
                split(f + c, idx[label == c])

        split(0, np.arange(X.shape[0]))
        return VocabTree(
            dim,
            branching,
            levels,
            np.array(centres),
            np.array(first, np.int32),
            np.array(count, np.int32),
            np.array(depth, np.int32),
        )

    def quantize(self, descriptors: np.ndarray) -> np.ndarray:
        """Path below the root of each descriptor: (n, levels) int32, -1 padded."""
        X = _require(descriptors, "descriptors", np.float32, (-1, self.dim)).astype(np.float64)
        path = np.full((X.shape[0], self.levels), -1, np.int32)
        node = np.zeros(X.shape[0], np.int64)
        for level in range(self.levels):
            active = self.count[node] > 0
            if not active.any():
                break
            for v in np.unique(node[active]):
                rows = np.nonzero(node == v)[0]
                f, k = int(self.first[v]), int(self.count[v])
                best = np.argmin(_dist2(X[rows], self.centres[f : f + k]), axis=1)
                node[rows] = f + best
                path[rows, level] = f + best
        return path


@dataclass
class VocabDatabase:
    """TF-IDF documents over a :class:`VocabTree` (Nistér and Stewénius, Sec. 4)."""

    tree: VocabTree
    terms: list = field(default_factory=list)  # per doc: dense counts over the nodes
    weights: np.ndarray | None = None
    docs: np.ndarray | None = None  # n_docs x n_nodes, L1-normalised
    finalized: bool = False

    def _counts(self, descriptors: np.ndarray) -> np.ndarray:
        path = self.tree.quantize(descriptors)
        return np.bincount(path[path >= 0], minlength=self.tree.n_nodes).astype(np.float64)

    @property
    def n_docs(self) -> int:
        return len(self.terms)

    def add(self, descriptors: np.ndarray) -> int:
        """Add one document (a template image's descriptors); returns its id."""
        self.terms.append(self._counts(descriptors))
        self.finalized = False
        return len(self.terms) - 1

    def _normalise(self, m: np.ndarray) -> np.ndarray:
        v = m * self.weights
        s = v.sum()
        return v / s if s > 0 else v

    def finalize(self) -> None:
        """w_i = ln(N / N_i) (0 where no document passes node i), document vectors."""
        M = np.array(self.terms)
        df = (M > 0).sum(axis=0)
        with np.errstate(divide="ignore"):
            self.weights = np.where(df > 0, np.log(len(self.terms) / np.maximum(df, 1)), 0.0)
        self.docs = np.array([self._normalise(m) for m in M])
        self.finalized = True

    def vector(self, descriptors: np.ndarray) -> np.ndarray:
        """Dense L1-normalised TF-IDF vector of a descriptor set."""
        if not self.finalized:
            raise ValueError("database: call finalize() after add()")
        return self._normalise(self._counts(descriptors))

    def query(self, descriptors: np.ndarray, top_k: int = 5) -> tuple[np.ndarray, np.ndarray]:
        """(docs, distances): the top_k documents by increasing L1 distance (ties: lower id),
        by the inverted-file identity over the nodes both vectors use."""
        if top_k < 1:
            raise ValueError("top_k: must be >= 1")
        q = self.vector(descriptors)
        both = (q[None, :] != 0) & (self.docs != 0)
        d = self.docs
        terms = np.where(both, np.abs(q[None, :] - d) - np.abs(q)[None, :] - np.abs(d), 0.0)
        dist = 2.0 + terms.sum(axis=1)
        order = np.lexsort((np.arange(len(dist)), dist))[:top_k]
        return order.astype(np.int32), dist[order]
