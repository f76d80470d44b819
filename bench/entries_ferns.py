"""Bench entries of the ferns family (cpp/include/camproj/ferns.hpp): classifying the FAST
keypoints (up to 400) of a 320 x 240 view of a synthetic textured template against 120
template keypoints, 30 ferns of depth 10. Goal (issue #16): ferns + homography + control
<= 30 ms per frame (measured whole by scripts/g2f_measure.py).

Peer: what a user would pick without ferns: ORB (cv2.ORB_create, 400 features) on the
live image and cv2.BFMatcher Hamming against the template's precomputed ORB descriptors.
"""

from __future__ import annotations

import numpy as np
from harness import Case, cv2, entry

from camproj import _core


@entry("ferns_classify_320x240")
def _ferns_classify() -> Case:
    """ferns_classify vs the numpy twin vs ORB + BFMatcher."""
    from camproj.g2f import fine
    from camproj.g2f import synthetic as sy
    from camproj.reference import ferns as ref

    T = sy.textured_template(3)
    kp = fine.fast_keypoints(T, 120, 18)
    pairs, warps = fine.ferns_draws(30, 10, 15, 300, (159.5, 119.5), 0)
    model = _core.ferns_train(T, kp, pairs, warps, background=int(np.median(T)))
    twin = ref.FernsModel(
        pairs, 10, 15, 2, 1.0, kp, model.counts, model.class_samples, model.log_prob
    )
    G = sy.random_homography(np.random.default_rng(0), (160, 120))
    img = sy.warp_homography(T, G)
    q = fine.fast_keypoints(img, 400, 18, 15)
    peer = None
    if cv2 is not None:
        orb = cv2.ORB_create(400)
        _, dt = orb.detectAndCompute(T, None)
        bf = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)

        def peer() -> object:
            _, dq = orb.detectAndCompute(img, None)
            return bf.match(dq, dt)

    r = _core.ferns_classify(model, img, q)
    return Case(
        cpp=lambda: _core.ferns_classify(model, img, q),
        reference=lambda: ref.ferns_classify(twin, img, q),
        peer=peer,
        note=f"{len(q)} query keypoints, {int((r['margin'] >= 2).sum())} confident; "
        "peer ORB detect+describe + BFMatcher Hamming (includes detection)",
    )
