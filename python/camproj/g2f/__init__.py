"""Gross-to-fine eye-in-hand stereo servoing (seed 003,
``/work/shared/seeds/003_9d655ceb0f734285.txt``): the domain functions.

* :mod:`camproj.g2f.stereo`: epipolar SIFT matching, the Eq. 2-3 least-squares depth and
  the outlier filters of §III-A.1;
* :mod:`camproj.g2f.normals`: the prototype-normal voting of §III-A.1;
* :mod:`camproj.g2f.gross`: the gross setpoint (Eqs. 4-5) and its proportional approach;
* :mod:`camproj.g2f.recognition`: the vocabulary-tree template database of §III-B, its
  top-5 RANSAC check and the PCA re-orientation after a miss;
* :mod:`camproj.g2f.fine`: ferns matching, the homography and its decomposition chosen by
  the stereo third view, Phase I (Eq. 7) and Phase II (Eqs. 6, 8-12) of §III-B.1.

Pure functions over arrays; nothing here imports ``camproj.sim`` or pybullet
(docs/g2f.md).
"""
