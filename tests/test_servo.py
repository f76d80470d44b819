"""Control laws of the grasping stage (seed §2.3, §4): SIPVS and the ViSP IBVS / PBVS
baselines, C++ core vs numpy twin, closed loops in numpy kinematics, bad input.

The closed loops (camproj.reference.servo.simulate) integrate the camera with the twist
over dt = 50 ms (exact SE(3) exponential), λ = 0.5 /s; 4 coplanar points (a rectangle
seen 0.4–0.45 m away at the goal, 0.25–0.6 m along the runs), random start poses within
±15 cm per axis and 5–30° of the goal camera, 600 px focal length, 640x480 image.
"""

from __future__ import annotations

import numpy as np
import pytest

from camproj import _core
from camproj.reference import servo as ref

LAMBDA = 0.5


def random_inputs(rng: np.random.Generator):
    pts = rng.uniform(-0.4, 0.4, (4, 2))
    goal = rng.uniform(-0.4, 0.4, (4, 2))
    p = np.concatenate([rng.uniform(-0.15, 0.15, 3), rng.normal(size=3) * 0.3])
    z = rng.uniform(0.3, 0.6, 4)
    vp = rng.normal(size=6) * 0.05
    ds = rng.normal(size=(4, 2)) * 0.1
    return pts, goal, p, z, vp, ds


def cpp_law(name: str, z0_scale: float = 1.0, gains=None):
    """A closed-loop law for ref.simulate, through _core."""
    gains = gains or _core.SipvsGains(gain=LAMBDA)
    state = {"z": None}
    ibvs, pbvs = _core.IbvsVisp(LAMBDA), _core.PbvsVisp(LAMBDA)

    def law(pts, goal, p, z_true, v_prev, ds):
        if name == "sipvs":
            if state["z"] is None:
                state["z"] = z_true * z0_scale
            twist, state["z"] = _core.sipvs_step(pts, goal, p, state["z"], v_prev, ds, gains)
            return twist, state["z"]
        if name == "ibvs":
            return ibvs.step(pts, goal, z_true), z_true
        return pbvs.step(p), z_true

    return law


# -- C++ == twin ------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(20))
def test_sipvs_matches_twin(seed):
    rng = np.random.default_rng(seed)
    args = random_inputs(rng)
    g = _core.SipvsGains(
        gain=rng.uniform(0.1, 2),
        alpha_image=rng.uniform(0, 3),
        alpha_pose=rng.uniform(0.1, 3),
        depth_gain=rng.uniform(0, 1.5),
    )
    tw, z = _core.sipvs_step(*args, g)
    tw_r, z_r = ref.sipvs_step(*args, g)
    np.testing.assert_allclose(z, z_r, rtol=1e-12)
    np.testing.assert_allclose(tw, tw_r, rtol=1e-9, atol=1e-12)


def test_sipvs_alpha_pose_zero_uses_svd_pinv():
    args = random_inputs(np.random.default_rng(7))
    g = _core.SipvsGains(alpha_pose=0.0)
    tw, _ = _core.sipvs_step(*args, g)
    tw_r, _ = ref.sipvs_step(*args, g)
    np.testing.assert_allclose(tw, tw_r, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_ibvs_pbvs_visp_match_twin(seed):
    rng = np.random.default_rng(100 + seed)
    pts, goal, p, z, _, _ = random_inputs(rng)
    ibvs, pbvs = _core.IbvsVisp(LAMBDA), _core.PbvsVisp(LAMBDA)
    for _ in range(2):  # the vpServo objects are reused between calls
        np.testing.assert_allclose(
            ibvs.step(pts, goal, z), ref.ibvs_step(pts, goal, z, LAMBDA), rtol=1e-9, atol=1e-12
        )
        np.testing.assert_allclose(pbvs.step(p), ref.pbvs_step(p, LAMBDA), rtol=1e-9, atol=1e-12)
        pts, p = pts * 0.9, p * 0.9


def test_pbvs_closed_form_and_zero_rotation():
    p = np.array([0.1, -0.05, 0.02, 0.2, -0.1, 0.3])
    R = ref.rodrigues(p[3:])
    tw = _core.PbvsVisp(LAMBDA).step(p)
    np.testing.assert_allclose(tw[:3], -LAMBDA * R.T @ p[:3], atol=1e-12)
    np.testing.assert_allclose(tw[3:], -LAMBDA * p[3:], atol=1e-12)
    p0 = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(_core.PbvsVisp(LAMBDA).step(p0), -LAMBDA * p0, atol=1e-15)


def test_sipvs_zero_error_zero_twist():
    pts = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    tw, z = _core.sipvs_step(
        pts, pts.copy(), np.zeros(6), np.full(4, 0.4), np.zeros(6), np.zeros((4, 2))
    )
    np.testing.assert_array_equal(tw, np.zeros(6))
    np.testing.assert_array_equal(z, np.full(4, 0.4))  # no motion: no adaptation


def test_depth_adaptation_one_shot():
    """With γ = 1, tiny ε₀ and an exact image motion, one update recovers the depth."""
    rng = np.random.default_rng(3)
    pts = rng.uniform(-0.3, 0.3, (4, 2))
    z_true = rng.uniform(0.3, 0.6, 4)
    v = np.array([0.05, -0.03, 0.04, 0.1, -0.2, 0.05])
    ds = np.array([ref.point_interaction(x, y, zz) @ v for (x, y), zz in zip(pts, z_true)])
    g = _core.SipvsGains(depth_gain=1.0, depth_reg=1e-12)
    _, z = _core.sipvs_step(pts, pts, np.zeros(6), z_true * 2.0, v, ds, g)
    np.testing.assert_allclose(z, z_true, rtol=1e-6)
    g = _core.SipvsGains(depth_gain=1.0, depth_reg=1e-12, z_min=0.5, z_max=0.55)
    _, z = _core.sipvs_step(pts, pts, np.zeros(6), z_true * 2.0, v, ds, g)
    assert np.all((z >= 0.5 - 1e-12) & (z <= 0.55 + 1e-12))  # projection to [Z_min, Z_max]


# -- closed loops ------------------------------------------------------------------------


@pytest.mark.parametrize("z0_scale", [0.5, 2.0])
def test_sipvs_converges_wrong_depths_and_keeps_fov(z0_scale):
    T_star, X = ref.goal_scene()
    rng = np.random.default_rng(11)
    for _ in range(8):
        T0 = ref.random_start(rng, T_star, X)
        tr = ref.simulate(cpp_law("sipvs", z0_scale), T0, T_star, X, steps=400)
        assert tr.image_err_px[-1] < 0.5
        assert tr.t_err_m[-1] < 1e-3 and tr.r_err_deg[-1] < 0.1
        assert tr.in_fov.all()
        # the error decreases (both blocks), no overshoot far past the start
        assert tr.image_err_px.max() <= 1.05 * tr.image_err_px[0] + 1.0
        assert tr.t_err_m.max() <= 1.05 * tr.t_err_m[0] + 1e-3


def test_sipvs_depth_estimates_converge_while_moving():
    T_star, X = ref.goal_scene()
    T0 = ref.random_start(np.random.default_rng(5), T_star, X)
    tr = ref.simulate(cpp_law("sipvs", 2.0), T0, T_star, X, steps=60)
    rel = np.abs(tr.depths / tr.true_depths - 1)
    assert rel[0].max() > 0.5
    assert rel[30:].max() < 0.05


@pytest.mark.parametrize("name", ["ibvs", "pbvs"])
def test_baselines_converge(name):
    T_star, X = ref.goal_scene()
    rng = np.random.default_rng(12)
    for _ in range(6):
        T0 = ref.random_start(rng, T_star, X)
        tr = ref.simulate(cpp_law(name), T0, T_star, X, steps=400)
        assert tr.image_err_px[-1] < 0.5
        assert tr.t_err_m[-1] < 1e-3 and tr.r_err_deg[-1] < 0.1


def test_sipvs_keeps_fov_large_pattern():
    """A pattern filling most of the image (corners ~60 px from the borders at the goal):
    SIPVS keeps every point in the 640x480 image on every run."""
    T_star, X = ref.goal_scene()
    X = X * 2.5
    rng = np.random.default_rng(21)
    for _ in range(10):
        T0 = ref.random_start(rng, T_star, X)
        tr = ref.simulate(cpp_law("sipvs", 0.5), T0, T_star, X, steps=300)
        assert tr.in_fov.all()
        assert tr.image_err_px[-1] < 0.5


def test_sipvs_with_image_noise():
    """0.5 px image noise and a pose error as noisy (0.5 mm, 0.05°): small residual."""
    T_star, X = ref.goal_scene()
    rng = np.random.default_rng(31)
    for _ in range(4):
        T0 = ref.random_start(rng, T_star, X)
        tr = ref.simulate(
            cpp_law("sipvs", 2.0),
            T0,
            T_star,
            X,
            steps=400,
            noise_px=0.5,
            noise_pose=(5e-4, np.deg2rad(0.05)),
            rng=rng,
        )
        tail = slice(300, None)
        assert np.median(tr.image_err_px[tail]) < 1.0
        assert np.median(tr.t_err_m[tail]) < 2e-3
        assert np.median(tr.r_err_deg[tail]) < 0.2
        assert tr.in_fov.all()


# -- bad input -------------------------------------------------------------------------


def good_args():
    return list(random_inputs(np.random.default_rng(0)))


@pytest.mark.parametrize("impl", ["cpp", "ref"])
@pytest.mark.parametrize(
    "index,bad,exc",
    [
        (0, [[0.0, 0.0]] * 4, TypeError),  # a list
        (0, np.zeros((4, 2), np.float32), TypeError),
        (0, np.zeros((3, 2)), ValueError),
        (1, np.zeros(8), ValueError),
        (2, np.zeros(5), ValueError),
        (3, np.array([0.4, 0.4, -0.1, 0.4]), ValueError),
        (3, np.array([0.4, np.nan, 0.4, 0.4]), ValueError),
        (4, np.full(6, np.inf), ValueError),
        (5, np.zeros((4, 3)), ValueError),
    ],
)
def test_sipvs_bad_input(impl, index, bad, exc):
    fn = _core.sipvs_step if impl == "cpp" else ref.sipvs_step
    args = good_args()
    args[index] = bad
    with pytest.raises(exc):
        fn(*args)


@pytest.mark.parametrize(
    "kw",
    [
        {"gain": 0.0},
        {"gain": float("nan")},
        {"alpha_image": 0.0, "alpha_pose": 0.0},
        {"alpha_image": -1.0},
        {"depth_gain": 2.0},
        {"depth_reg": 0.0},
        {"z_min": 1.0, "z_max": 0.5},
    ],
)
def test_bad_gains(kw):
    with pytest.raises(ValueError):
        _core.SipvsGains(**kw)
    g = _core.SipvsGains()
    for k, v in kw.items():
        setattr(g, k, v)  # fields set afterwards are checked at the call
    with pytest.raises(ValueError):
        _core.sipvs_step(*good_args(), g)
    with pytest.raises(ValueError):
        ref.sipvs_step(*good_args(), g)
    with pytest.raises(TypeError):
        _core.sipvs_step(*good_args(), {"gain": 1.0})


def test_baselines_bad_input():
    with pytest.raises(ValueError):
        _core.IbvsVisp(0.0)
    with pytest.raises(ValueError):
        _core.PbvsVisp(-1.0)
    pts, goal, p, z, _, _ = good_args()
    ibvs, pbvs = _core.IbvsVisp(LAMBDA), _core.PbvsVisp(LAMBDA)
    with pytest.raises(ValueError):
        ibvs.step(pts, goal, -z)
    with pytest.raises(TypeError):
        ibvs.step(pts.astype(np.float32), goal, z)
    with pytest.raises(ValueError):
        ibvs.step(pts, goal[:3], z)
    with pytest.raises(ValueError):
        pbvs.step(p[:3])
    with pytest.raises(ValueError):
        pbvs.step(np.full(6, np.nan))
    with pytest.raises(TypeError):
        pbvs.step(list(p))
    with pytest.raises(ValueError):
        ref.ibvs_step(pts, goal, -z, LAMBDA)
    with pytest.raises(ValueError):
        ref.pbvs_step(p, 0.0)
