"""Bench entries of the cloud family (cpp/include/camproj/cloud.hpp).

The inputs are the synthetic table scene of ``camproj.reference.cloud.make_table_scene``
(640x480, a table seen at 35°, three objects, a tiny one, far clutter, a wall, holes).

The C++ labelling calls OpenCV's ``cv::connectedComponents`` of the system OpenCV (which
``camproj._core`` links), whose TBB thread pool is not the one ``cv2.setNumThreads`` of
opencv-python sets. To keep the harness's one-thread rule, :func:`_one_opencv_thread` asks
the system ``libopencv_core`` for one thread through ctypes (the library is shared with
``_core`` in this process; nothing else of it is touched). Where that library cannot be
found the entry notes it.
"""

from __future__ import annotations

import ctypes
import ctypes.util

import numpy as np
from harness import Case, cv2, entry

from camproj import _core

try:
    import open3d
except ImportError:  # the [baselines] extra is optional
    open3d = None

from entries_plane import depth_cloud  # noqa: E402


def _one_opencv_thread() -> str:
    """cv::setNumThreads(1) in the C++ OpenCV that _core links; returns a note."""
    names = [ctypes.util.find_library("opencv_core"), "libopencv_core.so.406"]
    for name in names:
        if not name:
            continue
        try:
            lib = ctypes.CDLL(name)
            lib._ZN2cv13setNumThreadsEi(ctypes.c_int(1))  # cv::setNumThreads(int)
            threads = lib._ZN2cv13getNumThreadsEv()  # cv::getNumThreads()
            return f"C++ OpenCV threads={threads}"
        except (OSError, AttributeError):
            continue
    return "C++ OpenCV thread count not set (libopencv_core not found)"


def _scene():
    from camproj.reference import cloud as ref

    sc = ref.make_table_scene()
    mask = ref.coarse_saliency(sc.ids, [sc.object_id(i) for i in range(len(sc.objects))], k=4)
    return ref, sc, mask


def _opencv_segment(saliency_mask: np.ndarray, disparity: np.ndarray, min_area_px: int = 150):
    """segment_regions with numpy + cv2.connectedComponentsWithStats (the peer)."""
    k = disparity.shape[0] // saliency_mask.shape[0]
    up = np.repeat(np.repeat(saliency_mask != 0, k, axis=0), k, axis=1)
    region = (up & (disparity > 0)).astype(np.uint8)
    n_cv, lab, stats, _ = cv2.connectedComponentsWithStats(region, connectivity=8, ltype=cv2.CV_32S)
    # raster order of each component's first pixel: the first hit in its top row
    firsts = []
    for label in range(1, n_cv):
        if stats[label, cv2.CC_STAT_AREA] < min_area_px:
            continue
        top, left = stats[label, cv2.CC_STAT_TOP], stats[label, cv2.CC_STAT_LEFT]
        row = lab[top, left : left + stats[label, cv2.CC_STAT_WIDTH]]
        firsts.append((top * lab.shape[1] + left + int(np.argmax(row == label)), label))
    lut = np.zeros(n_cv, np.int32)
    for i, (_, label) in enumerate(sorted(firsts)):
        lut[label] = i + 1
    return lut[lab], len(firsts)


@entry("preprocess_and_segment_640x480")
def _preprocess_and_segment() -> Case:
    """preprocess_disparity + segment_regions on one 640x480 frame (saliency mask 160x120)."""
    ref, sc, mask = _scene()
    note = _one_opencv_thread()
    args = (sc.depth_m, sc.K, sc.plane, sc.T_w_table)

    def cpp():
        _, _, bg = _core.preprocess_disparity(*args)
        return _core.segment_regions(mask, bg)

    def reference():
        _, _, bg = ref.preprocess_disparity(*args)
        return ref.segment_regions(mask, bg)

    def peer():  # numpy preprocessing (the twin's) + OpenCV labelling
        _, _, bg = ref.preprocess_disparity(*args)
        return _opencv_segment(mask, bg)

    labels, n = cpp()
    peers = {}
    if open3d is not None:
        # Open3D's clustering of the same foreground: the points of the saliency mask's
        # pixels with an object disparity, cluster_dbscan at 1.2 cm / 8 points (the
        # baseline detector's), the cloud built in the call
        _, _, bg0 = ref.preprocess_disparity(*args)
        k = bg0.shape[0] // mask.shape[0]
        fg = np.repeat(np.repeat(mask != 0, k, axis=0), k, axis=1) & (bg0 > 0)
        depth_fg = np.where(fg, sc.depth_m, 0.0).astype(np.float32)

        def dbscan():
            P = depth_cloud(depth_fg, sc.K)
            pcd = open3d.geometry.PointCloud(open3d.utility.Vector3dVector(P))
            return np.asarray(pcd.cluster_dbscan(0.012, 8))

        peers["open3d"] = dbscan
        n_o3d = int(dbscan().max(initial=-1)) + 1
        note += (
            f"; open3d: cluster_dbscan of the {int(fg.sum())} foreground points, {n_o3d} clusters"
        )
    if cv2 is not None:
        peer_labels, peer_n = peer()
        assert peer_n == n and np.array_equal(peer_labels, labels), "peer disagrees with C++"
    return Case(
        cpp=cpp,
        reference=reference,
        peer=peer if cv2 is not None else None,
        peers=peers,
        note=f"{n} regions; peer: numpy + cv2.connectedComponentsWithStats; {note}",
        input_bytes=sc.depth_m.nbytes + mask.nbytes,
    )


@entry("object_frames_5x2000")
def _object_frames() -> Case:
    """object_frames on 5 regions of 2000 points each (visible faces of boxes, 1 mm noise,
    3 % outliers)."""
    from camproj.reference import cloud as ref

    sc = ref.make_table_scene(n_holes=0)
    rng = np.random.default_rng(0)
    boxes = [
        ref.SceneBox(-0.20, 0.05, 0.3, (0.16, 0.08, 0.03)),
        ref.SceneBox(-0.05, -0.12, -0.5, (0.10, 0.06, 0.08)),
        ref.SceneBox(0.10, 0.10, 1.0, (0.12, 0.05, 0.05)),
        ref.SceneBox(0.20, -0.10, 0.0, (0.07, 0.07, 0.10)),
        ref.SceneBox(0.02, 0.15, -1.2, (0.20, 0.10, 0.02)),
    ]
    chunks = []
    for box in boxes:
        # points on the top face and the face toward -y of the box frame, in the camera frame
        L, Wd, Hh = box.size
        m = 2000
        top = rng.uniform([-L / 2, -Wd / 2, Hh], [L / 2, Wd / 2, Hh], (m, 3))
        front = rng.uniform([-L / 2, -Wd / 2, 0], [L / 2, -Wd / 2, Hh], (m, 3))
        p = np.where(rng.random((m, 1)) < 0.7, top, front)
        c, s = np.cos(box.yaw), np.sin(box.yaw)
        Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        p_t = p @ Rz.T + [box.x, box.y, 0.0]
        p_c = p_t @ sc.T_w_table[:3, :3].T + sc.T_w_table[:3, 3]
        p_c += rng.normal(0, 0.001, p_c.shape)
        out = rng.random(m) < 0.03
        p_c[out] += rng.normal(0, 0.08, (int(out.sum()), 3))
        chunks.append(p_c.astype(np.float32))
    points = np.ascontiguousarray(np.concatenate(chunks))
    offsets = np.arange(0, 2000 * 6, 2000, dtype=np.int64)
    plane = sc.plane
    peers = {}
    if open3d is not None:
        # Open3D's oriented bounding box per region (PCA of the hull, robust): the frame a
        # user would take; without the Mahalanobis outlier step ours has
        def boxes():
            return [
                open3d.geometry.PointCloud(
                    open3d.utility.Vector3dVector(c.astype(np.float64))
                ).get_oriented_bounding_box(robust=True)
                for c in chunks
            ]

        peers["open3d"] = boxes
    return Case(
        cpp=lambda: _core.object_frames(points, offsets, plane),
        reference=lambda: ref.object_frames(points, offsets, plane),
        peer=None,  # OpenCV has no Mahalanobis / PCA object-frame kernel (cv2.PCACompute
        # would cover one step of six); the twin is the numpy-only version
        peers=peers,
        note="no OpenCV equivalent; open3d: get_oriented_bounding_box(robust) per region",
    )


@entry("region_points_640x480")
def _region_points() -> Case:
    """region_points of the labelled regions of the 640x480 scene."""
    ref, sc, mask = _scene()
    _, _, bg = _core.preprocess_disparity(sc.depth_m, sc.K, sc.plane, sc.T_w_table)
    labels, n = _core.segment_regions(mask, bg)
    points, _ = _core.region_points(sc.depth_m, sc.K, labels, n)
    return Case(
        cpp=lambda: _core.region_points(sc.depth_m, sc.K, labels, n),
        reference=lambda: ref.region_points(sc.depth_m, sc.K, labels, n),
        peer=None,  # no OpenCV equivalent (cv2.rgbd is contrib-only)
        note=f"{n} regions, {len(points)} points; peer null",
        input_bytes=sc.depth_m.nbytes + labels.nbytes,
    )
