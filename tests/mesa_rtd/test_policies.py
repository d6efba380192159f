"""EpsilonGreedy and Softmax: greedy flag, exploration rates, probabilities, reproducibility."""

import math

import numpy as np
import pytest

from mesa_rtd import POLICIES, DenseQTable, EpsilonGreedy, Softmax, SparseQTable


def table_with_row(values, kind="dense"):
    table = DenseQTable(1, len(values)) if kind == "dense" else SparseQTable(len(values))
    for action, value in enumerate(values):
        if value != 0.0:
            table.add(0, action, value)
    return table


def sample(policy, table, n, seed=0):
    rng = np.random.default_rng(seed)
    return [policy.select(table, 0, rng) for _ in range(n)]


# ------------------------------------------------------------------------- ε-greedy


@pytest.mark.parametrize("kind", ["dense", "sparse"])
def test_epsilon_zero_is_always_greedy(kind):
    table = table_with_row([0.5, -1.0, 2.0, 1.0], kind)
    choices = sample(EpsilonGreedy(0.0), table, 2000)
    assert choices == [(2, True)] * 2000


def test_epsilon_zero_breaks_ties_uniformly_and_says_greedy():
    table = table_with_row([1.0, -1.0, 1.0])
    choices = sample(EpsilonGreedy(0.0), table, 6000)
    actions = [a for a, _ in choices]
    assert all(greedy for _, greedy in choices)
    assert set(actions) == {0, 2}
    # P = 1/2 each; standard error 0.0065, so 0.03 is > 4σ.
    assert actions.count(0) / 6000 == pytest.approx(0.5, abs=0.03)


def test_epsilon_one_is_uniform():
    table = table_with_row([0.0, 5.0, 0.0, 0.0])
    n = 40_000
    actions = [a for a, _ in sample(EpsilonGreedy(1.0), table, n, seed=3)]
    frequencies = np.bincount(actions, minlength=4) / n
    # Uniform: 1/4 each, standard error 0.0022; 0.01 is 4.6σ. A policy that keeps any greedy
    # mass at ε = 1 puts ≥ 0.25 + something on action 1.
    assert np.abs(frequencies - 0.25).max() < 0.01


@pytest.mark.parametrize("epsilon", [0.1, 0.3])
def test_exploration_frequency_matches_epsilon(epsilon):
    # Unique maximum at action 1 of 4: P(action 1) = 1 − ε + ε/4, P(each other) = ε/4.
    table = table_with_row([0.0, 1.0, -0.5, 0.25])
    n = 40_000
    choices = sample(EpsilonGreedy(epsilon), table, n, seed=5)
    frequencies = np.bincount([a for a, _ in choices], minlength=4) / n
    expected = np.array([epsilon / 4, 1 - epsilon + epsilon / 4, epsilon / 4, epsilon / 4])
    # Standard errors are ≤ 0.0023. A tolerance of 0.01 (> 4σ) still catches the usual mistakes:
    # exploring only among the non-greedy actions (P(action 1) = 1 − ε, off by ε/4 ≥ 0.025),
    # or using ε as the probability of being greedy (off by ≥ 0.2).
    assert np.abs(frequencies - expected).max() < 0.01
    # Non-greedy choices happen with probability ε·3/4 exactly when an exploratory draw lands
    # off the maximum.
    off_max = sum(not greedy for _, greedy in choices) / n
    assert off_max == pytest.approx(epsilon * 3 / 4, abs=0.01)


def test_epsilon_greedy_follows_the_documented_draw_order():
    # One rng.random(); below ε one rng.integers(n_actions); otherwise the greedy action with a
    # rng.integers(n_ties) only when several share the maximum.
    epsilon = 0.4
    ties = [1, 3]
    table = table_with_row([0.0, 2.0, -1.0, 2.0, 1.0])
    policy = EpsilonGreedy(epsilon)
    rng = np.random.default_rng(99)
    reference = np.random.default_rng(99)
    for _ in range(500):
        if reference.random() < epsilon:
            expected = int(reference.integers(5))
        else:
            expected = ties[int(reference.integers(2))]
        action, greedy = policy.select(table, 0, rng)
        assert action == expected
        assert greedy == (expected in ties)
    assert rng.bit_generator.state == reference.bit_generator.state


@pytest.mark.parametrize("kind", ["dense", "sparse"])
def test_greedy_flag_is_true_iff_value_equals_row_max(kind):
    # Ties at the top (actions 0 and 2): an exploratory draw of either is still greedy.
    row = [1.0, 0.5, 1.0, -1.0]
    table = table_with_row(row, kind)
    choices = sample(EpsilonGreedy(0.8), table, 4000, seed=8)
    for action, greedy in choices:
        assert greedy == (row[action] == max(row))
    # Both flags occur, so the check above is not vacuous.
    assert {greedy for _, greedy in choices} == {True, False}


def test_epsilon_greedy_expected_value_by_hand():
    table = table_with_row([1.0, 3.0, 0.0, 0.0])
    # best 3, mean (1 + 3 + 0 + 0)/4 = 1: (1 − 0.25)·3 + 0.25·1 = 2.25 + 0.25 = 2.5 (exact).
    assert EpsilonGreedy(0.25).expected_value(table, 0) == 2.5
    # ε = 0: the best value; ε = 1: the mean.
    assert EpsilonGreedy(0.0).expected_value(table, 0) == 3.0
    assert EpsilonGreedy(1.0).expected_value(table, 0) == 1.0


def test_epsilon_greedy_expected_value_on_sparse_unwritten_actions():
    table = SparseQTable(4, initial_value=1.0)
    table.add("s", 0, -3.0)
    # Row [-2, 1, 1, 1]: best 1, mean 1/4. (1 − 0.5)·1 + 0.5·0.25 = 0.625 (exact).
    assert EpsilonGreedy(0.5).expected_value(table, "s") == 0.625


# ------------------------------------------------------------------------- softmax


def test_softmax_probabilities_by_hand():
    # Row [0, ln 2, ln 4] at τ = 1: weights 1, 2, 4 → 1/7, 2/7, 4/7 (exp/log round: approx).
    probabilities = Softmax(1.0).probabilities(np.array([0.0, math.log(2), math.log(4)]))
    assert probabilities.tolist() == pytest.approx([1 / 7, 2 / 7, 4 / 7], rel=1e-12)
    # τ = 0.5 doubles the exponents: weights 1, 4, 16 → 1/21, 4/21, 16/21.
    probabilities = Softmax(0.5).probabilities(np.array([0.0, math.log(2), math.log(4)]))
    assert probabilities.tolist() == pytest.approx([1 / 21, 4 / 21, 16 / 21], rel=1e-12)


def test_softmax_probabilities_survive_large_values():
    probabilities = Softmax(1.0).probabilities(np.array([1000.0, 1000.0]))
    assert probabilities.tolist() == [0.5, 0.5]


@pytest.mark.parametrize("temperature", [0.5, 2.0])
def test_softmax_frequencies_match_boltzmann(temperature):
    row = [0.0, 1.0, 2.0, 0.5]
    table = table_with_row(row)
    n = 50_000
    choices = sample(Softmax(temperature), table, n, seed=13)
    frequencies = np.bincount([a for a, _ in choices], minlength=4) / n
    weights = np.exp(np.array(row) / temperature)
    expected = weights / weights.sum()
    # Standard errors ≤ 0.0023; 0.01 is > 4σ. exp(Q·τ) instead of exp(Q/τ) moves some
    # probability by > 0.1 at either temperature.
    assert np.abs(frequencies - expected).max() < 0.01
    for action, greedy in choices:
        assert greedy == (action == 2)


def test_softmax_never_picks_a_zero_probability_action():
    # exp(-1000) underflows to 0: action 0 and 2 have probability exactly 0.
    table = table_with_row([-1000.0, 0.0, -1000.0, 0.0])
    actions = {a for a, _ in sample(Softmax(1.0), table, 5000)}
    assert actions == {1, 3}


def test_softmax_draws_exactly_one_random_number():
    row = [0.0, 1.0, 2.0]
    table = table_with_row(row)
    rng = np.random.default_rng(21)
    reference = np.random.default_rng(21)
    weights = np.exp(np.array(row))
    cumulative = np.cumsum(weights / weights.sum())
    for _ in range(300):
        u = reference.random()
        expected = int(np.searchsorted(cumulative, u * cumulative[-1], side="right"))
        assert Softmax(1.0).select(table, 0, rng)[0] == expected
    assert rng.bit_generator.state == reference.bit_generator.state


def test_softmax_expected_value_by_hand():
    # Row [0, ln 3] at τ = 1: probabilities 1/4, 3/4; E = 3/4·ln 3 (exp/log round: approx).
    table = table_with_row([0.0, math.log(3)])
    assert Softmax(1.0).expected_value(table, 0) == pytest.approx(0.75 * math.log(3), rel=1e-12)


def test_softmax_expected_value_on_sparse_table():
    table = SparseQTable(3, initial_value=1.0)
    table.add("s", 2, math.log(2))
    # Row [1, 1, 1 + ln 2] at τ = 1: weights e, e, 2e → 1/4, 1/4, 1/2;
    # E = 1/4 + 1/4 + 1/2·(1 + ln 2) = 1 + ln 2 / 2.
    assert Softmax(1.0).expected_value(table, "s") == pytest.approx(1 + math.log(2) / 2, rel=1e-12)


# ------------------------------------------------------------------- reproducibility


@pytest.mark.parametrize("policy", [EpsilonGreedy(0.3), Softmax(0.7)], ids=repr)
def test_same_seed_same_sequence(policy):
    table = table_with_row([0.0, 0.4, 0.4, -0.2, 0.1])
    first = sample(policy, table, 300, seed=42)
    second = sample(policy, table, 300, seed=42)
    other = sample(policy, table, 300, seed=43)
    assert first == second
    assert first != other


def test_registry_names():
    assert {"epsilon-greedy": EpsilonGreedy, "softmax": Softmax} == POLICIES


# ------------------------------------------------------------------------ bad input


@pytest.mark.parametrize("epsilon", [-0.1, 1.1, float("nan"), float("inf")])
def test_bad_epsilon(epsilon):
    with pytest.raises(ValueError, match="epsilon"):
        EpsilonGreedy(epsilon)


@pytest.mark.parametrize("temperature", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_temperature(temperature):
    with pytest.raises(ValueError, match="temperature"):
        Softmax(temperature)


@pytest.mark.parametrize(
    ("factory", "name"),
    [(lambda: EpsilonGreedy("0.1"), "epsilon"), (lambda: Softmax(None), "temperature")],
)
def test_non_number_is_a_type_error(factory, name):
    with pytest.raises(TypeError, match=name):
        factory()
