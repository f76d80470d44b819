"""Bench entries of the raster family (cpp/include/camproj/raster.hpp), seed §3.4.

The scene: a 1280x800 projector (f = 1500 px) 0.75 m above a table, looking down at it
obliquely; five two-digit seven-segment numbers (88, 86, 68, 98, 80: 66 segments) lie on
the table, 4 to 6 cm high with a stroke of an eighth of the height clamped to 4-8 mm (as
camproj.feedback.design sizes them), so that their segments are 31-59 px long and 8-15 px
wide in the bitmap. The stroke widths in pixels are computed once, outside the timed calls
(the pipeline takes them from the same projection, camproj.feedback.bitmap.segments_px).
"""

from __future__ import annotations

import numpy as np
from harness import Case, cv2, entry

from camproj import _core
from camproj.feedback.design import DIGIT_SEGMENTS, SEVEN_SEGMENTS
from camproj.frames import inv_T, look_at
from camproj.reference import raster as ref

WIDTH, HEIGHT = 1280, 800
K_P = np.array([[1500.0, 0.0, 639.5], [0.0, 1500.0, 399.5], [0.0, 0.0, 1.0]])


def _rig() -> tuple[np.ndarray, np.ndarray]:
    """(T_p_w, T_w_table): projector and Kinect poses around the table frame."""
    T_table_w = look_at((0.0, -0.8, 0.7), (0.0, 0.05, 0.0))
    T_table_p = look_at((0.05, -0.30, 0.75), (0.0, 0.03, 0.0))
    T_w_table = inv_T(T_table_w)
    T_p_w = inv_T(T_table_p) @ T_table_w
    return T_p_w, T_w_table


def _numbers_w(T_w_table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segments (M, 2, 3) in the Kinect frame and strokes (M,) in metres."""
    numbers = (88, 86, 68, 98, 80)
    heights = (0.04, 0.045, 0.05, 0.055, 0.06)
    centres = ((-0.16, 0.08), (0.00, 0.10), (0.16, 0.07), (-0.09, -0.05), (0.10, -0.06))
    segs, strokes = [], []
    for number, h, (cx, cy) in zip(numbers, heights, centres):
        text = str(number)
        dw = 0.5 * h
        gap = 0.35 * dw
        total = len(text) * dw + (len(text) - 1) * gap
        for k, ch in enumerate(text):
            x0 = cx - total / 2 + k * (dw + gap)
            for name in DIGIT_SEGMENTS[ch]:
                (a0, b0), (a1, b1) = SEVEN_SEGMENTS[name]
                segs.append(
                    [[x0 + a0 * dw, cy + (b0 - 1) * h / 2, 0.0],
                     [x0 + a1 * dw, cy + (b1 - 1) * h / 2, 0.0]]
                )  # fmt: skip
                strokes.append(min(max(h / 8, 0.004), 0.008))
    segs_t = np.array(segs)
    segs_w = segs_t @ T_w_table[:3, :3].T + T_w_table[:3, 3]
    return segs_w, np.array(strokes)


def _pattern_inputs():
    T_p_w, T_w_table = _rig()
    segs_w, strokes = _numbers_w(T_w_table)
    verts = np.ascontiguousarray(segs_w.reshape(-1, 3))
    # stroke widths in pixels: a stroke-long step across each segment, at its midpoint
    n = T_w_table[:3, 2]  # the table normal in the Kinect frame
    d = segs_w[:, 1] - segs_w[:, 0]
    across = np.cross(n, d)
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    mids = 0.5 * (segs_w[:, 0] + segs_w[:, 1])
    q = ref.project_to_projector(
        np.concatenate([mids, mids + strokes[:, None] * across]), T_p_w, K_P
    )
    widths = np.linalg.norm(q[len(mids) :] - q[: len(mids)], axis=1)
    return T_p_w, verts, widths


def _cv2_pose(T_p_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rvec, _ = cv2.Rodrigues(np.ascontiguousarray(T_p_w[:3, :3]))
    return rvec, np.ascontiguousarray(T_p_w[:3, 3])


@entry("pattern_bitmap_5_numbers_1280x800")
def _pattern_bitmap() -> Case:
    """Zero a 1280x800 bitmap, project the vertices of five numbers, draw their segments."""
    T_p_w, verts, widths = _pattern_inputs()
    bitmap = np.zeros((HEIGHT, WIDTH), np.uint8)

    def cpp():
        bitmap.fill(0)
        px = _core.project_to_projector(verts, T_p_w, K_P).reshape(-1, 2, 2)
        return _core.draw_segments(bitmap, px, widths)

    def reference():
        bitmap.fill(0)
        px = ref.project_to_projector(verts, T_p_w, K_P).reshape(-1, 2, 2)
        return ref.draw_segments(bitmap, px, widths)

    px = ref.project_to_projector(verts, T_p_w, K_P).reshape(-1, 2, 2)
    lengths = np.linalg.norm(px[:, 1] - px[:, 0], axis=1)
    assert np.all((px >= 0) & (px < [WIDTH, HEIGHT])), "a number leaves the bitmap"
    want = ref.draw_segments(np.zeros_like(bitmap), px, widths)
    got = _core.draw_segments(np.zeros_like(bitmap), px, widths)
    assert np.array_equal(got, want), "C++ bitmap differs from the twin's"
    assert np.array_equal(cpp(), want), "C++ pipeline differs from the twin's"
    note = (
        f"{len(widths)} segments, {lengths.min():.0f}-{lengths.max():.0f} px long, "
        f"{widths.min():.1f}-{widths.max():.1f} px wide, {np.count_nonzero(want)} lit px"
    )

    peer = None
    if cv2 is not None:
        rvec, tvec = _cv2_pose(T_p_w)
        thickness = [max(1, int(round(w))) for w in widths]

        def peer():
            bitmap.fill(0)
            uv, _ = cv2.projectPoints(verts, rvec, tvec, K_P, None)
            pts = np.round(uv.reshape(-1, 2, 2) * 16.0).astype(np.int64)  # shift=4
            for (p0, p1), t in zip(pts, thickness):
                cv2.line(bitmap, p0.tolist(), p1.tolist(), 255, t, cv2.LINE_AA, 4)
            return bitmap

        note += (
            "; peer: cv2.projectPoints + cv2.line LINE_AA, thickness rounded, 1/16 px "
            "endpoints (not the same coverage rule)"
        )
    # the call zeroes and draws the bitmap: its bytes are the floor (the inputs are tiny)
    return Case(cpp=cpp, reference=reference, peer=peer, note=note, input_bytes=bitmap.nbytes)


@entry("project_to_projector_1000")
def _project_1000() -> Case:
    """project_to_projector of 1000 table points (the Kinect frame) in the projector's view."""
    T_p_w, T_w_table = _rig()
    rng = np.random.default_rng(0)
    pts_t = np.column_stack(
        [rng.uniform(-0.3, 0.3, 1000), rng.uniform(-0.22, 0.22, 1000), rng.uniform(0, 0.1, 1000)]
    )
    points = np.ascontiguousarray(pts_t @ T_w_table[:3, :3].T + T_w_table[:3, 3])
    want = ref.project_to_projector(points, T_p_w, K_P)
    got = _core.project_to_projector(points, T_p_w, K_P)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    peer = None
    note = "1000 points"
    if cv2 is not None:
        rvec, tvec = _cv2_pose(T_p_w)

        def peer():
            return cv2.projectPoints(points, rvec, tvec, K_P, None)[0].reshape(-1, 2)

        np.testing.assert_allclose(peer(), want, rtol=0, atol=1e-6)
        note += "; peer: cv2.projectPoints (no distortion)"
    return Case(
        cpp=lambda: _core.project_to_projector(points, T_p_w, K_P),
        reference=lambda: ref.project_to_projector(points, T_p_w, K_P),
        peer=peer,
        note=note,
    )
