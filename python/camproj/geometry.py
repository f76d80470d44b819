"""Plane geometry with no dependence on the rest of the package: convex polygons (table
footprints, pattern hulls) and how they overlap. Used by the scene checker, the
patterns' conflict resolution and the evaluators alike.
"""

from __future__ import annotations

import numpy as np


def _edge_normals(poly: np.ndarray) -> np.ndarray:
    e = np.roll(poly, -1, axis=0) - poly
    n = np.column_stack([e[:, 1], -e[:, 0]])
    length = np.linalg.norm(n, axis=1)
    return n[length > 1e-12] / length[length > 1e-12, None]


def convex_polygons_penetration(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest projection overlap over the edge normals of two convex polygons, metres:
    the penetration depth when positive; when <= 0 they are separated."""
    axes = np.vstack([_edge_normals(a), _edge_normals(b)])
    pa, pb = a @ axes.T, b @ axes.T
    overlap = np.minimum(pa.max(axis=0), pb.max(axis=0)) - np.maximum(
        pa.min(axis=0), pb.min(axis=0)
    )
    return float(overlap.min())


def convex_polygons_overlap(a: np.ndarray, b: np.ndarray, tol_m: float = 0.001) -> bool:
    """Whether two convex polygons (N, 2) overlap by more than ``tol_m`` metres (SAT;
    the depth is the smallest translation that separates them)."""
    return convex_polygons_penetration(np.asarray(a, float), np.asarray(b, float)) > tol_m


def _point_segments_distance(p: np.ndarray, poly: np.ndarray) -> float:
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.einsum("mkd,kd->mk", p[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("kd,kd->k", ab, ab), 1e-24
    )
    t = np.clip(t, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return float(np.linalg.norm(p[:, None, :] - closest, axis=2).min())


def convex_polygons_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Gap between two convex polygons (N, 2), metres: their distance when apart, minus
    the penetration depth (SAT) when they overlap."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    depth = convex_polygons_penetration(a, b)
    if depth > 0:
        return -depth
    return min(_point_segments_distance(a, b), _point_segments_distance(b, a))
