"""Template recognition after gross motion (seed 003 §III-B): a vocabulary tree (SRVT,
Nistér and Stewénius 2006, in the C++ core: camproj._core.VocabTree / VocabDatabase) over
the SIFT descriptors of the template images, a RANSAC geometric check of the top five
retrieved templates against false positives, and a PCA analysis of the object's stereo
point cloud that suggests a new hand orientation after a miss (false negatives).
"""

from __future__ import annotations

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
    ) -> dict:
        """Retrieval then the geometric check (seed 003 §III-B: "RANSAC is utilized to
        eliminate false positive matches from the top five retrieved results").

        Each of the top_k templates is matched to the query (SIFT, Lowe's ratio test) and a
        homography fitted by cv2.findHomography RANSAC; the template with most inliers wins
        if it has at least ``min_inliers`` and it shows an object (label >= 0); otherwise
        "not recognised" (label -1). The candidates are verified in the tree's order and
        the check stops at one with ``sure_inliers`` or more (40 inliers of a homography
        do not happen by chance), which saves most of the verification for a recognised
        object; an unknown object costs all top_k checks.

        Returns dict: label, template (index or -1), inliers, candidates, G.
        """
        import cv2

        docs, dist = self.retrieve(descriptors, top_k)
        Q = np.asarray(descriptors, np.float32)
        best = (-1, 0, None)
        counts = []
        for d in docs:
            t = self.templates[int(d)]
            q_idx, t_idx = ratio_matches(Q, t.descriptors, ratio)
            n_in, G = 0, None
            if len(q_idx) >= max(4, min_inliers):  # fewer matches cannot reach min_inliers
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


def ratio_matches(
    query: np.ndarray, train: np.ndarray, ratio: float = 0.8
) -> tuple[np.ndarray, np.ndarray]:
    """Lowe's ratio-test matches between two SIFT descriptor sets, by one float32 matrix
    product (|q|^2 + |t|^2 - 2 q.t) and the two smallest squared distances per query
    (what cv2.BFMatcher.knnMatch(k=2) + the ratio test give, about 20x faster here).
    Returns (query indices, train indices)."""
    if len(query) < 1 or len(train) < 2:
        return np.zeros(0, int), np.zeros(0, int)
    d2 = (
        (query * query).sum(axis=1)[:, None]
        + (train * train).sum(axis=1)[None, :]
        - 2.0 * (query @ train.T)
    )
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
