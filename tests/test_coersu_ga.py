"""The genetic tuner's operators and determinism (seed 002, Sec. 3.1, Eq. 1)."""

import numpy as np
import pytest

from camproj.coersu import ga
from camproj.coersu.segmentation import DEFAULT_PARAMS, GENES, Gene, decode, encode


def test_fitness_eq1():
    assert ga.fitness_of_error(0) == 1.0
    assert ga.fitness_of_error(9) == pytest.approx(0.1)
    with pytest.raises(ValueError):
        ga.fitness_of_error(-1)


def test_roulette_proportions():
    rng = np.random.default_rng(0)
    f = np.array([1.0, 2.0, 3.0, 0.0, 4.0])
    n = 40000
    counts = np.bincount([ga.roulette(f, rng) for _ in range(n)], minlength=5)
    p = f / f.sum()
    # 4 standard errors of a binomial proportion
    assert np.all(np.abs(counts / n - p) < 4 * np.sqrt(p * (1 - p) / n) + 1e-12)
    assert counts[3] == 0


def test_crossover_is_the_fitness_weighted_mix():
    rng = np.random.default_rng(1)
    a, b = np.zeros(9), np.ones(9)
    # child_j = f_b (1 - u) / (f_a u + f_b (1 - u)): with f_b = 0 the child is a
    assert np.array_equal(ga.crossover(a, b, 1.0, 0.0, rng), a)
    assert np.array_equal(ga.crossover(a, b, 0.0, 1.0, rng), b)
    # mean over u ~ U(0, 1) of f_b (1-u) / (f_a u + f_b (1-u)) for f_a = 1, f_b = 3
    kids = np.array([ga.crossover(a, b, 1.0, 3.0, rng) for _ in range(4000)])
    u = np.linspace(0, 1, 200001)
    expected = np.mean(3 * (1 - u) / (u + 3 * (1 - u)))
    assert kids.mean() == pytest.approx(expected, abs=0.01)
    assert expected > 0.5  # the fitter parent pulls the child toward it
    assert np.all((kids >= 0) & (kids <= 1))
    # the same u per gene is replayed by the same seed
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    x, y = np.arange(9.0), np.arange(9.0)[::-1].copy()
    assert np.array_equal(ga.crossover(x, y, 0.2, 0.7, r1), ga.crossover(x, y, 0.2, 0.7, r2))


def test_mutation_rate_and_one_gene():
    rng = np.random.default_rng(2)
    c = encode(DEFAULT_PARAMS)
    changed = []
    for _ in range(20000):
        m = ga.mutate(c, GENES, rng)
        diff = np.count_nonzero(m != c)
        assert diff <= 1
        changed.append(diff)
        j = np.flatnonzero(m != c)
        if j.size:
            g = GENES[j[0]]
            assert g.low <= m[j[0]] <= g.high
    rate = np.mean(changed)
    assert abs(rate - 0.1) < 4 * np.sqrt(0.1 * 0.9 / 20000)


def _toy_error(c):
    target = np.array([2.0, 1.5, 80, 150, 6, 100, 20, 0.5, 3])
    span = np.array([g.high - g.low for g in GENES])
    return float(1000 * np.sum(((c - target) / span) ** 2))


def test_elitism_and_progress():
    res = ga.run_ga(_toy_error, GENES, seed=4)
    best = [row["best_fitness"] for row in res.log]
    assert len(res.log) == ga.GENERATIONS
    assert all(b2 >= b1 for b1, b2 in zip(best, best[1:]))  # the elite is never lost
    assert best[-1] > best[0]
    assert all(row["mean_fitness"] <= row["best_fitness"] for row in res.log)
    assert res.best_fitness == pytest.approx(ga.fitness_of_error(_toy_error(res.best)))
    assert res.evaluations <= ga.POPULATION * ga.GENERATIONS


def test_deterministic_for_a_seed():
    a = ga.run_ga(_toy_error, GENES, seed=11)
    b = ga.run_ga(_toy_error, GENES, seed=11)
    c = ga.run_ga(_toy_error, GENES, seed=12)
    assert a.log == b.log and np.array_equal(a.best, b.best)
    assert not np.array_equal(a.best, c.best)


def test_decode_rounds_and_clips():
    genes = (Gene("k", 1, 3, integer=True), Gene("s", 0.0, 1.0))
    assert decode([2.6, 1.7], genes) == {"k": 3, "s": 1.0}
    assert decode([-5, 0.25], genes) == {"k": 1, "s": 0.25}
    assert decode(encode(DEFAULT_PARAMS)) == DEFAULT_PARAMS
