"""Hand–eye calibration (seed Sec. 4.2: "Eye-to-hand calibration is done using Tsai's
method", giving ``ᵉH_c`` = ``T_e_c``), and the wrist camera's intrinsics.

The calibration target is the checkerboard the projector draws on the table: its inner
corners' positions are known in the Kinect frame from the system calibration (each
projector pixel's ray meets the table plane π), so no printed board is needed. For each
of several arm poses the wrist camera sees the projected board; ``solvePnP`` gives the
board's pose in the camera, the arm's forward kinematics (joint encoders and its model)
the hand's; ``cv2.calibrateHandEye`` with Tsai–Lenz solves AX = XB for ``T_e_c``. The
wrist camera's intrinsics come from the same views (Zhang's method on the planar board).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from camproj.calib import patterns
from camproj.calib.calibration import Calibration
from camproj.calib.corners import find_chessboard
from camproj.errors import CamprojError
from camproj.frames import inv_T, make_T, nearest_rotation, transform_points
from camproj.rig.protocols import Intrinsics, Rig

INNER = (9, 6)
SQUARE_PX = 48  # the projected board, about 27 x 19 cm on the table


class HandEyeError(CamprojError):
    """The hand–eye calibration could not be made (too few views of the board)."""


@dataclass
class HandEye:
    T_e_c: np.ndarray  # wrist camera pose in the hand (end-effector) frame
    wrist: Intrinsics
    wrist_dist: np.ndarray
    rms_px: float
    views: int
    # the arm's frame in the Kinect frame, from the same views (the board is fixed):
    # used only to place the arm at its start poses, never by the servo or its goal
    T_w_a: np.ndarray | None = None

    def to_dict(self) -> dict:
        """JSON-able form (:meth:`from_dict` reads it back exactly)."""
        return {
            "T_e_c": self.T_e_c.tolist(),
            "wrist": self.wrist.to_dict(),
            "wrist_dist": np.asarray(self.wrist_dist).tolist(),
            "rms_px": float(self.rms_px),
            "views": int(self.views),
            "T_w_a": None if self.T_w_a is None else np.asarray(self.T_w_a).tolist(),
        }

    @staticmethod
    def from_dict(data: dict) -> HandEye:
        try:
            w = data["wrist"]
            return HandEye(
                np.array(data["T_e_c"], dtype=float),
                Intrinsics(int(w["width"]), int(w["height"]), float(w["fx"]), float(w["fy"]),
                           float(w["cx"]), float(w["cy"])),
                np.array(data["wrist_dist"], dtype=float),
                float(data["rms_px"]),
                int(data["views"]),
                None if data.get("T_w_a") is None else np.array(data["T_w_a"], dtype=float),
            )  # fmt: skip
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"hand_eye: malformed ({e})") from e


def projected_board_w(cal: Calibration, bitmap_corners_px: np.ndarray) -> np.ndarray:
    """Kinect-frame points where the projector's rays through ``bitmap_corners_px`` meet π."""
    P = cal.projector
    rays_p = np.column_stack(
        [
            (bitmap_corners_px[:, 0] - P.cx) / P.fx,
            (bitmap_corners_px[:, 1] - P.cy) / P.fy,
            np.ones(len(bitmap_corners_px)),
        ]
    )
    T_w_p = inv_T(cal.T_p_w)
    o = T_w_p[:3, 3]
    d = rays_p @ T_w_p[:3, :3].T
    n, dd = cal.plane_w[:3], cal.plane_w[3]
    t = -(o @ n + dd) / (d @ n)
    return o + t[:, None] * d


def order_corners(corners: np.ndarray, obj: np.ndarray, K: np.ndarray) -> np.ndarray | None:
    """The detected corners in the board's order: of the four orderings a detector may
    return (either start, either direction), the one whose PnP pose with the nominal
    intrinsics ``K`` reprojects best with the board's front toward the camera; None when
    none reprojects within 3 px."""
    cols, rows = INNER
    g = corners.reshape(rows, cols, 2)
    best = None
    for cand in (corners, corners[::-1], g[:, ::-1].reshape(-1, 2), g[::-1].reshape(-1, 2)):
        ok, rv, tv = cv2.solvePnP(obj, cand.astype(np.float32), K, None)
        if not ok:
            continue
        R = cv2.Rodrigues(rv)[0]
        if (-R.T @ tv.reshape(3))[2] <= 0:  # the camera would be below the table
            continue
        proj, _ = cv2.projectPoints(obj, rv, tv, K, None)
        err = float(np.sqrt(((proj.reshape(-1, 2) - cand) ** 2).sum(axis=1).mean()))
        if best is None or err < best[0]:
            best = (err, cand)
    return best[1] if best is not None and best[0] < 3.0 else None


def calibrate_hand_eye(
    rig: Rig,
    cal: Calibration,
    joint_poses: list[np.ndarray],
    views: int = 10,
    nominal_K: np.ndarray | None = None,
) -> HandEye:
    """Tsai hand–eye calibration from the wrist camera's views of the projected board.

    ``joint_poses``: candidate arm configurations (rad), the operator's choice like
    jogging a real arm; those from which the wrist camera does not find the whole board
    are skipped, and ``views`` good ones are used. Uses the rig's projector, wrist camera
    and arm encoders, and the arm's forward kinematics. The arm goes back to where it was.
    """
    q_start = rig.arm.joint_positions()
    bitmap, corners_px = patterns.checkerboard(
        rig.projector.intrinsics, inner_corners=INNER, square_px=SQUARE_PX
    )
    X_w = projected_board_w(cal, corners_px)
    X_table = transform_points(inv_T(cal.T_w_table), X_w)  # planar: z ~ 0
    obj = np.column_stack([X_table[:, :2], np.zeros(len(X_table))]).astype(np.float32)
    # the wrist camera's data-sheet intrinsics, only to tell the board's orientation
    nominal = rig.wrist.intrinsics.K if nominal_K is None else nominal_K
    rig.projector.show(bitmap)
    img_pts, hand_poses = [], []
    size = None
    try:
        for q in joint_poses:
            if len(img_pts) >= views:
                break
            rig.arm.move_to(np.asarray(q, dtype=float))
            rgb = rig.wrist.capture()
            grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
            size = grey.shape[::-1]
            c = find_chessboard(grey, INNER)
            if c is None:
                continue
            c = order_corners(c, obj, nominal)
            if c is None:
                continue
            img_pts.append(c.astype(np.float32))
            hand_poses.append(rig.arm.hand_pose())
    finally:
        rig.projector.blank()
        rig.arm.move_to(q_start)
    if len(img_pts) < 4:
        raise HandEyeError(
            f"the wrist camera saw the projected board in {len(img_pts)} views; need 4"
        )
    flags = cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        [obj] * len(img_pts), img_pts, size, None, None, flags=flags
    )
    R_g2b, t_g2b, R_t2c, t_t2c = [], [], [], []
    for T_b_e, rv, tv in zip(hand_poses, rvecs, tvecs):
        R_g2b.append(T_b_e[:3, :3])
        t_g2b.append(T_b_e[:3, 3].reshape(3, 1))
        R_t2c.append(cv2.Rodrigues(rv)[0])
        t_t2c.append(tv.reshape(3, 1))
    R, t = cv2.calibrateHandEye(R_g2b, t_g2b, R_t2c, t_t2c, method=cv2.CALIB_HAND_EYE_TSAI)
    T_e_c = make_T(R, t.reshape(3))
    # the arm's frame on the board (the board is fixed on the table): each view gives
    # T_board_a = inv(T_c_board) inv(T_e_c) inv(T_a_e); their chordal mean
    T_boards = [inv_T(make_T(Rc, tc.reshape(3))) @ inv_T(T_e_c) @ inv_T(T_b_e)
                for T_b_e, Rc, tc in zip(hand_poses, R_t2c, t_t2c)]  # fmt: skip
    T_table_a = mean_pose(T_boards)
    wrist = Intrinsics(size[0], size[1], K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    return HandEye(T_e_c, wrist, dist.reshape(-1), float(rms), len(img_pts),
                   cal.T_w_table @ T_table_a)  # fmt: skip


def mean_pose(poses: list[np.ndarray]) -> np.ndarray:
    """Chordal mean of rigid poses: the mean translation, and the rotation nearest the
    mean rotation matrix (SVD projection onto SO(3))."""
    R = nearest_rotation(np.mean([T[:3, :3] for T in poses], axis=0))
    return make_T(R, np.mean([T[:3, 3] for T in poses], axis=0))
