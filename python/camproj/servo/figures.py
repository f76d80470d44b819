"""The grasping stage's pictures: the seed's Fig. 17 (c, d) wrist views with the current
and goal points, Fig. 19 (a, b) convergence curves, and an animated wrist + Kinect view.

Drawn with OpenCV (no plotting dependency): a line chart is axes, ticks and polylines.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

RED, GREEN, BLUE, GREY = (220, 40, 40), (30, 170, 60), (40, 90, 220), (120, 120, 120)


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


def line_chart(
    t: np.ndarray, series: list[tuple[str, np.ndarray, tuple]], title: str, ylabel: str,
    size: tuple = (560, 320),
) -> np.ndarray:  # fmt: skip
    """An RGB line chart of ``series`` (label, values, colour) against ``t``."""
    W, H = size
    img = np.full((H, W, 3), 255, np.uint8)
    left, right, top, bottom = 62, 14, 30, 40
    x0, x1, y0, y1 = left, W - right, H - bottom, top
    t = np.asarray(t, dtype=float)
    ymax = max([float(np.nanmax(v)) for _, v, _ in series if len(v)] + [1e-9]) * 1.05
    tmax = float(t.max()) if len(t) and t.max() > 0 else 1.0

    def to_px(tt: np.ndarray, vv: np.ndarray) -> np.ndarray:
        return np.column_stack([x0 + (x1 - x0) * tt / tmax, y0 - (y0 - y1) * vv / ymax])

    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.rectangle(img, (x0, y1), (x1, y0), GREY, 1)
    for k in range(6):
        v = ymax * k / 5
        y = int(round(y0 - (y0 - y1) * k / 5))
        cv2.line(img, (x0 - 4, y), (x0, y), GREY, 1)
        cv2.putText(img, f"{v:.3g}", (4, y + 4), font, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
        tt = tmax * k / 5
        x = int(round(x0 + (x1 - x0) * k / 5))
        cv2.line(img, (x, y0), (x, y0 + 4), GREY, 1)
        cv2.putText(img, f"{tt:.3g}", (x - 10, y0 + 18), font, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "time (s)", (x1 - 60, H - 6), font, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, f"{title}  [{ylabel}]", (x0, 20), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    for k, (label, v, colour) in enumerate(series):
        if len(v):
            pts = to_px(t[: len(v)], np.asarray(v, dtype=float)).round().astype(np.int32)
            cv2.polylines(img, [pts], False, colour, 2, cv2.LINE_AA)
        cv2.putText(img, label, (x1 - 150, y1 + 18 + 16 * k), font, 0.42, colour, 1, cv2.LINE_AA)
    return img


def convergence_figure(t: np.ndarray, t_err_mm: np.ndarray, r_err_deg: np.ndarray,
                       img_err_px: np.ndarray) -> np.ndarray:  # fmt: skip
    """The seed's Fig. 19: (a) translation (mm) and angular (deg) error, (b) mean image
    error (px), against time, side by side."""
    a = line_chart(t, [("translation (mm)", t_err_mm, BLUE), ("rotation (deg)", r_err_deg, RED)],
                   "(a) pose error", "mm, deg")  # fmt: skip
    b = line_chart(t, [("mean image error", img_err_px, GREEN)], "(b) image error", "px")
    return np.hstack([a, b])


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
