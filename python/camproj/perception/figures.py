"""``detections.json`` and the pictures of the seed's Fig. 3 for one detection."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from camproj.frames import transform_points
from camproj.perception.detect import Detection
from camproj.rig.protocols import Intrinsics


def detections_dict(det: Detection, scene: str, T_table_w: np.ndarray | None = None) -> dict:
    """The JSON form of a detection. ``T_table_w`` (the rig's mounting pose of the Kinect)
    adds the ``*_table`` fields, for evaluation only; the pipeline works in the camera
    frame."""
    objects = []
    for o in det.objects:
        d = {
            "number": o.number,
            "reference_point_camera": _r(o.p_pi_w),
            "facing_camera": _r(o.w_w),
            "axes_camera": [_r(o.axes_w[:, i]) for i in range(3)],
        }
        if T_table_w is not None:
            R = T_table_w[:3, :3]
            d["reference_point_table"] = _r(transform_points(T_table_w, o.p_pi_w))
            d["facing_table"] = _r(R @ o.w_w)
            d["axes_table"] = [_r(R @ o.axes_w[:, i]) for i in range(3)]
        d.update(
            {
                "extent_m": _r(o.extent_m),
                "pixels": o.pixels,
                "bbox_px": list(o.bbox_px),
                "truncated": o.truncated,
            }
        )
        objects.append(d)
    return {"scene": scene, "objects": objects, "timing_ms": det.timing_ms}


def _r(v: np.ndarray, nd: int = 5) -> list[float]:
    return [round(float(x), nd) for x in np.asarray(v).reshape(-1)]


def _disparity_png(d: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Disparity as a picture: near bright, far dark, no value black (like Fig. 3 b-d)."""
    img = np.zeros(d.shape, np.uint8)
    valid = d > 0
    img[valid] = np.clip(40 + 215 * (d[valid] - lo) / max(hi - lo, 1e-9), 40, 255).astype(np.uint8)
    return img


def write_figures(det: Detection, rgb: np.ndarray, intr: Intrinsics, out: Path) -> None:
    """Fig. 3's pictures: ``disparity_raw``, ``disparity_table_removed``,
    ``disparity_background_removed``, ``saliency``, ``saliency_thresholded``, and
    ``overlay`` (regions, frames, p_π and w on the colour image)."""
    out.mkdir(parents=True, exist_ok=True)
    raw = det.disparity_raw
    nz = raw[raw > 0]
    lo, hi = (float(np.percentile(nz, 1)), float(np.percentile(nz, 99.5))) if nz.size else (0, 1)
    cv2.imwrite(str(out / "disparity_raw.png"), _disparity_png(raw, lo, hi))
    cv2.imwrite(
        str(out / "disparity_table_removed.png"),
        _disparity_png(det.disparity_table_removed, lo, hi),
    )
    cv2.imwrite(
        str(out / "disparity_background_removed.png"),
        _disparity_png(det.disparity_background_removed, lo, hi),
    )
    H, W = raw.shape
    sal = cv2.resize((det.saliency * 255).astype(np.uint8), (W, H), interpolation=cv2.INTER_LINEAR)
    cv2.imwrite(str(out / "saliency.png"), sal)
    thr = cv2.resize(
        det.saliency_thresholded.astype(np.uint8) * 255, (W, H), interpolation=cv2.INTER_NEAREST
    )
    cv2.imwrite(str(out / "saliency_thresholded.png"), thr)
    cv2.imwrite(str(out / "overlay.png"), cv2.cvtColor(overlay(det, rgb, intr), cv2.COLOR_RGB2BGR))


_PALETTE = np.array(
    [[230, 25, 75], [60, 180, 75], [0, 130, 200], [245, 130, 48], [145, 30, 180],
     [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212], [0, 128, 128]],
    dtype=np.uint8,
)  # fmt: skip


def overlay(det: Detection, rgb: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """The colour image with each region tinted, its frame axes, p_π and w drawn."""
    img = rgb.copy()
    K = intr.K

    def px(X: np.ndarray) -> tuple[int, int]:
        return (
            int(round(K[0, 0] * X[0] / X[2] + K[0, 2])),
            int(round(K[1, 1] * X[1] / X[2] + K[1, 2])),
        )

    for o in det.objects:
        colour = _PALETTE[(o.number - 1) % len(_PALETTE)]
        m = det.labels == o.label
        img[m] = (0.55 * img[m] + 0.45 * colour).astype(np.uint8)
    for o in det.objects:
        colour = tuple(int(c) for c in _PALETTE[(o.number - 1) % len(_PALETTE)])
        origin = px(o.mean_w)
        for i, axis_colour in enumerate([(255, 0, 0), (0, 200, 0), (0, 0, 255)]):
            end = px(o.mean_w + 0.04 * o.axes_w[:, i])
            cv2.line(img, origin, end, axis_colour, 1, cv2.LINE_AA)
        p = px(o.p_pi_w)
        cv2.circle(img, p, 4, (255, 255, 0), -1, cv2.LINE_AA)
        cv2.arrowedLine(
            img, p, px(o.p_pi_w + 0.06 * o.w_w), (255, 255, 0), 2, cv2.LINE_AA, tipLength=0.3
        )
        u0, v0, u1, v1 = o.bbox_px
        cv2.rectangle(img, (u0, v0), (u1, v1), colour, 1)
        cv2.putText(
            img,
            str(o.number),
            (u0, max(12, v0 - 3)),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5,
            colour,
            1,
            cv2.LINE_AA,
        )
    return img
