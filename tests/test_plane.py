"""The depth-only support plane (cpp/include/camproj/plane.hpp) against its numpy twin,
its accuracy on a synthetic table, the below-the-camera rule, and bad input."""

import numpy as np
import pytest

from camproj import _core
from camproj.reference import cloud as ref_cloud
from camproj.reference import plane as ref

KERNELS = [_core.fit_support_plane, ref.fit_support_plane]


def _angle_deg(a, b):
    return float(np.degrees(np.arccos(np.clip(abs(np.dot(a, b)), -1, 1))))


@pytest.mark.parametrize("seed, elevation", [(0, 35.0), (1, 20.0), (2, 55.0)])
def test_cpp_equals_the_twin_and_finds_the_table(seed, elevation):
    sc = ref_cloud.make_table_scene(elevation_deg=elevation, seed=seed)
    a = _core.fit_support_plane(sc.depth_m, sc.K, seed=seed)
    b = ref.fit_support_plane(sc.depth_m, sc.K, seed=seed)
    assert a["found"] and b["found"]
    assert a["hypothesis_inliers"] == b["hypothesis_inliers"]  # the same draws and scores
    assert abs(a["inliers"] - b["inliers"]) <= 2  # summation order only
    assert np.allclose(a["plane"], b["plane"], atol=1e-8)
    assert a["rms_m"] == pytest.approx(b["rms_m"], abs=1e-8)
    assert _angle_deg(a["plane"][:3], sc.plane[:3]) < 0.5
    assert abs(a["plane"][3] - sc.plane[3]) < 0.003
    assert a["plane"][3] > 0 and a["plane"][1] < 0  # toward the camera, below it


@pytest.mark.parametrize("seed", [0, 1])
def test_cpp_equals_the_twin_on_the_recorded_path_input(seed):
    """The depth-only path's input to the plane (defects, flying pixels removed, holes
    filled): the C++ refinement's four-lane sums (plane.hpp, issue #18) against the twin's
    pairwise numpy sums. Measured: planes 1e-11 apart, equal inlier counts, RMS 2e-10."""
    depth = _core.fill_surface_holes(_core.remove_flying_pixels(ref.defective_table_depth(seed)))
    K = ref_cloud.make_table_scene(seed=seed).K
    a, b = _core.fit_support_plane(depth, K), ref.fit_support_plane(depth, K)
    assert a["hypothesis_inliers"] == b["hypothesis_inliers"] > 3000
    assert abs(a["inliers"] - b["inliers"]) <= 2 and a["inliers"] > 200_000
    assert np.abs(a["plane"] - b["plane"]).max() < 1e-9
    assert a["rms_m"] == pytest.approx(b["rms_m"], abs=1e-8)


def test_the_row_kernels_give_the_same_fit():
    """CAMPROJ_PLANE_ISA=baseline forces the plain row kernel of the refinement (the
    default picks AVX2 where the CPU has it): the same bits (cpp/src/plane_rows.hpp)."""
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json; from camproj import _core; from camproj.reference import plane, cloud;"
        "d = plane.defective_table_depth(0); r = _core.fit_support_plane(d, "
        "cloud.make_table_scene().K); print(json.dumps([list(r['plane']), r['inliers'], "
        "r['rms_m']]))"
    )
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, env=dict(os.environ, CAMPROJ_PLANE_ISA=isa))
            for isa in ("baseline", "")]  # fmt: skip
    a, b = (json.loads(r.stdout) for r in runs)
    assert a == b and a[1] > 200_000


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_refinement_improves_on_the_ransac_hypothesis_in_noisy_depth(seed):
    sc = ref_cloud.make_table_scene(n_holes=0)
    noise = np.random.default_rng(seed).normal(0, 0.002, sc.depth_m.shape).astype(np.float32)
    depth = np.where(sc.depth_m > 0, sc.depth_m + noise, 0).astype(np.float32)
    raw = _core.fit_support_plane(depth, sc.K, refine_iterations=0)
    fit = _core.fit_support_plane(depth, sc.K)
    assert raw["inliers"] == 0 and fit["inliers"] > 100_000
    assert _angle_deg(fit["plane"][:3], sc.plane[:3]) < 0.1
    assert _angle_deg(fit["plane"][:3], sc.plane[:3]) < _angle_deg(raw["plane"][:3], sc.plane[:3])


def test_the_adaptive_stop_matches_its_formula():
    from camproj.reference.plane import adaptive_iterations

    assert adaptive_iterations(0.7, 0.999, 100) == 17  # log(0.001) / log(1 - 0.343) = 16.5
    assert adaptive_iterations(0.1, 0.999, 100) == 100  # capped
    assert adaptive_iterations(1.0, 0.999, 100) == 1
    assert adaptive_iterations(0.0, 0.999, 100) == 100


def _wall_and_floor():
    """A camera looking level at a wall 3 m away, the floor 0.5 m below it."""
    H, W, f = 480, 640, 525.0
    K = np.array([[f, 0, 319.5], [0, f, 239.5], [0, 0, 1.0]])
    b = (np.arange(H, dtype=np.float64) - 239.5) / f
    z_floor = np.where(b > 0, 0.5 / np.maximum(b, 1e-9), np.inf)
    depth = np.minimum(z_floor, 3.0)[:, None] * np.ones((1, W))
    return depth.astype(np.float32), K


@pytest.mark.parametrize("fit", KERNELS)
def test_the_support_is_the_plane_below_the_camera_not_a_larger_wall(fit):
    depth, K = _wall_and_floor()
    floor = fit(depth, K)
    assert floor["found"] and np.allclose(floor["plane"], [0, -1, 0, 0.5], atol=1e-3)
    anything = fit(depth, K, max_normal_y=1.0)  # without the rule the wall is larger
    assert np.allclose(anything["plane"], [0, 0, -1, 3.0], atol=1e-3)


@pytest.mark.parametrize("fit", KERNELS)
def test_no_plane_in_an_empty_depth_map(fit):
    res = fit(np.zeros((48, 64), np.float32), np.eye(3))
    assert not res["found"] and res["inliers"] == 0


@pytest.mark.parametrize("fit", KERNELS)
def test_bad_input_raises(fit):
    depth, K = _wall_and_floor()
    with pytest.raises(TypeError, match="depth_m"):
        fit(depth.astype(np.float64), K)
    with pytest.raises(TypeError, match="depth_m"):
        fit(depth.tolist(), K)
    with pytest.raises(ValueError, match="K"):
        fit(depth, K[:2])
    with pytest.raises(ValueError, match="depth_m"):
        fit(depth[:, ::2], K)  # not C-contiguous
    with pytest.raises(ValueError, match="stride_px"):
        fit(depth, K, stride_px=0)
    with pytest.raises(ValueError, match="inlier_m"):
        fit(depth, K, inlier_m=float("nan"))
    with pytest.raises(ValueError, match="K"):
        fit(depth, np.zeros((3, 3)))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("min_support", [0, 2, 5])
def test_flying_pixel_filter_equals_the_twin(seed, min_support):
    z = ref.defective_table_depth(seed)
    kw = dict(support_abs_m=0.006, support_rel=0.01, min_support=min_support)
    a = _core.remove_flying_pixels(z, **kw)
    b = ref.remove_flying_pixels(z, **kw)
    assert a.dtype == np.float32 and np.array_equal(a, b)  # bit for bit: same float32 ops
    dropped = np.count_nonzero(z > 0) - np.count_nonzero(a)
    if min_support == 0:  # every reading has >= 0 agreeing neighbours: none is dropped
        assert dropped == 0
    else:
        assert 0 < dropped < z.size // 20


@pytest.mark.parametrize("kernel", [_core.remove_flying_pixels, ref.remove_flying_pixels])
def test_flying_pixel_filter_rejects_bad_input(kernel):
    z = np.ones((8, 8), np.float32)
    with pytest.raises(TypeError, match="depth_m"):
        kernel(z.astype(np.float64))
    with pytest.raises(ValueError, match="depth_m"):
        kernel(np.ones((2, 8, 8), np.float32))
    with pytest.raises(ValueError, match="min_support"):
        kernel(z, min_support=9)
    with pytest.raises(ValueError, match="support_abs_m"):
        kernel(z, support_abs_m=float("nan"))
