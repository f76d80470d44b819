"""Point-cloud kernels of perception: C++ core vs numpy twin, properties, and bad input.

Seed §3.2 (table plane π), §3.3 (table and background removal of the disparity map;
histogram maximum; range threshold; segments larger than a threshold), §3.4 (Mahalanobis
outlier removal, PCA axes, p_π, x_πi, Eq. (2) for w, w′ = N_π × w).

The scenes are analytic (camproj.reference.cloud.make_table_scene): a 640x480 camera 0.9 m
from the table-frame origin, its optical axis 35° below the table plane, a flat box (yaw
25°), a taller box, a cylinder, a tiny box (under 150 px), a clutter box outside the
workspace, a wall behind the table, random holes and NaN pixels.
"""

from __future__ import annotations

import numpy as np
import pytest

from camproj import _core
from camproj.reference import cloud as ref

IMPLS = {
    "cpp": (
        _core.preprocess_disparity,
        _core.segment_regions,
        _core.region_points,
        _core.object_frames,
    ),
    "ref": (
        ref.preprocess_disparity,
        ref.segment_regions,
        ref.region_points,
        ref.object_frames,
    ),
}
impl_params = pytest.mark.parametrize("impl", list(IMPLS), ids=list(IMPLS))
BOX_A, BOX_B, CYL, TINY, CLUTTER = range(5)  # indices of ref.default_objects()
WS_X, WS_Y, MAX_H = (-0.30, 0.30), (-0.22, 0.22), 0.35


def scene_args(sc):
    return sc.depth_m, sc.K, sc.plane, sc.T_w_table


def heights(sc) -> np.ndarray:
    """Exact height above the table of each pixel's hit point (NaN where nothing)."""
    return sc.points_c @ sc.plane[:3] + sc.plane[3]


def saliency(sc, k: int = 4) -> np.ndarray:
    return ref.coarse_saliency(sc.ids, [sc.object_id(i) for i in range(len(sc.objects))], k)


@pytest.fixture(scope="module")
def scene():
    return ref.make_table_scene()


@pytest.fixture(scope="module")
def scene_vertical_wall():
    return ref.make_table_scene(wall_facing_camera=False, seed=1)


@pytest.fixture(scope="module")
def pipeline(scene):
    """The C++ pipeline on the default scene: maps, labels, points, frames."""
    raw, tab, bg = _core.preprocess_disparity(*scene_args(scene))
    labels, n = _core.segment_regions(saliency(scene), bg)
    points, offsets = _core.region_points(scene.depth_m, scene.K, labels, n)
    frames = _core.object_frames(points, offsets, scene.plane)
    return dict(
        raw=raw, tab=tab, bg=bg, labels=labels, n=n, points=points, offsets=offsets, frames=frames
    )


def label_of(sc, labels: np.ndarray, index: int) -> int:
    """The label covering most of object ``index``'s pixels (0 if none)."""
    return int(np.bincount(labels[sc.ids == sc.object_id(index)], minlength=1).argmax())


def table_to_camera(sc, v: np.ndarray) -> np.ndarray:
    return sc.T_w_table[:3, :3] @ np.asarray(v, float)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


# ---------------------------------------------------------------------------------------
# (1) C++ equals the twin


PREPROCESS_KWARGS = [
    {},
    {"table_margin_m": 0.02, "histogram_bins": 16},
    {"workspace_x_m": (-0.5, 0.5), "workspace_y_m": [-0.3, 0.4], "max_height_m": 0.08},
    {"histogram_bins": 1},
    {"table_margin_m": 0.0, "histogram_bins": 1000},
]


@pytest.mark.parametrize("kw", PREPROCESS_KWARGS)
@pytest.mark.parametrize("which", ["facing", "vertical"])
def test_preprocess_equals_twin(scene, scene_vertical_wall, which, kw):
    sc = scene if which == "facing" else scene_vertical_wall
    cpp = _core.preprocess_disparity(*scene_args(sc), **kw)
    twin = ref.preprocess_disparity(*scene_args(sc), **kw)
    for a, b in zip(cpp, twin):
        assert a.dtype == np.float32 and a.shape == sc.depth_m.shape
        np.testing.assert_array_equal(a == 0, b == 0)
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=0)
    assert np.array_equal(cpp[2], twin[2])  # in fact bit-identical


def test_preprocess_disparity_is_inverse_depth(scene, pipeline):
    z = scene.depth_m
    valid = np.isfinite(z) & (z > 0)
    np.testing.assert_allclose(pipeline["raw"][valid], 1.0 / z[valid], rtol=1e-6)
    assert np.all(pipeline["raw"][~valid] == 0)


def random_blobs(rng, H: int, W: int, density: float) -> np.ndarray:
    """A float32 disparity of random blobs and specks (0 elsewhere)."""
    field = rng.random((H // 4 + 1, W // 4 + 1))
    blobs = np.kron(field, np.ones((4, 4)))[:H, :W] < density
    specks = rng.random((H, W)) < 0.05
    return np.where(blobs ^ specks, rng.uniform(0.5, 2.0, (H, W)), 0).astype(np.float32)


@pytest.mark.parametrize("k", [1, 2, 4])
@pytest.mark.parametrize("min_area", [0, 1, 5, 150])
def test_segment_equals_twin_random(k, min_area):
    rng = np.random.default_rng(10 * k + min_area)
    H, W = 96, 128
    disp = random_blobs(rng, H, W, 0.35)
    mask = (rng.random((H // k, W // k)) < 0.8).astype(np.uint8) * 7
    lc, nc = _core.segment_regions(mask, disp, min_area_px=min_area)
    lr, nr = ref.segment_regions(mask, disp, min_area_px=min_area)
    assert lc.dtype == np.int32 and lc.shape == (H, W)
    assert nc == nr
    np.testing.assert_array_equal(lc, lr)
    if nc:  # 1..n, each present, numbered in raster order of the first pixel
        assert set(np.unique(lc)) - {0} == set(range(1, nc + 1))
        firsts = [np.flatnonzero(lc.ravel() == i)[0] for i in range(1, nc + 1)]
        assert firsts == sorted(firsts)


def test_segment_equals_twin_scene(scene, pipeline):
    labels, n = ref.segment_regions(saliency(scene), pipeline["bg"])
    assert n == pipeline["n"] == 3
    np.testing.assert_array_equal(labels, pipeline["labels"])
    for k in (1, 2, 8):
        m = saliency(scene, k)
        assert np.array_equal(
            _core.segment_regions(m, pipeline["bg"])[0], ref.segment_regions(m, pipeline["bg"])[0]
        )


def test_segment_raster_order_not_opencv_order():
    """A component whose first pixel is on row 0 comes before one starting at row 1, column
    0 (OpenCV's block-based labelling would number the latter first)."""
    disp = np.zeros((8, 12), np.float32)
    disp[1:4, 0:2] = 1.0  # first pixel (1, 0)
    disp[0:3, 8:10] = 1.0  # first pixel (0, 8)
    mask = np.ones((8, 12), np.uint8)
    for seg in (_core.segment_regions, ref.segment_regions):
        labels, n = seg(mask, disp, min_area_px=1)
        assert n == 2
        assert labels[0, 8] == 1 and labels[1, 0] == 2


def test_region_points_equals_twin(scene, pipeline):
    pc, oc = pipeline["points"], pipeline["offsets"]
    pr, orr = ref.region_points(scene.depth_m, scene.K, pipeline["labels"], pipeline["n"])
    assert pc.dtype == np.float32 and pc.shape[1] == 3 and oc.dtype == np.int64
    np.testing.assert_array_equal(oc, orr)
    np.testing.assert_array_equal(pc, pr)
    assert oc[0] == 0 and oc[-1] == len(pc) and np.all(np.diff(oc) > 0)


def test_region_points_are_the_labelled_pixels(scene, pipeline):
    labels, pts, off = pipeline["labels"], pipeline["points"], pipeline["offsets"]
    z = scene.depth_m
    valid = np.isfinite(z) & (z > 0)
    for i in range(1, pipeline["n"] + 1):
        v, u = np.nonzero((labels == i) & valid)  # raster order
        P = pts[off[i - 1] : off[i]]
        assert len(P) == len(v)
        np.testing.assert_allclose(P[:, 2], z[v, u], rtol=0)
        np.testing.assert_allclose(P[:, 0], z[v, u] * (u - scene.K[0, 2]) / scene.K[0, 0], 1e-6)
        np.testing.assert_allclose(P[:, 1], z[v, u] * (v - scene.K[1, 2]) / scene.K[1, 1], 1e-6)


def test_region_points_random_labels():
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.5, 2.0, (37, 53)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = 0
    depth[rng.random(depth.shape) < 0.02] = np.inf
    labels = rng.integers(0, 6, depth.shape).astype(np.int32)
    K = np.array([[50.0, 0, 26.0], [0, 55.0, 18.5], [0, 0, 1]])
    for n in (5, 7):
        pc, oc = _core.region_points(depth, K, labels, n)
        pr, orr = ref.region_points(depth, K, labels, n)
        np.testing.assert_array_equal(oc, orr)
        np.testing.assert_array_equal(pc, pr)
    assert np.all(np.diff(oc) >= 0) and oc[-1] == len(pc)
    assert oc[6] == oc[7]  # label 6, 7 are empty


def assert_frames_equal(fc: dict, fr: dict) -> None:
    assert set(fc) == set(fr) == set(ref.FRAME_KEYS)
    np.testing.assert_array_equal(fc["valid"], fr["valid"])
    np.testing.assert_array_equal(fc["inliers"], fr["inliers"])
    assert fc["valid"].dtype == bool and fc["inliers"].dtype == np.int64
    for key in ("axes", "mean", "p_pi", "x_pi1", "x_pi2", "w", "w_prime"):
        np.testing.assert_allclose(fc[key], fr[key], rtol=0, atol=1e-4, err_msg=key)
    for key in ("eigenvalues", "extent_m"):
        np.testing.assert_allclose(fc[key], fr[key], rtol=1e-6, atol=1e-9, err_msg=key)


def test_object_frames_equals_twin(scene, pipeline):
    fr = ref.object_frames(pipeline["points"], pipeline["offsets"], scene.plane)
    assert_frames_equal(pipeline["frames"], fr)
    n = pipeline["n"]
    assert pipeline["frames"]["axes"].shape == (n, 3, 3)
    for key in ("mean", "eigenvalues", "p_pi", "x_pi1", "x_pi2", "w", "w_prime", "extent_m"):
        assert pipeline["frames"][key].shape == (n, 3)


@pytest.mark.parametrize("T, min_points", [(2.5, 30), (1.5, 30), (4.0, 1), (2.5, 5000)])
def test_object_frames_equals_twin_keywords(scene, pipeline, T, min_points):
    args = (pipeline["points"], pipeline["offsets"], scene.plane)
    kw = dict(mahalanobis_T=T, min_points=min_points)
    assert_frames_equal(_core.object_frames(*args, **kw), ref.object_frames(*args, **kw))


def test_object_frames_equals_twin_noisy():
    """Noisy random regions (1 mm noise, 5 % far outliers), an empty and a tiny one."""
    rng = np.random.default_rng(7)
    sc = ref.make_table_scene(n_holes=0)
    chunks, offsets = [], [0]
    for i, m in enumerate([800, 0, 10, 2000, 35]):
        c = table_to_camera(sc, [0.1 * i - 0.2, 0.05 * i - 0.1, 0.03]) + sc.T_w_table[:3, 3]
        p = c + rng.normal(0, [0.05, 0.02, 0.01], (m, 3)) @ sc.T_w_table[:3, :3].T
        out = rng.random(m) < 0.05
        p[out] += rng.normal(0, 0.1, (int(out.sum()), 3))
        chunks.append(p.astype(np.float32))
        offsets.append(offsets[-1] + m)
    pts = np.concatenate(chunks)
    off = np.array(offsets, np.int64)
    fc = _core.object_frames(pts, off, sc.plane)
    assert_frames_equal(fc, ref.object_frames(pts, off, sc.plane))
    assert list(fc["valid"]) == [True, False, False, True, True]
    assert fc["inliers"][1] == 0 and 0 < fc["inliers"][2] < 30
    for key in ("mean", "axes", "w", "extent_m", "eigenvalues"):
        assert np.all(fc[key][1:3] == 0)


# ---------------------------------------------------------------------------------------
# (2) Properties: pre-processing (seed §3.3)


def test_table_points_removed(scene, pipeline):
    table = (scene.ids == ref.ID_TABLE) & (pipeline["raw"] > 0)
    assert table.sum() > 100_000
    assert np.all(pipeline["tab"][table] == 0)
    assert np.all(pipeline["bg"][table] == 0)


def test_objects_kept(scene, pipeline):
    h = heights(scene)
    for i in (BOX_A, BOX_B, CYL):
        obj = (scene.ids == scene.object_id(i)) & (pipeline["raw"] > 0)
        above = obj & (h > 0.0105)  # clear of the table margin (1 cm) by float rounding
        assert above.sum() > 0.8 * obj.sum()
        assert np.all(pipeline["bg"][above] == pipeline["raw"][above])
        low = obj & (h < 0.0095)
        assert np.all(pipeline["tab"][low] == 0)


def test_wall_removed_by_histogram_rule(scene, pipeline):
    tab = pipeline["tab"]
    dmin = ref.workspace_min_disparity(scene.T_w_table, WS_X, WS_Y, MAX_H)
    cut = ref.histogram_background_cut(tab, dmin, 128)
    wall = (scene.ids == ref.ID_WALL) & (tab > 0)
    assert wall.sum() > 50_000  # the wall survives the table rule
    assert cut.applied and cut.peak_upper_edge < dmin
    assert np.all(tab[wall] <= cut.peak_upper_edge)  # (a) takes all of it
    objects = np.isin(scene.ids, [scene.object_id(i) for i in (BOX_A, BOX_B, CYL)]) & (tab > 0)
    assert np.all(tab[objects] > cut.peak_upper_edge)
    assert np.all(pipeline["bg"][scene.ids == ref.ID_WALL] == 0)


def test_vertical_wall_histogram_then_workspace(scene_vertical_wall):
    """A vertical wall spreads over many bins: (a) takes those up to the peak bin, (b) the
    rest (the part of the wall nearer than the peak)."""
    sc = scene_vertical_wall
    _, tab, bg = _core.preprocess_disparity(*scene_args(sc))
    dmin = ref.workspace_min_disparity(sc.T_w_table, WS_X, WS_Y, MAX_H)
    cut = ref.histogram_background_cut(tab, dmin, 128)
    wall = (sc.ids == ref.ID_WALL) & (tab > 0)
    assert cut.applied
    assert np.any(tab[wall] <= cut.peak_upper_edge) and np.any(tab[wall] > cut.peak_upper_edge)
    assert np.all(bg[sc.ids == ref.ID_WALL] == 0)


def test_far_clutter_removed_by_workspace_rule(scene, pipeline):
    tab, bg = pipeline["tab"], pipeline["bg"]
    dmin = ref.workspace_min_disparity(scene.T_w_table, WS_X, WS_Y, MAX_H)
    cut = ref.histogram_background_cut(tab, dmin, 128)
    clutter = (scene.ids == scene.object_id(CLUTTER)) & (tab > 0)
    assert clutter.sum() > 500
    assert np.all(tab[clutter] > cut.peak_upper_edge)  # not the histogram rule
    assert np.all(bg[clutter] == 0)  # the workspace rule
    # a wider workspace keeps it
    _, _, bg_wide = _core.preprocess_disparity(*scene_args(scene), workspace_x_m=(-0.6, 0.6))
    assert np.all(bg_wide[clutter] > 0)


def test_workspace_height_limit():
    tall = ref.SceneCylinder(0.0, 0.0, 0.03, 0.5)
    sc = ref.make_table_scene(objects=[tall], n_holes=0)
    _, tab, bg = _core.preprocess_disparity(*scene_args(sc))
    h = heights(sc)
    obj = (sc.ids == sc.object_id(0)) & (tab > 0)
    assert np.all(bg[obj & (h > MAX_H + 1e-4)] == 0)
    assert np.all(bg[obj & (h < MAX_H - 1e-4)] > 0)
    assert np.any(obj & (h > MAX_H + 1e-4)) and np.any(obj & (h < MAX_H - 1e-4))


def test_no_background_peak_beyond_workspace_keeps_everything():
    """Without a wall the peak lies among the objects: rule (a) removes nothing."""
    sc = ref.make_table_scene(wall_y_m=3.0, n_holes=0)  # the wall leaves the image
    _, tab, bg = _core.preprocess_disparity(*scene_args(sc))
    dmin = ref.workspace_min_disparity(sc.T_w_table, WS_X, WS_Y, MAX_H)
    cut = ref.histogram_background_cut(tab, dmin, 128)
    assert not cut.applied
    twin = ref.preprocess_disparity(*scene_args(sc))
    assert np.array_equal(bg, twin[2])


# ---------------------------------------------------------------------------------------
# (2) Properties: segmentation and points


def test_regions_are_the_objects(scene, pipeline):
    labels = pipeline["labels"]
    seen = {label_of(scene, labels, i) for i in (BOX_A, BOX_B, CYL)}
    assert seen == {1, 2, 3}
    for i in (BOX_A, BOX_B, CYL):  # each region is one object
        region = labels == label_of(scene, labels, i)
        assert np.all(scene.ids[region] == scene.object_id(i))


def test_holes_never_create_regions(scene, pipeline):
    z = scene.depth_m
    invalid = ~(np.isfinite(z) & (z > 0))
    assert invalid.sum() > 200
    assert np.all(pipeline["labels"][invalid] == 0)
    # a salient area made only of holes gives no region
    depth = scene.depth_m.copy()
    depth[100:200, 100:300] = 0
    _, _, bg = _core.preprocess_disparity(depth, scene.K, scene.plane, scene.T_w_table)
    mask = np.zeros((120, 160), np.uint8)
    mask[25:50, 25:75] = 1
    for seg in (_core.segment_regions, ref.segment_regions):
        labels, n = seg(mask, bg)
        assert n == 0 and not labels.any()


def test_small_regions_dropped(scene, pipeline):
    tiny = scene.ids == scene.object_id(TINY)
    bg = pipeline["bg"]
    assert 0 < (tiny & (bg > 0)).sum() < 150
    assert np.all(pipeline["labels"][tiny] == 0)
    labels, n = _core.segment_regions(saliency(scene), bg, min_area_px=10)
    assert n == pipeline["n"] + 1 and np.all(labels[tiny & (bg > 0)] > 0)
    # blobs of 100 and 200 px against the default 150
    disp = np.zeros((60, 80), np.float32)
    disp[5:15, 5:15] = 1.0
    disp[30:50, 40:50] = 1.0
    for seg in (_core.segment_regions, ref.segment_regions):
        labels, n = seg(np.ones((30, 40), np.uint8), disp)
        assert n == 1 and labels[40, 45] == 1 and labels[10, 10] == 0


def test_saliency_mask_gates_regions(scene, pipeline):
    mask = saliency(scene)
    up = np.kron(mask != 0, np.ones((4, 4), bool))
    assert np.all(pipeline["labels"][~up] == 0)
    labels, n = _core.segment_regions(np.zeros_like(mask), pipeline["bg"])
    assert n == 0 and not labels.any()


# ---------------------------------------------------------------------------------------
# (2) Properties: object frames (seed §3.4)


def box_axes(sc, box):
    """Long and short in-plane axes of a SceneBox, in the camera frame."""
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    return table_to_camera(sc, [c, s, 0.0]), table_to_camera(sc, [-s, c, 0.0])


def test_frames_are_right_handed_and_consistent(scene, pipeline):
    f = pipeline["frames"]
    N = scene.plane[:3]
    assert np.all(f["valid"])
    for i in range(pipeline["n"]):
        A = f["axes"][i]
        np.testing.assert_allclose(A.T @ A, np.eye(3), atol=1e-9)
        assert np.linalg.det(A) > 0.999
        x1, x2, x3 = A.T
        assert x3 @ N > 0 and x1 @ (-f["mean"][i]) >= 0
        assert f["eigenvalues"][i, 0] >= f["eigenvalues"][i, 1]
        assert abs(f["p_pi"][i] @ N + scene.plane[3]) < 1e-9  # on the plane
        for key in ("x_pi1", "x_pi2", "w", "w_prime"):
            assert abs(np.linalg.norm(f[key][i]) - 1) < 1e-9 and abs(f[key][i] @ N) < 1e-9
        assert f["x_pi1"][i] @ (-f["p_pi"][i]) >= 0 and f["x_pi2"][i] @ (-f["p_pi"][i]) >= 0
        np.testing.assert_allclose(f["w_prime"][i], np.cross(N, f["w"][i]), atol=1e-12)
        assert any(np.allclose(f["w"][i], f[k][i]) for k in ("x_pi1", "x_pi2"))
        np.testing.assert_allclose(
            f["x_pi1"][i], ref_xpi(x1, N, f["p_pi"][i]), atol=1e-12, err_msg="x_pi1"
        )


def ref_xpi(x: np.ndarray, N: np.ndarray, p_pi: np.ndarray) -> np.ndarray:
    v = np.cross(N, np.cross(x, N))
    v /= np.linalg.norm(v)
    return -v if v @ p_pi > 0 else v


def test_box_frame_of_known_yaw(scene, pipeline):
    """The flat box of yaw 25°: x1 along its long side (3°), x3 along N_π (5°, the visible
    front face tilts the PCA a little), p_π within 1 cm of the visible surface's mean
    projected on the plane, w its camera-facing short side."""
    f, labels = pipeline["frames"], pipeline["labels"]
    box = scene.objects[BOX_A]
    i = label_of(scene, labels, BOX_A) - 1
    N, d = scene.plane[:3], scene.plane[3]
    long_c, short_c = box_axes(scene, box)
    x1, x2, x3 = f["axes"][i].T
    assert min(angle_deg(x1, long_c), angle_deg(-x1, long_c)) < 3.0
    assert angle_deg(x3, N) < 5.0
    visible = scene.points_c[scene.ids == scene.object_id(BOX_A)]
    truth = visible.mean(axis=0)
    truth = truth - (truth @ N + d) * N
    assert np.linalg.norm(f["p_pi"][i] - truth) < 0.01
    # the camera-facing side: the short axis pointing from the box toward the camera
    toward = -f["p_pi"][i] + (N @ f["p_pi"][i]) * N
    facing = short_c if short_c @ toward > 0 else -short_c
    assert angle_deg(f["w"][i], facing) < 3.0
    assert f["w"][i] @ toward > 0
    # extents: the box's length and width (of the visible, inlier part), its height
    L, Wd, Hh = box.size
    assert 0.8 * L < f["extent_m"][i, 0] <= L + 0.005
    assert abs(f["extent_m"][i, 2] - Hh) < 0.003


def test_taller_box_and_cylinder_frames(scene, pipeline):
    f, labels = pipeline["frames"], pipeline["labels"]
    N = scene.plane[:3]
    for index in (BOX_B, CYL):
        i = label_of(scene, labels, index) - 1
        ob = scene.objects[index]
        height = ob.size[2] if isinstance(ob, ref.SceneBox) else ob.height
        assert abs(f["extent_m"][i, 2] - height) < 0.005
        assert f["w"][i] @ (-f["p_pi"][i]) > 0  # toward the camera
        assert abs(f["x_pi1"][i] @ N) < 1e-9


@pytest.mark.parametrize("index", [BOX_A, BOX_B, CYL])
def test_mahalanobis_removes_an_outlier_cluster(scene, pipeline, index):
    """100 points floating 25 cm above a region (2-4 % of it) are all dropped by the
    Mahalanobis step: the inliers' height and mean are those of the clean region."""
    i = label_of(scene, pipeline["labels"], index) - 1
    off = pipeline["offsets"]
    clean = pipeline["points"][off[i] : off[i + 1]]
    N = scene.plane[:3]
    rng = np.random.default_rng(5)
    cluster = clean.mean(axis=0) + 0.25 * N + rng.normal(0, 0.005, (100, 3))
    dirty = np.concatenate([clean, cluster.astype(np.float32)])
    both = np.concatenate([clean, dirty])
    offsets = np.array([0, len(clean), len(clean) + len(dirty)], np.int64)
    assert np.linalg.norm(dirty.mean(axis=0) - clean.mean(axis=0)) > 0.004
    fc = _core.object_frames(both, offsets, scene.plane)
    assert_frames_equal(fc, ref.object_frames(both, offsets, scene.plane))
    assert fc["inliers"][1] <= len(clean)
    assert abs(fc["extent_m"][1, 2] - fc["extent_m"][0, 2]) < 1e-6  # no point of the cluster
    if index == BOX_A:  # the cluster widens the covariance along N: the flat box's front
        # face, outlying before, rejoins the inliers
        assert fc["inliers"][1] > fc["inliers"][0]
        assert np.linalg.norm(fc["mean"][1] - fc["mean"][0]) < 0.004
    else:
        assert np.linalg.norm(fc["mean"][1] - fc["mean"][0]) < 0.0015


def test_mahalanobis_flat_region_regularised():
    """A perfectly flat region (singular covariance) and a single repeated point."""
    rng = np.random.default_rng(2)
    plane = np.array([0.0, 0.0, -1.0, 1.0])  # table z = 1 m ahead, normal toward the camera
    flat = np.c_[rng.uniform(-0.1, 0.1, (500, 2)), np.full(500, 0.95)].astype(np.float32)
    same = np.tile(np.float32([0.0, 0.0, 0.9]), (40, 1))
    pts = np.concatenate([flat, same])
    off = np.array([0, 500, 540], np.int64)
    fc = _core.object_frames(pts, off, plane)
    fr = ref.object_frames(pts, off, plane)
    assert np.all(np.isfinite(fc["axes"])) and fc["inliers"][1] == 40
    assert_frames_equal(fc, fr)
    assert fc["inliers"][0] > 450
    np.testing.assert_allclose(fc["extent_m"][0, 2], 0.05, atol=1e-6)


# ---------------------------------------------------------------------------------------
# (3) Bad input: TypeError for a dtype, ValueError for the rest, never a crash


def _noncontig(a: np.ndarray) -> np.ndarray:
    b = np.repeat(a, 2, axis=-1)[..., ::2]
    assert not b.flags.c_contiguous
    return b


@pytest.fixture(scope="module")
def small():
    sc = ref.make_table_scene(width=64, height=48, f=52.5, n_holes=2)
    return sc


PRE_BAD_TYPE = [
    ("depth_m", lambda s: (s.depth_m.astype(np.float64), s.K, s.plane, s.T_w_table)),
    ("depth_m", lambda s: (s.depth_m.tolist(), s.K, s.plane, s.T_w_table)),
    ("K", lambda s: (s.depth_m, s.K.astype(np.float32), s.plane, s.T_w_table)),
    ("plane", lambda s: (s.depth_m, s.K, s.plane.astype(np.float32), s.T_w_table)),
    ("T_w_table", lambda s: (s.depth_m, s.K, s.plane, s.T_w_table.astype(np.int64))),
]


def _with(a: np.ndarray, index: tuple, value: float) -> np.ndarray:
    b = a.copy()
    b[index] = value
    return b


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


PRE_BAD_VALUE = [
    ("depth_m", lambda s: (s.depth_m[None], s.K, s.plane, s.T_w_table)),
    ("depth_m", lambda s: (_noncontig(s.depth_m), s.K, s.plane, s.T_w_table)),
    ("depth_m", lambda s: (np.zeros((0, 5), np.float32), s.K, s.plane, s.T_w_table)),
    ("K", lambda s: (s.depth_m, s.K[:2], s.plane, s.T_w_table)),
    ("K", lambda s: (s.depth_m, _with(s.K, (0, 0), 0.0), s.plane, s.T_w_table)),
    ("K", lambda s: (s.depth_m, _with(s.K, (0, 1), 1.0), s.plane, s.T_w_table)),
    ("K", lambda s: (s.depth_m, _with(s.K, (1, 2), np.nan), s.plane, s.T_w_table)),
    ("plane", lambda s: (s.depth_m, s.K, s.plane[:3].copy(), s.T_w_table)),
    ("plane", lambda s: (s.depth_m, s.K, s.plane * 2, s.T_w_table)),
    ("plane", lambda s: (s.depth_m, s.K, -s.plane, s.T_w_table)),
    ("plane", lambda s: (s.depth_m, s.K, _with(s.plane, (3,), np.nan), s.T_w_table)),
    ("T_w_table", lambda s: (s.depth_m, s.K, s.plane, s.T_w_table[:3].copy())),
    ("T_w_table", lambda s: (s.depth_m, s.K, s.plane, _with(s.T_w_table, (0, 0), 2.0))),
    ("T_w_table", lambda s: (s.depth_m, s.K, s.plane, _with(s.T_w_table, (3, 0), 1.0))),
    ("T_w_table", lambda s: (s.depth_m, s.K, s.plane, _with(s.T_w_table, (0, 3), np.inf))),
    ("T_w_table", lambda s: (s.depth_m, s.K, s.plane, s.T_w_table @ _rot_x(0.2))),
    ("T_w_table", lambda s: (s.depth_m, s.K, s.plane, _with(s.T_w_table, (2, 3), 2.0))),
]


@impl_params
@pytest.mark.parametrize("key, make", PRE_BAD_TYPE, ids=[k for k, _ in PRE_BAD_TYPE])
def test_preprocess_wrong_dtype_raises_type_error(impl, small, key, make):
    with pytest.raises(TypeError, match=key):
        IMPLS[impl][0](*make(small))


@impl_params
@pytest.mark.parametrize("key, make", PRE_BAD_VALUE, ids=[k for k, _ in PRE_BAD_VALUE])
def test_preprocess_bad_value_raises_value_error(impl, small, key, make):
    with pytest.raises(ValueError, match=key):
        IMPLS[impl][0](*make(small))


PRE_BAD_KW = [
    (ValueError, {"histogram_bins": 0}),
    (ValueError, {"histogram_bins": 1 << 21}),
    (TypeError, {"histogram_bins": 2.5}),
    (ValueError, {"table_margin_m": np.nan}),
    (ValueError, {"max_height_m": 0.005}),
    (ValueError, {"max_height_m": np.inf}),
    (ValueError, {"workspace_x_m": (0.3, -0.3)}),
    (ValueError, {"workspace_x_m": (-0.3, 0.0, 0.3)}),
    (TypeError, {"workspace_x_m": 0.3}),
    (ValueError, {"workspace_y_m": (np.nan, 0.2)}),
    (TypeError, {"workspace_y_m": ("a", "b")}),
]


@impl_params
@pytest.mark.parametrize("exc, kw", PRE_BAD_KW, ids=[next(iter(kw)) for _, kw in PRE_BAD_KW])
def test_preprocess_bad_keyword_raises(impl, small, exc, kw):
    with pytest.raises(exc):
        IMPLS[impl][0](*scene_args(small), **kw)


@impl_params
def test_preprocess_keyword_messages_name_the_keyword(impl, small):
    for kw in ({"histogram_bins": 0}, {"max_height_m": 0.0}, {"workspace_x_m": (1.0, 0.0)}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            IMPLS[impl][0](*scene_args(small), **kw)


SEG_BAD = [
    (TypeError, "saliency_mask", lambda d: (np.ones((12, 16), bool), d)),
    (TypeError, "saliency_mask", lambda d: (np.ones((12, 16), np.float32), d)),
    (TypeError, "disparity", lambda d: (np.ones((12, 16), np.uint8), d.astype(np.float64))),
    (ValueError, "saliency_mask", lambda d: (np.ones((10, 16), np.uint8), d)),
    (ValueError, "saliency_mask", lambda d: (np.ones((12, 8), np.uint8), d)),
    (ValueError, "saliency_mask", lambda d: (np.ones((0, 16), np.uint8), d)),
    (ValueError, "saliency_mask", lambda d: (np.ones((12, 16, 1), np.uint8), d)),
    (ValueError, "disparity", lambda d: (np.ones((12, 16), np.uint8), _noncontig(d))),
    (ValueError, "disparity", lambda d: (np.ones((12, 16), np.uint8), d.ravel())),
]


@impl_params
@pytest.mark.parametrize(
    "exc, key, make", SEG_BAD, ids=[f"{k}-{e.__name__}" for e, k, _ in SEG_BAD]
)
def test_segment_bad_input(impl, exc, key, make):
    disp = np.ones((48, 64), np.float32)
    with pytest.raises(exc, match=key):
        IMPLS[impl][1](*make(disp))


@impl_params
def test_segment_bad_min_area(impl):
    with pytest.raises(ValueError, match="min_area_px"):
        IMPLS[impl][1](np.ones((12, 16), np.uint8), np.ones((48, 64), np.float32), min_area_px=-1)
    with pytest.raises(TypeError):
        IMPLS[impl][1](np.ones((12, 16), np.uint8), np.ones((48, 64), np.float32), min_area_px=1.5)


def _labels(shape, value=1):
    return np.full(shape, value, np.int32)


RP_BAD = [
    (TypeError, "depth_m", lambda s: (s.depth_m.astype(np.float64), s.K, _labels((48, 64)), 1)),
    (TypeError, "labels", lambda s: (s.depth_m, s.K, _labels((48, 64)).astype(np.int64), 1)),
    (TypeError, "K", lambda s: (s.depth_m, s.K.astype(np.float32), _labels((48, 64)), 1)),
    (ValueError, "labels", lambda s: (s.depth_m, s.K, _labels((48, 63)), 1)),
    (ValueError, "labels", lambda s: (s.depth_m, s.K, _noncontig(_labels((48, 64))), 1)),
    (ValueError, "labels", lambda s: (s.depth_m, s.K, _labels((48, 64), 2), 1)),
    (ValueError, "labels", lambda s: (s.depth_m, s.K, _with(_labels((48, 64)), (3, 3), -1), 1)),
    (ValueError, "n", lambda s: (s.depth_m, s.K, _labels((48, 64)), -1)),
    (ValueError, "n", lambda s: (s.depth_m, s.K, _labels((48, 64)), 48 * 64 + 1)),
    (ValueError, "K", lambda s: (s.depth_m, _with(s.K, (1, 1), -1.0), _labels((48, 64)), 1)),
]


@impl_params
@pytest.mark.parametrize("exc, key, make", RP_BAD, ids=[f"{k}-{e.__name__}" for e, k, _ in RP_BAD])
def test_region_points_bad_input(impl, small, exc, key, make):
    with pytest.raises(exc, match=key):
        IMPLS[impl][2](*make(small))


def _pts(m=100):
    rng = np.random.default_rng(0)
    return (rng.normal(0, 0.02, (m, 3)) + [0, 0, 0.9]).astype(np.float32)


PLANE = np.array([0.0, 0.0, -1.0, 1.0])
OF_BAD = [
    (TypeError, "points", lambda: (_pts().astype(np.float64), np.array([0, 100]), PLANE)),
    (TypeError, "offsets", lambda: (_pts(), np.array([0, 100], np.int32), PLANE)),
    (TypeError, "offsets", lambda: (_pts(), [0, 100], PLANE)),
    (TypeError, "plane", lambda: (_pts(), np.array([0, 100]), PLANE.astype(np.float32))),
    (ValueError, "points", lambda: (_pts()[:, :2].copy(), np.array([0, 100]), PLANE)),
    (ValueError, "points", lambda: (_pts().T.copy().T, np.array([0, 100]), PLANE)),
    (ValueError, "offsets", lambda: (_pts(), np.array([], np.int64), PLANE)),
    (ValueError, "offsets", lambda: (_pts(), np.array([0, 60, 40, 100]), PLANE)),
    (ValueError, "offsets", lambda: (_pts(), np.array([0, 101]), PLANE)),
    (ValueError, "offsets", lambda: (_pts(), np.array([-1, 50]), PLANE)),
    (ValueError, "offsets", lambda: (_pts(), np.array([[0, 100]]), PLANE)),
    (ValueError, "plane", lambda: (_pts(), np.array([0, 100]), np.array([0.0, 0, -2, 1]))),
    (ValueError, "plane", lambda: (_pts(), np.array([0, 100]), np.array([0.0, 0, -1, -1]))),
    (ValueError, "plane", lambda: (_pts(), np.array([0, 100]), PLANE[:3].copy())),
    (ValueError, "points", lambda: (_with(_pts(), (5, 1), np.nan), np.array([0, 100]), PLANE)),
    (ValueError, "points", lambda: (_with(_pts(), (5, 2), np.inf), np.array([0, 100]), PLANE)),
]


@impl_params
@pytest.mark.parametrize("exc, key, make", OF_BAD, ids=[f"{k}-{e.__name__}" for e, k, _ in OF_BAD])
def test_object_frames_bad_input(impl, exc, key, make):
    with pytest.raises(exc, match=key):
        IMPLS[impl][3](*make())


@impl_params
@pytest.mark.parametrize(
    "kw, key",
    [
        ({"mahalanobis_T": 0.0}, "mahalanobis_T"),
        ({"mahalanobis_T": np.nan}, "mahalanobis_T"),
        ({"mahalanobis_T": -1.0}, "mahalanobis_T"),
        ({"min_points": 0}, "min_points"),
    ],
)
def test_object_frames_bad_keyword(impl, kw, key):
    with pytest.raises(ValueError, match=key):
        IMPLS[impl][3](_pts(), np.array([0, 100]), PLANE, **kw)


@impl_params
def test_object_frames_empty_and_no_regions(impl):
    f = IMPLS[impl][3](np.zeros((0, 3), np.float32), np.array([0], np.int64), PLANE)
    assert f["axes"].shape == (0, 3, 3) and f["valid"].shape == (0,)
    f = IMPLS[impl][3](_pts(), np.array([0, 0, 100, 100]), PLANE)
    assert list(f["valid"]) == [False, True, False]
    # a non-finite point outside every region is never read
    f = IMPLS[impl][3](_with(_pts(), (99, 0), np.nan), np.array([0, 50]), PLANE)
    assert f["valid"][0]


def test_outputs_are_fresh_arrays(scene, pipeline):
    """Results own their memory: a second call leaves the first one's arrays alone."""
    first = pipeline["bg"].copy()
    _core.preprocess_disparity(*scene_args(scene), histogram_bins=3)
    assert np.array_equal(first, pipeline["bg"])
