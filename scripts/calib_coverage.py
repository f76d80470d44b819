"""How the Kinect's distortion error moves as planned coverage views are added (issue 13;
the tuning of ``calib.procedure``'s ``COVER_GRID`` / ``COVER_VIEWS``).

    CAMPROJ_CACHE=DIR python scripts/calib_coverage.py SEED [COVER_VIEWS [GRID_COLS GRID_ROWS]]

Runs the Kinect step of the calibration on the default empty rig (realistic sensors)
with board-pose seed ``SEED`` and up to ``COVER_VIEWS`` planned views (default 12), then
fits the first 12, 13, ... views (the planned views come in order, so each prefix is
what a smaller ``COVER_VIEWS`` gives) and prints, for each, the cells still uncovered
(no truth) and, as the evaluator, the true ``kinect_distortion_max_error_px`` and the
pixel where it is largest. Run it on tuning seeds only (board seed 0, 10-19).
"""

import sys
import time

import cv2
import numpy as np

import camproj.calib.procedure as procedure
from camproj.app.setup import empty_like
from camproj.calib import corners, patterns
from camproj.eval.calibration import _undistort_px, distortion_max_error_px
from camproj.frames import inv_T, transform_points
from camproj.scenes import default_scene_path
from camproj.sim.rig import SimRig
from camproj.sim.scene import load_scene
from camproj.sim.targets import SimBoardPresenter

seed = int(sys.argv[1])
procedure.COVER_VIEWS = int(sys.argv[2]) if len(sys.argv) > 2 else 12
if len(sys.argv) > 5:
    corners.CHARUCO_MIN_MARKERS = int(sys.argv[5])
if len(sys.argv) > 4:
    procedure.COVER_GRID = (int(sys.argv[3]), int(sys.argv[4]))
t0 = time.process_time()
with SimRig(empty_like(load_scene(default_scene_path()))) as rig:
    presenter = SimBoardPresenter(rig, seed=seed)
    proc = procedure._Procedure(rig, presenter, 12, 4, seed)
    lists = {}
    board_view = proc.board_view

    def recording(obj_pts: list, img_pts: list, depths: list) -> tuple[int, int]:
        lists.update(obj=obj_pts, img=img_pts, depths=depths)
        n = len(img_pts)
        shape = board_view(obj_pts, img_pts, depths)
        if len(img_pts) > n:  # the evaluator: where the board truly was
            poses.append(presenter.target.T_table_board.copy())
        return shape

    poses = []

    proc.board_view = recording
    proc.capture()  # the frames calibrate() takes first (the noise is drawn in sequence)
    proc.capture(patterns.white(proc.pintr))
    proc.kinect_intrinsics()
    print(proc.kinect_info["coverage"])
    kt, dt = rig.truth.kinect_intrinsics(), rig.truth.kinect_distortion()
    W, H = kt.width, kt.height
    print(f"CPU capture {time.process_time() - t0:.1f} s")
    print("views  uncovered  reach_r  corner_gap_px  true_max_error_px  at_px  distortion_terms")
    rc = np.hypot(W / 2, H / 2)
    for n in range(12, len(lists["img"]) + 1):
        intr, dist, rms, _ = proc.fit_kinect(
            lists["obj"][:n], lists["img"][:n], lists["depths"][:n], (H, W)
        )
        uv = np.vstack([p.reshape(-1, 2) for p in lists["img"][:n]])
        reach = np.max(np.hypot(uv[:, 0] - W / 2, uv[:, 1] - H / 2)) / rc
        gaps = [
            np.min(np.hypot(uv[:, 0] - cu, uv[:, 1] - cv)) for cu in (0, W - 1) for cv in (0, H - 1)
        ]
        err = distortion_max_error_px(intr, dist, kt, dt)
        # where the error is largest (the evaluator's grid)
        us, vs = np.arange(0, W, 4), np.arange(0, H, 4)
        g = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2).astype(float)
        f = [_undistort_px(g, K.K, np.asarray(d)[:5]) - g for K, d in ((intr, dist), (kt, dt))]
        at = g[np.argmax(np.linalg.norm(f[0] - f[1], axis=1))]
        cells = len(procedure.uncovered_cells(lists["img"][:n], W, H, procedure.COVER_GRID))
        print(
            f"{n:5d}  {cells:9d}  {reach:7.3f}  {max(gaps):13.0f}  {err:17.4f}  "
            f"{at.astype(int)}  {proc.kinect_info['distortion_terms']}"
        )
    # the evaluator: detected minus true corner pixels by image radius band, each view
    T_w_table = inv_T(rig.truth.T_table_w())
    print("view  n  rms_px  mean_err_px by radius band (of the corner radius)", end=" ")
    print("<0.6 .6-.75 .75-.85 >.85")
    for i, (o, p, T) in enumerate(zip(lists["obj"], lists["img"], poses)):
        cw, ch = presenter.model.size_m
        Xb = np.column_stack([o[:, 0] - cw / 2, ch / 2 - o[:, 1], -o[:, 2]])
        Xk = transform_points(T_w_table @ T, Xb)
        tp, _ = cv2.projectPoints(Xk, np.zeros(3), np.zeros(3), kt.K, dt)
        e = p.reshape(-1, 2) - tp.reshape(-1, 2)
        r = np.hypot(*(p.reshape(-1, 2) - [W / 2, H / 2]).T) / rc
        bands = []
        for lo, hi in ((0, 0.6), (0.6, 0.75), (0.75, 0.85), (0.85, 2)):
            m = (r >= lo) & (r < hi)
            bands.append(f"{np.linalg.norm(e[m].mean(axis=0)):.2f}({m.sum()})" if m.any() else "-")
        print(f"{i:3d} {len(e):3d} {np.sqrt(np.mean(e**2) * 2):.3f} " + " ".join(bands))
    proc.depth_refinement = False
    intr, dist, rms, _ = proc.fit_kinect(lists["obj"], lists["img"], lists["depths"], (H, W))
    print(f"all views without depth refinement: {distortion_max_error_px(intr, dist, kt, dt):.4f}")
    intr, dist, rms, _ = proc.fit_kinect(
        lists["obj"][:12], lists["img"][:12], lists["depths"][:12], (H, W)
    )
    print(f"12 views without depth refinement: {distortion_max_error_px(intr, dist, kt, dt):.4f}")
print(f"CPU {time.process_time() - t0:.1f} s")
