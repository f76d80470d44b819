"""COERSU's 5-NN recognition (seed 002, Sec. 3.2): normalisation, vote, store."""

import json

import numpy as np
import pytest

from camproj.coersu import recognition as rec
from camproj.errors import InputError


def _store(weights=None):
    rng = np.random.default_rng(0)
    samples = []
    centres = {"a": [100, 500, 0.2, 0.01, 200, 30, 30], "b": [300, 4000, 0.5, 0.2, 30, 150, 30]}
    for name, c in centres.items():
        for _ in range(5):
            samples.append((name, np.array(c) * (1 + 0.02 * rng.normal(size=7))))
    return rec.train(samples, weights)


def test_classify_and_range_normalisation():
    s = _store()
    assert s.classify(np.array([110, 520, 0.21, 0.012, 190, 35, 28]))[0] == "a"
    assert s.classify(np.array([290, 3900, 0.48, 0.19, 35, 140, 30]))[0] == "b"
    x = s.normalise(s.features)
    assert x.min(axis=0) == pytest.approx(np.zeros(7)) and x.max(axis=0) == pytest.approx(
        np.ones(7)
    )


def test_weights_select_the_features():
    # area says "b", colour says "a": weights decide
    x = np.array([300, 4000, 0.5, 0.2, 200, 30, 30])
    assert _store([0, 1, 0, 0, 0, 0, 0]).classify(x)[0] == "b"
    assert _store([0, 0, 0, 0, 1, 1, 1]).classify(x)[0] == "a"


def test_tie_broken_by_summed_distance():
    feats = np.zeros((4, 7))
    feats[:, 0] = [0.0, 0.1, 0.3, 0.35]
    feats[:, 1] = [0, 0, 0, 1]  # a range for every column
    s = rec.PrototypeStore(feats, ["x", "x", "y", "y"])
    name, info = s.classify(np.array([0.2, 0, 0, 0, 0, 0, 0]), k=4)
    assert info["votes"]["x"][0] == info["votes"]["y"][0] == 2
    assert name == "x"  # the nearer pair
    name, _ = s.classify(np.array([0.26, 0, 0, 0, 0, 0, 0]), k=4)
    assert name == "y"


def test_store_round_trip(tmp_path):
    s = _store([1, 1, 2, 2, 1, 1, 1])
    p = tmp_path / "store.json"
    s.save(p)
    t = rec.PrototypeStore.load(p)
    assert t.names == s.names
    np.testing.assert_array_equal(t.features, s.features)
    np.testing.assert_array_equal(t.weights, s.weights)
    np.testing.assert_array_equal(t.range_min, s.range_min)
    assert json.loads(p.read_text())["version"] == rec.STORE_VERSION


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d.update(version=7), "version"),
        (lambda d: d.update(weights=[1, 2]), "weights"),
        (
            lambda d: d["prototypes"][1].update(features=[1, "x", 3, 4, 5, 6, 7]),
            "prototypes[1].features",
        ),
        (lambda d: d["prototypes"][0].pop("name"), "prototypes[0].name"),
        (lambda d: d.update(range_max=None), "range_max"),
    ],
)
def test_malformed_store_names_the_field(tmp_path, mutate, field):
    d = _store().to_dict()
    mutate(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(InputError) as e:
        rec.PrototypeStore.load(p)
    assert e.value.field == field
    p.write_text("{not json")
    with pytest.raises(InputError, match="JSON"):
        rec.PrototypeStore.load(p)


def test_fit_weights_drops_a_misleading_feature():
    # two classes apart in feature 0 only; features 1-6 are noise that confuses them
    rng = np.random.default_rng(4)
    samples = []
    for name, c in (("a", 0.0), ("b", 1.0)):
        for _ in range(6):
            f = np.zeros(7)
            f[0] = c + 0.05 * rng.normal()
            f[1:7] = rng.uniform(0, 10, 6)
            samples.append((name, f))
    store = rec.train(samples)
    assert rec.loo_accuracy(store, np.ones(7)) < 1.0
    w = rec.fit_weights(store)
    assert w[0] > 0 and np.count_nonzero(w[1:7]) < 6
    assert rec.loo_accuracy(store, w) == 1.0


def _comb():
    """Five teeth (1 px wide, 8 tall, at columns 0, 2, .., 8) on a 10 x 2 px back."""
    m = np.zeros((10, 10), bool)
    m[8:10, :] = True
    m[0:8, 0:10:2] = True
    return m


def test_solidity_against_hand_computed_values():
    sq = np.zeros((20, 20), bool)
    sq[3:13, 5:15] = True
    assert rec.solidity(sq) == pytest.approx(1.0)
    # the comb: 60 px; its hull (pixel corners) (0,0) (9,0) (10,8) (10,10) (0,10): 96 px^2
    assert rec.solidity(_comb()) == pytest.approx(60 / 96)
    assert rec.solidity(_comb().T) == pytest.approx(60 / 96)  # the same on its side
    assert rec.solidity(np.zeros((4, 4), bool)) == 0.0


def test_phi3_against_hand_computed_values_and_opencv():
    import cv2

    ell = np.zeros((3, 3), bool)
    ell[0, 0] = ell[0, 1] = ell[1, 0] = True
    # centred at (1/3, 1/3): mu30 = mu03 = 2/9, mu21 = mu12 = -1/9; eta = mu / 3^2.5
    assert rec.hu_phi3(ell) == pytest.approx(2 * (5 / 9) ** 2 / 3**5)  # 50 / 19683
    sq = np.zeros((9, 9), bool)
    sq[2:7, 1:6] = True
    assert rec.hu_phi3(sq) == pytest.approx(0.0, abs=1e-15)  # centrally symmetric
    comb = _comb()
    ref = cv2.HuMoments(cv2.moments(comb.astype(np.uint8), True)).ravel()[2]
    assert rec.hu_phi3(comb) == pytest.approx(ref, rel=1e-9)
    assert rec.hu_phi3(comb) > 1e-4  # not symmetric top to bottom


def test_extended_features_and_store(tmp_path):
    labels = np.zeros((30, 40), np.int32)
    labels[2:12, 2:12] = 1
    labels[15:25, 20:30][_comb()] = 2
    rgb = np.full((30, 40, 3), 90, np.uint8)
    f = rec.region_features(labels, 2, rgb, rec.FEATURES_EXTENDED)
    seed7 = rec.region_features(labels, 2, rgb)
    np.testing.assert_array_equal(f[:, :7], seed7)  # the seed's seven unchanged
    assert f[:, 1].tolist() == [100, 60]
    assert f[:, 7] == pytest.approx([1.0, 0.625])
    assert f[:, 8] == pytest.approx([0.0, rec.hu_phi3(_comb())], abs=1e-12)
    samples = [("sq", f[0] * (1 + 0.01 * k)) for k in range(3)]
    samples += [("comb", f[1] * (1 + 0.01 * k)) for k in range(3)]
    s = rec.train(samples, features=rec.FEATURES_EXTENDED)
    assert s.classify(f[1])[0] == "comb" and s.weights.shape == (9,)
    s.save(tmp_path / "s.json")
    t = rec.PrototypeStore.load(tmp_path / "s.json")
    assert t.feature_names == rec.FEATURES_EXTENDED
    np.testing.assert_array_equal(t.features, s.features)
    d = s.to_dict()
    assert d["feature_set"] == "extended"
    d["features"] = list(rec.FEATURES)  # 7 names over 9 columns
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(InputError) as e:  # the recorded set does not name the 7
        rec.PrototypeStore.load(tmp_path / "bad.json")
    assert e.value.field == "feature_set"
    d["feature_set"] = "seed"
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(InputError) as e:
        rec.PrototypeStore.load(tmp_path / "bad.json")
    assert e.value.field == "weights"
    with pytest.raises(ValueError, match="features"):
        rec.region_features(labels, 2, rgb, ("perimeter_px", "convexity"))


def _paddle(angle_deg: float, head_px: float, handle_px: float = 8.0) -> np.ndarray:
    """A 100 px handle with a square head of side ``head_px`` at one end, drawn turned by
    ``angle_deg`` about the image centre (a fork-like or spoon-like region)."""
    import cv2

    a = np.radians(angle_deg)
    u, v = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    c = np.array([100.0, 100.0])

    def box(x0, x1, half):
        pts = [c + x * u + y * v for x, y in ((x0, -half), (x1, -half), (x1, half), (x0, half))]
        return np.round(np.array(pts) * 16).astype(np.int32)

    m = np.zeros((200, 200), np.uint8)
    cv2.fillPoly(
        m, [box(-60, 40, handle_px / 2), box(40, 40 + head_px, head_px / 2)], 1, cv2.LINE_8, 4
    )
    return m.astype(bool)


def test_head_width_ratio_against_hand_computed_values():
    # axis-aligned: the head 24 px wide on an 8 px handle, 3 by hand (mu11 = 0, axis along x)
    m = np.zeros((40, 140), bool)
    m[16:24, 10:110] = True
    m[8:32, 110:134] = True
    assert rec.head_width_ratio(m) == pytest.approx(3.0, abs=1e-6)
    assert rec.head_width_ratio(m[:, ::-1]) == pytest.approx(3.0, abs=1e-6)  # head left
    assert rec.head_width_ratio(m.T) == pytest.approx(3.0, abs=1e-6)  # upright
    prof = rec.width_profile(m)
    assert prof.sum() == pytest.approx(m.sum(), rel=1e-5)  # the resampling keeps the area
    assert prof[1] == pytest.approx(8.0) and prof[-2] == pytest.approx(24.0)  # handle, head
    # turned: the ratio follows the region, not the image axes (rasterised edges: 10 %)
    for ang in (0.0, 30.0, 55.0, 120.0):
        assert rec.head_width_ratio(_paddle(ang, 24.0)) == pytest.approx(3.0, rel=0.1)
        assert rec.head_width_ratio(_paddle(ang, 14.0)) == pytest.approx(14 / 8, rel=0.1)
    assert rec.head_width_ratio(np.zeros((5, 5), bool)) == 1.0  # empty: no profile
    assert rec.width_profile(np.zeros((5, 5), bool)).size == 0
