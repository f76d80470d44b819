"""Synthetic data for the g2f tests and measurements: textured templates (no simulator).

Each texture is a sum of random blurred blobs and strokes over low-frequency noise, so it
has SIFT and FAST keypoints like a printed ADL label; different seeds give unrelated
textures (the distractors of recognition).
"""

from __future__ import annotations

import numpy as np


def textured_template(seed: int, width: int = 320, height: int = 240) -> np.ndarray:
    """A (height, width) uint8 texture, reproducible from ``seed``."""
    import cv2

    rng = np.random.default_rng(seed)
    low = rng.random((height // 16 + 2, width // 16 + 2)).astype(np.float32)
    img = cv2.resize(low, (width, height), interpolation=cv2.INTER_CUBIC) * 120 + 60
    for _ in range(rng.integers(25, 45)):
        c = (int(rng.integers(0, width)), int(rng.integers(0, height)))
        col = float(rng.integers(0, 256))
        if rng.random() < 0.5:
            axes = (int(rng.integers(4, 30)), int(rng.integers(4, 30)))
            cv2.ellipse(img, c, axes, float(rng.uniform(0, 180)), 0, 360, col, -1)
        else:
            p2 = (int(rng.integers(0, width)), int(rng.integers(0, height)))
            cv2.line(img, c, p2, col, int(rng.integers(2, 7)))
    img = cv2.GaussianBlur(img, (0, 0), 1.2)
    img += rng.normal(0, 4, img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def warp_homography(image: np.ndarray, G: np.ndarray, background: int = 128) -> np.ndarray:
    """The image seen through the pixel homography G (source -> destination), same size."""
    import cv2

    h, w = image.shape
    return cv2.warpPerspective(image, G, (w, h), flags=cv2.INTER_LINEAR, borderValue=background)


def random_homography(
    rng: np.random.Generator,
    center_px: tuple[float, float],
    max_rotation_deg: float = 20.0,
    scale_range: tuple[float, float] = (0.8, 1.2),
    max_perspective: float = 4e-4,
    max_shift_px: float = 15.0,
) -> np.ndarray:
    """A moderate random pixel homography about ``center_px``."""
    th = np.radians(rng.uniform(-max_rotation_deg, max_rotation_deg))
    s = rng.uniform(*scale_range)
    c = np.asarray(center_px, float)
    A = np.eye(3)
    A[:2, :2] = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    A[:2, 2] = c - A[:2, :2] @ c + rng.uniform(-max_shift_px, max_shift_px, 2)
    P = np.eye(3)
    P[2, :2] = rng.uniform(-max_perspective, max_perspective, 2)
    T0 = np.array([[1, 0, -c[0]], [0, 1, -c[1]], [0, 0, 1.0]])
    return A @ np.linalg.inv(T0) @ P @ T0
