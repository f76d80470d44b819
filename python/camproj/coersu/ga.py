"""The off-line genetic tuner of COERSU's segmentation (seed 002, Sec. 3.1, Eq. 1).

As the seed describes it: a population of 20 chromosomes (one gene per tuned
parameter), evolved for 30 generations; the fitness of chromosome i is

    Fitness_i = 1 / (error_i + 1)                                        (Eq. 1)

with error_i the number of mismatching edge pixels between the segmentation that the
chromosome's parameters give and the ground-truth edge images (10 of them, summed).
Each offspring comes from parents drawn by roulette wheel (probability proportional to
fitness); with probability 0.5 it is their crossover, "a random weighted averaging of
the parent chromosome genes where the weights were the fitness functions of the parent
chromosomes" — per gene j, with u_j ~ U(0, 1),

    child_j = (f_a u_j a_j + f_b (1 - u_j) b_j) / (f_a u_j + f_b (1 - u_j)),

and otherwise a copy of the first parent; then, with probability 0.1, one gene chosen
at random is mutated (drawn anew, uniformly within its bounds). The elite (the fittest
chromosome) goes to the next generation unchanged. The initial population is drawn
uniformly within the genes' bounds. Everything is drawn from one
``numpy.random.Generator`` seeded by ``seed``: a run is a pure function of its seed and
its fitness function.

References
----------
Jafari, Jarvis et al., COERSU (seed 002), Sec. 3.1 and Eq. 1; Jafari and Jarvis 2003
(the tuner); Goldberg, *Genetic Algorithms in Search, Optimization and Machine
Learning*, 1989 (roulette-wheel selection).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from camproj.coersu.segmentation import Gene

POPULATION = 20
GENERATIONS = 30
P_CROSSOVER = 0.5
P_MUTATION = 0.1
N_ELITE = 1


def fitness_of_error(error: float) -> float:
    """Eq. 1: 1 / (error + 1)."""
    if error < 0:
        raise ValueError(f"error: must be >= 0, got {error}")
    return 1.0 / (float(error) + 1.0)


def random_chromosome(genes: Sequence[Gene], rng: np.random.Generator) -> np.ndarray:
    """A chromosome drawn uniformly within every gene's bounds."""
    return np.array([rng.uniform(g.low, g.high) for g in genes])


def roulette(fitness: np.ndarray, rng: np.random.Generator) -> int:
    """Index of one parent drawn with probability fitness_i / sum(fitness) (a uniform
    draw when every fitness is 0)."""
    f = np.asarray(fitness, dtype=float)
    if np.any(f < 0) or not np.all(np.isfinite(f)):
        raise ValueError("fitness: must be finite and >= 0")
    total = f.sum()
    if total <= 0:
        return int(rng.integers(f.size))
    cum = np.cumsum(f)
    r = rng.uniform(0.0, total)
    return int(min(np.searchsorted(cum, r, side="right"), f.size - 1))


def crossover(
    a: np.ndarray, b: np.ndarray, f_a: float, f_b: float, rng: np.random.Generator
) -> np.ndarray:
    """The seed's mix crossover: per gene the average of the parents' genes weighted by
    ``f_a u`` and ``f_b (1 - u)``, u uniform in [0, 1) per gene (both fitnesses 0: equal
    weights)."""
    u = rng.uniform(0.0, 1.0, size=len(a))
    wa, wb = f_a * u, f_b * (1.0 - u)
    den = wa + wb
    safe = den > 0
    out = np.where(safe, (wa * a + wb * b) / np.where(safe, den, 1.0), 0.5 * (a + b))
    return out


def mutate(
    c: np.ndarray, genes: Sequence[Gene], rng: np.random.Generator, p: float = P_MUTATION
) -> np.ndarray:
    """With probability ``p``, one gene (chosen uniformly) drawn anew within its bounds."""
    c = np.array(c, dtype=float)
    if rng.uniform() < p:
        j = int(rng.integers(len(genes)))
        c[j] = rng.uniform(genes[j].low, genes[j].high)
    return c


@dataclass
class GAResult:
    """The tuner's outcome: the best chromosome, its fitness and error, and per
    generation the best and mean fitness (``log``: dicts generation, best_fitness,
    mean_fitness, best_error) and how many distinct chromosomes were evaluated."""

    best: np.ndarray
    best_fitness: float
    best_error: float
    log: list = field(default_factory=list)
    evaluations: int = 0


def run_ga(
    error_of: Callable[[np.ndarray], float],
    genes: Sequence[Gene],
    seed: int,
    *,
    population: int = POPULATION,
    generations: int = GENERATIONS,
    p_crossover: float = P_CROSSOVER,
    p_mutation: float = P_MUTATION,
    key: Callable[[np.ndarray], tuple] | None = None,
) -> GAResult:
    """Evolve chromosomes minimising ``error_of(chromosome)`` (fitness Eq. 1).

    Parameters
    ----------
    error_of : the error of a chromosome (>= 0), e.g. the mismatching edge pixels of
        the segmentation it parameterises over the ground-truth images.
    genes : the genes' bounds (:data:`camproj.coersu.segmentation.GENES`).
    seed : the seed of every random draw.
    population, generations : 20 and 30 in the seed.
    key : maps a chromosome to the hashable value its error depends on (e.g. the
        decoded, rounded parameters), so that a chromosome met again (the elite) is not
        evaluated twice; default: the genes' exact values.

    Returns
    -------
    GAResult; ``log`` has one row per generation (0 = the initial population).
    """
    if population < 2 or generations < 1:
        raise ValueError("population must be >= 2 and generations >= 1")
    rng = np.random.default_rng(seed)
    key = key or (lambda c: tuple(float(v) for v in c))
    cache: dict = {}

    def evaluate(c: np.ndarray) -> float:
        k = key(c)
        if k not in cache:
            cache[k] = float(error_of(c))
        return cache[k]

    pop = [random_chromosome(genes, rng) for _ in range(population)]
    log = []
    for gen in range(generations):
        errors = np.array([evaluate(c) for c in pop])
        fit = np.array([fitness_of_error(e) for e in errors])
        best = int(np.argmax(fit))  # first of the fittest on ties
        log.append(
            {
                "generation": gen,
                "best_fitness": float(fit[best]),
                "mean_fitness": float(fit.mean()),
                "best_error": float(errors[best]),
            }
        )
        if gen == generations - 1:
            break
        nxt = [pop[best].copy()]  # the elite
        while len(nxt) < population:
            ia = roulette(fit, rng)
            ib = roulette(fit, rng)
            if rng.uniform() < p_crossover:
                child = crossover(pop[ia], pop[ib], fit[ia], fit[ib], rng)
            else:
                child = pop[ia].copy()
            nxt.append(mutate(child, genes, rng, p_mutation))
        pop = nxt
    return GAResult(
        best=pop[best].copy(),
        best_fitness=float(fit[best]),
        best_error=float(errors[best]),
        log=log,
        evaluations=len(cache),
    )
