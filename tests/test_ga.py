"""The paper's GA: encoding, operators, selection transform, reproducibility, convergence."""

from __future__ import annotations

import numpy as np
import pytest

from theodolite.bearing import ga, model
from theodolite.bearing.search_objective import SearchObjective

pytestmark = pytest.mark.host


def test_table_2_defaults():
    c = ga.GAConfig()
    assert (c.population, c.generations, c.crossover_rate, c.mutation_rate) == (100, 50, 0.6, 0.01)
    assert (c.bits, c.repetitions, c.low, c.high) == (10, 100, 0.0, 2.0)


def test_decode_is_msb_first_10_bits_onto_0_2():
    c = ga.GAConfig()
    zeros, ones = np.zeros(10, np.uint8), np.ones(10, np.uint8)
    msb = np.array([1] + [0] * 9, np.uint8)
    values = ga.decode(np.concatenate([zeros, ones, msb]), c)
    np.testing.assert_allclose(values, [0.0, 2.0, 2 * 512 / 1023])


def test_selection_weight_prefers_small_j_in_proportion():
    w = ga.selection_weight(np.array([1.0, 2.0, 4.0, 0.0]))
    assert w[0] == 2 * w[1] == 4 * w[2]
    assert np.isfinite(w[3])


def test_roulette_frequencies_follow_the_weights():
    rng = np.random.default_rng(0)
    weights = np.tile([1.0, 3.0, 0.0, 6.0], (200, 1))
    picks = ga.roulette(weights, rng)
    counts = np.bincount(picks.ravel(), minlength=4) / picks.size
    np.testing.assert_allclose(counts, [0.1, 0.3, 0.0, 0.6], atol=0.03)


def test_single_point_crossover_swaps_one_tail():
    rng = np.random.default_rng(1)
    parents = np.zeros((1, 2, 20), np.uint8)
    parents[0, 1] = 1
    child = ga.crossover(parents, rate=1.0, rng=rng)[0]
    cut = int(np.argmax(child[0]))
    assert 1 <= cut <= 19
    assert np.array_equal(child[0], (np.arange(20) >= cut).astype(np.uint8))
    assert np.array_equal(child[1], 1 - child[0])
    unchanged = ga.crossover(parents, rate=0.0, rng=rng)
    assert np.array_equal(unchanged, parents)


def test_mutation_flips_exactly_one_bit_per_parameter_of_a_picked_chromosome():
    config = ga.GAConfig(mutation_rate=1.0)
    pop = np.zeros((3, 4, 50), np.uint8)
    out = ga.mutate(pop, 5, config, np.random.default_rng(2))
    assert np.array_equal(out.reshape(3, 4, 5, 10).sum(-1), np.ones((3, 4, 5)))
    none = ga.mutate(pop, 5, ga.GAConfig(mutation_rate=0.0), np.random.default_rng(2))
    assert not none.any()


def _quadratic(target):
    return lambda x: np.sum((x - target) ** 2, axis=1) + 1e-3


def test_run_is_bit_for_bit_reproducible_from_the_seed():
    config = ga.GAConfig(population=20, generations=10, repetitions=4)
    f = _quadratic(np.array([0.3, 1.7, 1.0]))
    a, b = ga.run(f, 3, config, seed=5), ga.run(f, 3, config, seed=5)
    assert np.array_equal(a.rep_params, b.rep_params) and np.array_equal(a.history, b.history)
    c = ga.run(f, 3, config, seed=6)
    assert not np.array_equal(a.history, c.history)


def test_elitism_makes_best_fitness_monotone_and_the_ga_converges():
    config = ga.GAConfig(population=40, generations=40, repetitions=3)
    target = np.array([0.3, 1.7, 1.0])
    res = ga.run(_quadratic(target), 3, config, seed=1)
    assert np.all(np.diff(res.history, axis=1) <= 0)
    assert res.history[:, -1].max() < res.history[:, 0].min()
    np.testing.assert_allclose(res.best_params, target, atol=0.1)
    assert res.rep_params.shape == (3, 3) and res.history.shape == (3, 41)


def test_ga_on_the_bearing_objective_beats_eq_1():
    rng = np.random.default_rng(3)
    s = rng.uniform(0, 600, size=(200, 8))
    angles = model.bearing_deg(s, eta=[1.5, 0.6, 0.2, 0.2, 1.0])
    objective = SearchObjective(angles, s, "eta")
    res = ga.run(objective, 5, ga.GAConfig(generations=15, repetitions=3), seed=0)
    assert res.best_j < 0.25 * float(model.fitness_j(angles, s))


def test_children_no_operator_changed_keep_their_parents_j_and_are_not_scored_again():
    config = ga.GAConfig(population=30, generations=20, repetitions=4)
    f = _quadratic(np.array([0.3, 1.7, 1.0]))
    scored = []

    def counting(x):
        scored.append(len(x))
        return f(x)

    res = ga.run(counting, 3, config, seed=2)
    # every J the GA kept is the J of the chromosome it kept it for
    np.testing.assert_array_equal(res.rep_j, f(res.rep_params))
    np.testing.assert_array_equal(res.history[:, -1], res.rep_j)
    full = config.repetitions * config.population * (config.generations + 1)
    # >= 0.4 of the children are copies: no crossover (0.4) or a cut between equal tails
    assert config.repetitions * config.population < sum(scored) < 0.6 * full
