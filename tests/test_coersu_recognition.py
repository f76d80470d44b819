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
