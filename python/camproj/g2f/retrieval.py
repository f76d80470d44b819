"""Template retrieval pieces shared by the g2f-recognition study: the stereo-segmented
query of seed 003 §III-B and the flat bag-of-words baseline the vocabulary tree is
compared with.

The seed (§III-B) retrieves templates with a vocabulary tree (Nistér and Stewénius,
CVPR 2006; :class:`camproj.g2f.recognition.TemplateDatabase`) after "the use of stereo to
further segment the scene and localize the object". The baseline is the flat bag of
words of Sivic and Zisserman (ICCV 2003) as OpenCV's ``BOWKMeansTrainer`` /
``BOWImgDescriptorExtractor`` build it (absent from this opencv-python, so made of the
same parts: ``cv2.kmeans`` with k-means++ seeding, nearest word by ``cv2.BFMatcher``,
an L1-normalised histogram), scored by a linear L1 scan over every template.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


def segment_query(
    uv_all: np.ndarray,
    des_all: np.ndarray,
    uv_kept: np.ndarray,
    margin_px: float = 20.0,
    min_points: int = 5,
) -> tuple[np.ndarray, np.ndarray]:
    """The stereo segment of the query (seed 003 §III-B: stereo segments "a pixel cloud in
    the live scene which is then run through a vocabulary tree"): the left image's SIFT
    features inside the bounding box of the stereo points kept around the point of
    interest (:func:`camproj.g2f.stereo.object_cloud`), grown by ``margin_px``; all of
    them when fewer than ``min_points`` stereo points were kept (what
    :func:`camproj.g2f.pick.run_pick` does).

    Parameters
    ----------
    uv_all, des_all : (n, 2) px and (n, 128) float32, the left image's SIFT features.
    uv_kept : (m, 2) px, the kept stereo points' left pixels.

    Returns
    -------
    (uv, descriptors) of the segment.
    """
    if len(uv_kept) < min_points:
        return uv_all, des_all
    lo, hi = uv_kept.min(axis=0) - margin_px, uv_kept.max(axis=0) + margin_px
    inside = np.all((uv_all >= lo) & (uv_all <= hi), axis=1)
    return uv_all[inside], des_all[inside]


@dataclass
class FlatBoW:
    """A flat visual vocabulary and one L1-normalised word histogram per template.

    ``query`` has the signature of ``camproj._core.VocabDatabase.query``, so a
    :class:`camproj.g2f.recognition.TemplateDatabase` over a FlatBoW runs the same top-5
    RANSAC verification on the baseline's candidates.
    """

    words: np.ndarray  # (k, 128) float32
    histograms: np.ndarray  # (n_templates, k) float32

    @staticmethod
    def build(
        descriptors: list[np.ndarray], n_words: int = 1000, train: int = 30000, seed: int = 0
    ) -> FlatBoW:
        """k-means (``cv2.kmeans``, k-means++ seeding, 10 iterations, 1 attempt) over at
        most ``train`` of the templates' descriptors, then the templates' histograms.

        Parameters
        ----------
        descriptors : one (n_i, 128) float32 array per template.
        n_words : vocabulary size (1000, as scripts/g2f_measure.py's baseline).
        """
        import cv2

        allD = np.concatenate(descriptors).astype(np.float32)
        rng = np.random.default_rng([seed, 18])
        sub = allD[rng.choice(len(allD), min(len(allD), train), replace=False)]
        cv2.setRNGSeed(seed)
        crit = (cv2.TERM_CRITERIA_MAX_ITER + cv2.TERM_CRITERIA_EPS, 10, 1e-3)
        _, _, words = cv2.kmeans(sub, n_words, None, crit, 1, cv2.KMEANS_PP_CENTERS)
        bow = FlatBoW(words.astype(np.float32), np.zeros((0, n_words), np.float32))
        bow.histograms = np.array([bow.histogram(d) for d in descriptors], np.float32)
        return bow

    def histogram(self, descriptors: np.ndarray) -> np.ndarray:
        """The L1-normalised histogram of nearest words (zeros for no descriptor)."""
        import cv2

        h = np.zeros(len(self.words), np.float32)
        if len(descriptors):
            m = cv2.BFMatcher(cv2.NORM_L2).match(np.asarray(descriptors, np.float32), self.words)
            h = np.bincount([x.trainIdx for x in m], minlength=len(self.words)).astype(np.float32)
            h /= h.sum()
        return h

    def query(self, descriptors: np.ndarray, top_k: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``top_k`` templates of least L1 distance to the query's histogram:
        (indices, distances)."""
        d = np.abs(self.histograms - self.histogram(descriptors)[None, :]).sum(axis=1)
        order = np.argsort(d, kind="stable")[:top_k]
        return order, d[order]

    def save(self, path: Path) -> None:
        np.savez_compressed(path, words=self.words, histograms=self.histograms)

    @staticmethod
    def load(path: Path) -> FlatBoW:
        z = np.load(path)
        return FlatBoW(z["words"], z["histograms"])
