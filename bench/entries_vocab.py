"""Bench entries of the vocab family (cpp/include/camproj/vocab.hpp): one query (300 SIFT
descriptors, top 5) against 300 synthetic-texture templates, tree k = 10, L = 4. Goal
(issue #16): recognition <= 50 ms per query including the RANSAC check (measured by
scripts/g2f_measure.py); this entry times the retrieval alone.

Peer: the flat bag of words a user would write with OpenCV (cv2.BOWKMeansTrainer and
cv2.BOWImgDescriptorExtractor are absent from opencv-python 5, so their parts), the
g2f-recognition study's baseline (camproj.g2f.retrieval.FlatBoW): nearest of 1000 k-means
words by cv2.BFMatcher, an L1-normalised histogram, a linear L1 scan.
"""

from __future__ import annotations

import numpy as np
from harness import Case, cv2, entry

from camproj import _core


def _data(n_templates: int = 300):
    from camproj.g2f import synthetic as sy
    from camproj.g2f.stereo import sift_features

    descs = [sift_features(sy.textured_template(20_000 + s))[1] for s in range(n_templates)]
    G = sy.random_homography(np.random.default_rng(0), (160, 120))
    q = sift_features(sy.warp_homography(sy.textured_template(20_000), G))[1]
    return descs, q[:300]


@entry("vocab_query_300docs")
def _vocab_query() -> Case:
    """VocabDatabase.query vs the numpy twin vs a flat-BoW linear scan."""
    from camproj.reference import vocab as ref

    descs, q = _data()
    allD = np.concatenate(descs)
    sub = allD[np.random.default_rng(0).choice(len(allD), 20_000, replace=False)]
    tree = _core.VocabTree.build(sub, branching=10, levels=4, iterations=5)
    db = _core.VocabDatabase(tree)
    twin = ref.VocabDatabase(
        ref.VocabTree(
            tree.dim,
            tree.branching,
            tree.levels,
            tree.centres,
            tree.first,
            tree.count,
            tree.depth,
        )
    )
    for d in descs:
        db.add(d)
        twin.add(d)
    db.finalize()
    twin.finalize()
    docs, _ = db.query(q, 5)
    peer = None
    if cv2 is not None:
        _, _, words = cv2.kmeans(
            sub, 1000, None, (cv2.TERM_CRITERIA_MAX_ITER, 5, 0), 1, cv2.KMEANS_PP_CENTERS
        )
        from camproj.g2f.retrieval import FlatBoW

        bow = FlatBoW(words.astype(np.float32), np.zeros((0, 1000), np.float32))
        bow.histograms = np.array([bow.histogram(d) for d in descs])
        peer = lambda: bow.query(q, 1)  # noqa: E731
    return Case(
        cpp=lambda: db.query(q, 5),
        reference=lambda: twin.query(q, 5),
        peer=peer,
        note=f"{tree.n_nodes} nodes, top-1 doc {docs[0]} (truth 0); peer: flat BoW 1000 words",
    )
