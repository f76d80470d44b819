"""The reference point of an object seen in part behind a nearer one (issue #14).

Beyond the seed: its p_π is the centre of the object's footprint (Sec. 3.4), and where a
nearer object hides part of a far one only the seen part's footprint is measured, whose
centre lies off the object's (the largest class of misses with occlusion on the tuning
scenes, docs/perception.md, "Fourth pass"). Here the footprint of an object cut by a
nearer one is extended into what that one hides from the camera, near the object, at
the object's height: the table's points behind the occluder where the rest of the object
may lie. The facing w is not changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from camproj.perception.footprint import footprint_rectangle
from camproj.reference.separate import table_basis


@dataclass(frozen=True)
class OcclusionParams:
    # a neighbour region is an occluder where, along the shared border (within ring_px of
    # the object's region), its depth is at least nearer_m nearer than the object's median
    ring_px: int = 3
    nearer_m: float = 0.015
    min_border_px: int = 10
    # the object is cut by it only where the border is at its top (the border's median
    # height at least top_ratio of the object's 90th-percentile height; a nearer object
    # that hides a far one's base leaves its top's outline whole) and makes at least
    # edge_fraction of the object's outline (a neighbour beside a whole object touches a
    # small share of it)
    top_ratio: float = 0.75
    edge_fraction: float = 0.4
    # the hidden points kept: on the occluder's rays at the object's median height, at
    # least hidden_by_m behind the occluder's surface, outside its footprint by
    # clear_of_occluder_m, within reach_m of the object's seen footprint
    hidden_by_m: float = 0.01
    clear_of_occluder_m: float = 0.01
    reach_m: float = 0.04
    subsample: int = 3


def hidden_points(
    depth: np.ndarray,
    K: np.ndarray,
    plane: np.ndarray,
    occluder_px: tuple[np.ndarray, np.ndarray],
    height_m: float,
    hidden_by_m: float,
) -> np.ndarray:
    """(M, 3) camera-frame points at ``height_m`` above the plane that the occluder's pixels
    ``(vs, us)`` hide: each pixel's ray met at that height, kept where the occluder's
    surface (its depth) lies at least ``hidden_by_m`` in front of the point (Eq. 1's back
    projection X = z K⁻¹ (u, v, 1), the plane π = [N_π, d])."""
    vs, us = occluder_px
    n, d = plane[:3], float(plane[3])
    rays = np.column_stack([(us - K[0, 2]) / K[0, 0], (vs - K[1, 2]) / K[1, 1], np.ones(len(us))])
    side = np.sign(d)  # the camera (X = 0) is on this side of the plane, as objects are
    denom = rays @ n
    ok = np.abs(denom) > 1e-9
    t = np.where(ok, (side * height_m - d) / np.where(ok, denom, 1.0), 0.0)
    X = rays * t[:, None]
    keep = ok & (t > 0) & (X[:, 2] > depth[vs, us] + hidden_by_m)
    return X[keep]


def complete_occluded(
    objects: list,
    labels: np.ndarray,
    depth: np.ndarray,
    K: np.ndarray,
    plane: np.ndarray,
    p: OcclusionParams,
) -> None:
    """Move the p_π of each object cut by a nearer one to the centre of its footprint
    extended into what the nearer one hides (module docstring); in place.

    ``objects``: :class:`~camproj.perception.detect.DetectedObject` with their footprints,
    median heights and w; ``labels`` their regions (H, W); ``depth`` the frame's depth (m).
    The rectangle is taken along w, so its centre moves, its sides do not turn.
    """
    import cv2

    if len(objects) < 2:
        return
    n, d = plane[:3], float(plane[3])
    e1, e2 = table_basis(plane)
    H, W = labels.shape
    u = (np.arange(W) - K[0, 2]) / K[0, 0]
    v = (np.arange(H) - K[1, 2]) / K[1, 1]
    z = depth.astype(np.float64)
    height = np.abs(z * (u[None, :] * n[0] + v[:, None] * n[1] + n[2]) + d)
    by_label = {o.label: o for o in objects}
    ring_k = np.ones((2 * p.ring_px + 1, 2 * p.ring_px + 1), np.uint8)
    edge_k = np.ones((3, 3), np.uint8)

    def flat(X: np.ndarray) -> np.ndarray:
        return np.column_stack([X @ e1, X @ e2]).astype(np.float32)

    moves = []
    for o in objects:
        if len(o.footprint_w) < 3:
            continue
        m = (labels == o.label).astype(np.uint8)
        mine = m.astype(bool)
        ring = cv2.dilate(m, ring_k).astype(bool) & ~mine
        z_o = float(np.median(depth[mine]))
        top = float(np.percentile(height[mine], 90))
        outline = mine & ~cv2.erode(m, edge_k).astype(bool)
        seen = flat(o.footprint_w)
        hull_o = seen.reshape(-1, 1, 2)
        extra = []
        for q_label in np.unique(labels[ring]):
            q = by_label.get(int(q_label))
            if q is None or len(q.footprint_w) < 3:
                continue
            qm = labels == q.label
            border = ring & qm
            if border.sum() < p.min_border_px:
                continue
            if float(np.median(depth[border])) > z_o - p.nearer_m:
                continue  # not nearer: a neighbour, not an occluder
            band = cv2.dilate(qm.astype(np.uint8), ring_k).astype(bool) & mine
            if band.sum() < p.min_border_px or np.median(height[band]) < p.top_ratio * top:
                continue  # it hides the object's base, not its top
            if (outline & band).sum() < p.edge_fraction * max(int(outline.sum()), 1):
                continue  # beside a whole object
            vs, us = np.nonzero(qm)
            X = hidden_points(
                depth, K, plane, (vs[:: p.subsample], us[:: p.subsample]),
                o.median_height_m, p.hidden_by_m,
            )  # fmt: skip
            if not len(X):
                continue
            hull_q = flat(q.footprint_w).reshape(-1, 1, 2)
            pts = flat(X)
            keep = [
                cv2.pointPolygonTest(hull_q, (float(a), float(b)), True) < -p.clear_of_occluder_m
                and cv2.pointPolygonTest(hull_o, (float(a), float(b)), True) > -p.reach_m
                for a, b in pts
            ]
            extra.append(pts[np.asarray(keep, bool)])
        extra = [x for x in extra if len(x)]
        if not extra:
            continue
        w = o.w_w
        angle = float(np.degrees(np.arctan2(w @ e2, w @ e1)))
        (cu, cv_), _, _ = footprint_rectangle(np.vstack([seen, *extra]), angle)
        base = o.footprint_w[0] - (o.footprint_w[0] @ e1) * e1 - (o.footprint_w[0] @ e2) * e2
        moves.append((o, base + cu * e1 + cv_ * e2))
    for o, p_pi in moves:  # after all are measured: no object's move feeds another's
        o.p_pi_w = p_pi
