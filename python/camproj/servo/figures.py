"""The grasping stage's pictures: the seed's Fig. 17 (c, d) wrist views with the current
and goal points, Fig. 19 (a, b) convergence curves, and an animated wrist + Kinect view.

The curves with matplotlib (as ``camproj report``), the marks with OpenCV.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

RED, GREEN = (220, 40, 40), (30, 170, 60)


def mark_points(rgb: np.ndarray, current_px: np.ndarray, goal_px: np.ndarray) -> np.ndarray:
    """The wrist view with the tracked points (red rings, labelled a–d) and the goal
    image's points (green crosses), as in the seed's Fig. 17 (c, d)."""
    img = np.ascontiguousarray(rgb.copy())
    for name, (x, y), (gx, gy) in zip("abcd", current_px, goal_px):
        cv2.drawMarker(img, (int(round(gx)), int(round(gy))), GREEN, cv2.MARKER_CROSS, 14, 2)
        cv2.circle(img, (int(round(x)), int(round(y))), 7, RED, 2, cv2.LINE_AA)
        cv2.putText(img, name, (int(x) + 8, int(y) - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.5, RED, 1,
                    cv2.LINE_AA)  # fmt: skip
    return img


def convergence_figure(t: np.ndarray, t_err_mm: np.ndarray, r_err_deg: np.ndarray,
                       img_err_px: np.ndarray, path: Path) -> None:  # fmt: skip
    """The seed's Fig. 19: (a) translation (mm) and angular (deg) error, (b) mean image
    error (px), against time, written to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.4))
    a.plot(t, t_err_mm, label="translation (mm)")
    a.plot(t, r_err_deg, label="rotation (deg)")
    a.set_title("(a) pose error")
    b.plot(t, img_err_px, color="tab:green", label="mean image error (px)")
    b.set_title("(b) image error")
    for ax in (a, b):
        ax.set_xlabel("time (s)")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_png(path: Path, rgb: np.ndarray) -> None:
    if not cv2.imwrite(str(path), cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")


def write_gif(path: Path, frames: list[np.ndarray], fps: float = 10.0, width: int = 640) -> None:
    """An animated GIF of RGB frames, scaled to ``width``."""
    from PIL import Image

    if not frames:
        return
    ims = []
    for f in frames:
        h = int(round(f.shape[0] * width / f.shape[1]))
        small = cv2.resize(f, (width, h), interpolation=cv2.INTER_AREA)
        ims.append(Image.fromarray(small).convert("P", palette=Image.ADAPTIVE, colors=128))
    ims[0].save(path, save_all=True, append_images=ims[1:], duration=int(1000 / fps), loop=0)
