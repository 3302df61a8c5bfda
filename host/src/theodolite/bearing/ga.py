"""The paper's genetic algorithm (Section 4, Table 2), vectorised over repetitions.

All R independent repetitions evolve at once as one (R, P, L) bit array; one numpy Generator
drives every random choice in a fixed order, so a seed reproduces the run bit for bit.
Per generation (docs/bearing-calibration.md):
  1. evaluate J (Eq. 4) of every new chromosome (all repetitions in one batch); a child that
     no operator changed is its parent and keeps the parent's J, as DEAP's valid fitness;
  2. proportionate roulette-wheel selection of P parents with weight 1/J;
  3. single-point crossover of consecutive parent pairs with probability crossover_rate;
  4. a chromosome is mutated with probability mutation_rate: one random bit of each
     parameter's gene flips (Section 4.4);
  5. the best chromosome of the generation replaces the first child (elitism, so the best
     survives as Sections 4.4 and 6.3 describe).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

J_FLOOR = 1e-12  # keeps the selection weight 1/J finite for a perfect fit


@dataclass(frozen=True)
class GAConfig:
    """Defaults are the paper's Table 2 and Section 6.2."""

    population: int = 100
    generations: int = 50
    bits: int = 10  # per parameter; a chromosome is n_params * bits long
    crossover_rate: float = 0.6
    mutation_rate: float = 0.01
    repetitions: int = 100
    low: float = 0.0
    high: float = 2.0
    elite: bool = True

    def __post_init__(self):
        if self.population < 2 or self.population % 2:
            raise ValueError("population must be an even number >= 2 (parents pair up)")
        if self.generations < 0 or self.repetitions < 1 or not 1 <= self.bits <= 30:
            raise ValueError("need generations >= 0, repetitions >= 1, 1 <= bits <= 30")
        if not (0 <= self.crossover_rate <= 1 and 0 <= self.mutation_rate <= 1):
            raise ValueError("crossover and mutation rates are probabilities")


@dataclass(frozen=True)
class GAResult:
    best_params: np.ndarray  # (K,) best over all repetitions
    best_j: float
    rep_params: np.ndarray  # (R, K) best of each repetition (Figs. 9, 14)
    rep_j: np.ndarray  # (R,)
    history: np.ndarray  # (R, G + 1) best J of each generation (Figs. 10, 15)


def decode(bits: np.ndarray, config: GAConfig) -> np.ndarray:
    """(..., K * bits) 0/1 -> (..., K) values: MSB-first integer scaled to [low, high]."""
    shape = bits.shape[:-1] + (-1, config.bits)
    powers = 1 << np.arange(config.bits - 1, -1, -1, dtype=np.int64)
    ints = bits.reshape(shape).astype(np.int64) @ powers
    return config.low + (config.high - config.low) * ints / ((1 << config.bits) - 1)


def selection_weight(j: np.ndarray) -> np.ndarray:
    """Roulette weight of a chromosome whose J is j: 1/J, so halving J doubles the chance."""
    return 1.0 / np.maximum(j, J_FLOOR)


def roulette(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(R, P) weights -> (R, P) parent indices, drawn with replacement per repetition."""
    r, p = weights.shape
    cum = np.cumsum(weights, axis=1)
    cum /= cum[:, -1:]
    u = rng.random((r, p))
    offset = np.arange(r)[:, None]
    idx = np.searchsorted((cum + offset).ravel(), (u + offset).ravel(), side="right")
    return np.minimum(idx.reshape(r, p) - offset * p, p - 1)


def crossover(parents: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    """Single-point crossover of pairs (0, 1), (2, 3), ...: child = father[:c] + mother[c:]."""
    r, p, length = parents.shape
    do = rng.random((r, p // 2)) < rate
    cut = rng.integers(1, length, size=(r, p // 2))
    cut[~do] = length  # a pair that does not cross swaps an empty tail
    pairs = parents.reshape(r, p // 2, 2, length)
    tail = (np.arange(length) >= cut[..., None]).view(np.uint8)
    swap = (pairs[:, :, 0] ^ pairs[:, :, 1]) & tail  # the tail bits where the parents differ
    children = pairs.copy()
    children[:, :, 0] ^= swap
    children[:, :, 1] ^= swap
    return children.reshape(parents.shape)


def mutate(pop: np.ndarray, n_params: int, config: GAConfig, rng) -> np.ndarray:
    """Flip one random bit in each parameter's gene of the chromosomes picked for mutation."""
    r, p, _ = pop.shape
    picked = rng.random((r, p)) < config.mutation_rate
    pos = rng.integers(0, config.bits, size=(r, p, n_params))
    rep, ind = np.nonzero(picked)
    cols = pos[rep, ind] + np.arange(n_params) * config.bits
    out = pop.copy()
    out[rep[:, None], ind[:, None], cols] ^= 1
    return out


def run(
    objective: Callable[[np.ndarray], np.ndarray],
    n_params: int,
    config: GAConfig = GAConfig(),
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> GAResult:
    """Minimise objective ((N, K) values -> (N,) J) with config.repetitions independent GAs."""
    rng = np.random.default_rng(seed)
    r, p, length = config.repetitions, config.population, n_params * config.bits
    pop = rng.integers(0, 2, size=(r, p, length), dtype=np.uint8)
    j = objective(decode(pop, config).reshape(r * p, n_params)).reshape(r, p)
    history = np.empty((r, config.generations + 1))
    best_j = np.full(r, np.inf)
    best_bits = pop[:, 0].copy()
    rows = np.arange(r)
    for gen in range(config.generations + 1):
        top = np.argmin(j, axis=1)
        history[:, gen] = j[rows, top]
        better = j[rows, top] < best_j
        best_j[better] = j[rows, top][better]
        best_bits[better] = pop[rows, top][better]
        if progress:
            progress(gen, config.generations)
        if gen == config.generations:
            break
        picks = roulette(selection_weight(j), rng)
        parents = pop[rows[:, None], picks]
        children = mutate(crossover(parents, config.crossover_rate, rng), n_params, config, rng)
        # A child equal to its parent (no crossover or mutation touched it) has its J.
        child_j = j[rows[:, None], picks]
        if config.elite:
            children[:, 0] = pop[rows, top]
            child_j[:, 0] = j[rows, top]
            parents[:, 0] = children[:, 0]  # the elite is its own parent: not new
        new = np.any(children != parents, axis=2)
        if new.any():
            child_j[new] = objective(decode(children[new], config))
        pop, j = children, child_j
    rep_params = decode(best_bits, config)
    winner = int(np.argmin(best_j))
    return GAResult(rep_params[winner], float(best_j[winner]), rep_params, best_j, history)
