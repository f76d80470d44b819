"""The vocabulary tree (cpp/include/camproj/vocab.hpp) against its numpy twin, against a
brute-force L1 search over the same TF-IDF vectors, its file format, and retrieval of
synthetic textured templates."""

import numpy as np
import pytest

from camproj import _core
from camproj.reference import vocab as ref


def _descriptors(n, dim=128, seed=0):
    """SIFT-like descriptors: non-negative, integer-valued, clustered."""
    rng = np.random.default_rng(seed)
    centres = rng.gamma(1.0, 25.0, (40, dim))
    lab = rng.integers(0, 40, n)
    return np.round(np.clip(centres[lab] + rng.normal(0, 6, (n, dim)), 0, 255)).astype(np.float32)


@pytest.mark.parametrize("k, L, seed", [(4, 3, 0), (6, 2, 7), (3, 4, 11)])
def test_cpp_tree_equals_the_twin_bit_for_bit(k, L, seed):
    X = _descriptors(2500, dim=64, seed=seed)
    a = _core.VocabTree.build(X, branching=k, levels=L, iterations=4, seed=seed)
    b = ref.VocabTree.build(X, branching=k, levels=L, iterations=4, seed=seed)
    assert a.n_nodes == b.n_nodes > 1 + k
    assert np.array_equal(a.first, b.first) and np.array_equal(a.count, b.count)
    assert np.array_equal(a.depth, b.depth)
    assert np.array_equal(a.centres, b.centres)  # same operations in the same order
    Q = X[:400] + np.random.default_rng(1).normal(0, 2, (400, 64)).astype(np.float32)
    assert np.array_equal(a.quantize(Q), b.quantize(Q))


def test_another_seed_gives_another_tree():
    X = _descriptors(2000, dim=32)
    a = _core.VocabTree.build(X, branching=4, levels=2, seed=0)
    b = _core.VocabTree.build(X, branching=4, levels=2, seed=1)
    assert not np.array_equal(a.centres, b.centres)


def _databases(n_docs=30, seed=0):
    X = _descriptors(6000, dim=64, seed=seed)
    a = _core.VocabTree.build(X, branching=5, levels=3, iterations=3, seed=seed)
    b = ref.VocabTree.build(X, branching=5, levels=3, iterations=3, seed=seed)
    da, db = _core.VocabDatabase(a), ref.VocabDatabase(b)
    rng = np.random.default_rng(seed + 1)
    for _ in range(n_docs):
        D = X[rng.choice(len(X), rng.integers(50, 200), replace=False)]
        da.add(D)
        db.add(D)
    da.finalize()
    db.finalize()
    return X, da, db


def test_query_equals_the_twin_and_a_brute_force_search():
    X, da, db = _databases()
    n = da.tree.n_nodes
    dense = np.array([da.doc_vector(i) for i in range(da.n_docs)])
    assert np.allclose(dense, db.docs, atol=1e-12)
    assert np.allclose(dense.sum(axis=1), 1.0)
    # weights: ln(N / N_i) from the document frequencies
    df = (dense > 0).sum(axis=0)
    w = da.weights
    assert np.allclose(w[df > 0], np.log(da.n_docs / df[df > 0]))
    rng = np.random.default_rng(5)
    for _ in range(10):
        Q = X[rng.choice(len(X), 120, replace=False)]
        docs, dist = da.query(Q, 8)
        tdocs, tdist = db.query(Q, 8)
        assert np.array_equal(docs, tdocs)
        assert np.allclose(dist, tdist, atol=1e-12)
        nodes, vals = da.vector(Q)
        q = np.zeros(n)
        q[nodes] = vals
        brute = np.abs(dense - q).sum(axis=1)  # plain L1 over the dense vectors
        order = np.lexsort((np.arange(len(brute)), brute))[:8]
        assert np.array_equal(docs, order)
        assert np.allclose(dist, brute[order], atol=1e-12)


def test_a_document_retrieves_itself_first():
    X, da, _ = _databases(seed=3)
    # re-adding the same descriptors of doc 0..4 as queries
    rng = np.random.default_rng(4)
    X2 = X[rng.choice(len(X), 150, replace=False)]
    da2 = _core.VocabDatabase(da.tree)
    for i in range(5):
        da2.add(X2[i * 30 : (i + 1) * 30])
    da2.finalize()
    for i in range(5):
        docs, dist = da2.query(X2[i * 30 : (i + 1) * 30], 2)
        assert docs[0] == i and dist[0] == pytest.approx(0.0, abs=1e-12)


def test_save_load_round_trip_and_malformed_files(tmp_path):
    X, da, _ = _databases(n_docs=8)
    path = tmp_path / "v.bin"
    da.save(str(path))
    back = _core.VocabDatabase.load(str(path))
    Q = X[:100]
    assert np.array_equal(back.query(Q, 5)[0], da.query(Q, 5)[0])
    assert np.allclose(back.query(Q, 5)[1], da.query(Q, 5)[1], atol=0)
    raw = path.read_bytes()
    bad = tmp_path / "bad.bin"
    bad.write_bytes(raw[:-3])
    with pytest.raises(ValueError, match="truncated"):
        _core.VocabDatabase.load(str(bad))
    bad.write_bytes(b"NOTVOCAB" + raw[8:])
    with pytest.raises(ValueError, match="magic"):
        _core.VocabDatabase.load(str(bad))
    bad.write_bytes(raw[:8] + (99).to_bytes(4, "little") + raw[12:])
    with pytest.raises(ValueError, match="version 99"):
        _core.VocabDatabase.load(str(bad))
    bad.write_bytes(raw + b"x")
    with pytest.raises(ValueError, match="trailing"):
        _core.VocabDatabase.load(str(bad))
    with pytest.raises(ValueError, match="cannot open"):
        _core.VocabDatabase.load(str(tmp_path / "missing.bin"))


def test_bad_input_raises():
    X = _descriptors(300, dim=16)
    with pytest.raises(TypeError, match="descriptors"):
        _core.VocabTree.build(X.astype(np.float64))
    with pytest.raises(ValueError, match="branching"):
        _core.VocabTree.build(X, branching=1)
    t = _core.VocabTree.build(X, branching=3, levels=2)
    with pytest.raises(ValueError, match="descriptors"):
        t.quantize(np.zeros((4, 8), np.float32))
    db = _core.VocabDatabase(t)
    db.add(X[:50])
    with pytest.raises(ValueError, match="finalize"):
        db.query(X[:5])
    db.finalize()
    with pytest.raises(ValueError, match="top_k"):
        db.query(X[:5], 0)
    bad = X[:5].copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        db.query(bad)
