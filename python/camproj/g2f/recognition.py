"""Template recognition after gross motion (seed 003 §III-B): a vocabulary tree (SRVT,
Nistér and Stewénius 2006, in the C++ core: camproj._core.VocabTree / VocabDatabase) over
the SIFT descriptors of the template images, a RANSAC geometric check of the top five
retrieved templates against false positives, and a PCA analysis of the object's stereo
point cloud that suggests a new hand orientation after a miss (false negatives).
"""

from __future__ import annotations

import ctypes
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from camproj.g2f.gross import look_along


@dataclass
class Template:
    """One template image's SIFT features and the object it shows (-1: a distractor)."""

    label: int
    uv: np.ndarray
    descriptors: np.ndarray
    image: np.ndarray | None = None
    _sq: np.ndarray | None = field(default=None, repr=False, compare=False)

    def sq_norms(self) -> np.ndarray:
        """The descriptors' squared norms (float32 row sums), computed on first use."""
        if self._sq is None:
            D = self.descriptors
            self._sq = (D * D).sum(axis=1)
        return self._sq


@dataclass
class TemplateDatabase:
    """Templates over a vocabulary tree.

    Build with :meth:`build`; :meth:`recognise` runs retrieval + verification.
    """

    templates: list
    db: object  # camproj._core.VocabDatabase
    stats: dict = field(default_factory=dict)

    @staticmethod
    def build(
        templates: list,
        *,
        branching: int = 10,
        levels: int = 5,
        iterations: int = 8,
        train_descriptors: int = 60000,
        seed: int = 0,
    ) -> TemplateDatabase:
        """Vocabulary from a random subset of at most ``train_descriptors`` of the
        templates' descriptors (the seed trained its tree on 40 000 video frames; any
        large descriptor set serves), then one document per template."""
        from camproj import _core

        allD = np.concatenate([t.descriptors for t in templates])
        rng = np.random.default_rng(seed)
        if len(allD) > train_descriptors:
            allD = allD[np.sort(rng.choice(len(allD), train_descriptors, replace=False))]
        tree = _core.VocabTree.build(
            np.ascontiguousarray(allD, np.float32),
            branching=branching,
            levels=levels,
            iterations=iterations,
            seed=seed,
        )
        db = _core.VocabDatabase(tree)
        for t in templates:
            db.add(np.ascontiguousarray(t.descriptors, np.float32))
        db.finalize()
        return TemplateDatabase(templates, db, {"tree_nodes": tree.n_nodes})

    def retrieve(self, descriptors: np.ndarray, top_k: int = 5) -> tuple[np.ndarray, np.ndarray]:
        """Top-k templates by the tree's L1 score."""
        return self.db.query(np.ascontiguousarray(descriptors, np.float32), top_k)

    def recognise(
        self,
        uv: np.ndarray,
        descriptors: np.ndarray,
        *,
        top_k: int = 5,
        min_inliers: int = 15,
        ratio: float = 0.8,
        ransac_px: float = 4.0,
        sure_inliers: int = 40,
        prune: bool = True,
        blas_threads: int | None = 1,
    ) -> dict:
        """Retrieval then the geometric check (seed 003 §III-B: "RANSAC is utilized to
        eliminate false positive matches from the top five retrieved results").

        Each of the top_k templates is matched to the query (SIFT, Lowe's ratio test) and a
        homography fitted by cv2.findHomography RANSAC; the template with most inliers wins
        if it has at least ``min_inliers`` and it shows an object (label >= 0); otherwise
        "not recognised" (label -1). The candidates are verified in the tree's order and
        the check stops at one with ``sure_inliers`` or more (40 inliers of a homography
        do not happen by chance), which saves most of the verification for a recognised
        object.

        ``prune`` (default) skips the RANSAC of a candidate that cannot change the
        decision: its ratio-test matches bound its inliers from above, so a candidate with
        fewer than ``min_inliers`` matches, or no more matches than the best inlier count
        so far, can neither win nor stop the loop; its entry in ``candidate_inliers`` is
        then that bound, negated (-matches). The decision (label, template, inliers, G) is
        the same as with ``prune=False``, which fits every candidate with enough matches
        (round 5's rule; kept for the comparison in scripts/g2f_recog_profile.py). The
        query's squared descriptor norms are computed once for all candidates, the
        templates' once per database.

        ``blas_threads`` (default 1): numpy's BLAS runs the ratio test's matrix products
        (a few hundred by 128 by a few hundred) on that many threads for this call (None:
        its own setting, two threads on this box). Measured by scripts/g2f_recog_profile.py:
        on a loaded two-core box the second thread costs far more than it saves. The
        products agree with the two-thread ones to float32 rounding, not bit for bit, so a
        ratio test within rounding of its bound could decide otherwise; no decision of the
        study's queries did (docs/g2f.md).

        Returns dict: label, template (index or -1), inliers, candidates,
        candidate_inliers, distances, G.
        """
        with blas_thread_limit(blas_threads):
            return self._recognise(
                uv, descriptors, top_k, min_inliers, ratio, ransac_px, sure_inliers, prune
            )

    def _recognise(
        self,
        uv: np.ndarray,
        descriptors: np.ndarray,
        top_k: int,
        min_inliers: int,
        ratio: float,
        ransac_px: float,
        sure_inliers: int,
        prune: bool,
    ) -> dict:
        import cv2

        docs, dist = self.retrieve(descriptors, top_k)
        Q = np.asarray(descriptors, np.float32)
        q2 = (Q * Q).sum(axis=1) if prune else None
        best = (-1, 0, None)
        counts = []
        for d in docs:
            t = self.templates[int(d)]
            if prune:
                q_idx, t_idx = ratio_matches(Q, t.descriptors, ratio, q2, t.sq_norms())
            else:
                q_idx, t_idx = ratio_matches(Q, t.descriptors, ratio)
            n_in, G = 0, None
            bound = len(q_idx)
            if bound < max(4, min_inliers):  # fewer matches cannot reach min_inliers
                counts.append(-bound if prune else 0)
                continue
            if prune and bound <= best[1]:  # cannot beat the best nor reach sure_inliers
                counts.append(-bound)
                continue
            G, mask = cv2.findHomography(
                t.uv[t_idx],
                np.asarray(uv)[q_idx],
                cv2.RANSAC,
                ransac_px,
                maxIters=500,
                confidence=0.995,
            )
            n_in = 0 if mask is None else int(mask.sum())
            counts.append(n_in)
            if n_in > best[1]:
                best = (int(d), n_in, G)
            if n_in >= sure_inliers:
                break
        idx, n_in, G = best
        ok = idx >= 0 and n_in >= min_inliers and self.templates[idx].label >= 0
        return {
            "label": self.templates[idx].label if ok else -1,
            "template": idx if ok else -1,
            "inliers": n_in,
            "candidates": docs,
            "candidate_inliers": np.array(counts),
            "distances": dist,
            "G": G if ok else None,
        }


def _openblas() -> tuple | None:
    """numpy's OpenBLAS thread-count functions (get, set), found among the process's loaded
    libraries; None where numpy uses another BLAS."""
    global _OPENBLAS
    if _OPENBLAS is None:
        _OPENBLAS = ()
        try:
            with open("/proc/self/maps") as f:
                paths = sorted({ln.split()[-1] for ln in f if "openblas" in ln.lower()})
        except OSError:
            paths = []
        for path in paths:
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for get, set_ in (
                ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                ("openblas_get_num_threads", "openblas_set_num_threads"),
            ):
                if hasattr(lib, get) and hasattr(lib, set_):
                    getattr(lib, set_).argtypes = [ctypes.c_int]
                    _OPENBLAS = (getattr(lib, get), getattr(lib, set_))
                    break
            if _OPENBLAS:
                break
    return _OPENBLAS or None


_OPENBLAS: tuple | None = None


@contextmanager
def blas_thread_limit(n: int | None) -> Iterator[None]:
    """numpy's OpenBLAS on at most ``n`` threads inside the block (None: unchanged; no
    effect where numpy uses another BLAS)."""
    fns = _openblas() if n is not None else None
    if fns is None:
        yield
        return
    before = int(fns[0]())
    fns[1](min(before, int(n)))
    try:
        yield
    finally:
        fns[1](before)


def ratio_matches(
    query: np.ndarray,
    train: np.ndarray,
    ratio: float = 0.8,
    query_sq: np.ndarray | None = None,
    train_sq: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Lowe's ratio-test matches between two SIFT descriptor sets, by one float32 matrix
    product (|q|^2 + |t|^2 - 2 q.t) and the two smallest squared distances per query
    (what cv2.BFMatcher.knnMatch(k=2) + the ratio test give, about 20x faster here).
    ``query_sq`` / ``train_sq``: the rows' squared norms, when the caller has them (the
    same float32 sums as computed here). Returns (query indices, train indices)."""
    if len(query) < 1 or len(train) < 2:
        return np.zeros(0, int), np.zeros(0, int)
    if query_sq is None:
        query_sq = (query * query).sum(axis=1)
    if train_sq is None:
        train_sq = (train * train).sum(axis=1)
    d2 = query_sq[:, None] + train_sq[None, :] - 2.0 * (query @ train.T)
    two = np.argpartition(d2, 1, axis=1)[:, :2]
    a = np.take_along_axis(d2, two, axis=1)
    first = np.argmin(a, axis=1)
    best = two[np.arange(len(two)), first]
    d_best = np.sqrt(np.maximum(a.min(axis=1), 0))
    d_second = np.sqrt(np.maximum(a.max(axis=1), 0))
    ok = d_best < ratio * d_second
    return np.nonzero(ok)[0], best[ok]


def pca_reorientation(
    points_c_m: np.ndarray, R_w_c: np.ndarray, p_w_c_m: np.ndarray, standoff_m: float = 0.25
) -> dict:
    """The PCA re-orientation after a recognition miss (seed 003 §III-B: "a PCA based
    analysis on a 3D point cloud roughly representing the object ... to intelligently
    translate and orient the robot").

    The seed gives no formula; the rule here: the principal axes e1 >= e2 >= e3 of the
    object's stereo cloud (camera frame). e3, the least-variance axis, is the normal of
    the object's dominant face; e1 its long axis. The suggested camera looks along -e3
    (e3 oriented toward the camera), from ``standoff_m`` in front of the centroid, with its
    image x axis along e1 (the object's long side fills the wider image axis, and the
    template, taken square-on, is seen square-on). Returns dict p_w_m, R_w_c (the new
    camera pose in F_w), axes (3x3, columns e1 e2 e3 in F_c), variances_m2.
    """
    P = np.asarray(points_c_m, float)
    if len(P) < 3:
        raise ValueError("points_c_m: at least 3 points are needed")
    mu = P.mean(axis=0)
    w, V = np.linalg.eigh(np.cov((P - mu).T))
    order = np.argsort(w)[::-1]
    w, V = w[order], V[:, order]
    e3 = V[:, 2] if V[:, 2] @ (-mu) > 0 else -V[:, 2]  # toward the camera
    e1 = V[:, 0]
    R_c_new = look_along(-e3, e1 if e1[0] >= 0 else -e1)
    R_w_c = np.asarray(R_w_c, float)
    return {
        "p_w_m": R_w_c @ (mu + e3 * standoff_m) + np.asarray(p_w_c_m, float),
        "R_w_c": R_w_c @ R_c_new,
        "axes": V,
        "variances_m2": w,
    }
