"""TD rules: hand-computed updates, eligibility traces, λ = 0, known-answer MDPs, bad input.

Most numbers are dyadic (α = 0.5, γ = 0.75 or 0.5, λ = 0.5, …) so the arithmetic is exact in
floating point and checked with ==; where it is not (the paper's α = 0.1, γ = 0.7), pytest.approx
with rel=1e-12 allows only the rounding of a handful of operations.
"""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mesa_rtd import (
    RULES,
    DenseQTable,
    EpsilonGreedy,
    Feedback,
    PengQLambda,
    QLearning,
    Sarsa,
    SarsaLambda,
    Softmax,
    SparseQTable,
    WatkinsQLambda,
    make_learner,
)
from tests.helpers import q_table

Q_STYLE = {"q", "watkins-q-lambda", "peng-q-lambda"}  # bootstrap from the best next value
SARSA_STYLE = {"sarsa", "sarsa-lambda"}  # bootstrap from the chosen next value
TABLES = ["dense", "sparse"]


def test_registry_holds_the_five_rules():
    assert {
        "q": QLearning,
        "sarsa": Sarsa,
        "sarsa-lambda": SarsaLambda,
        "watkins-q-lambda": WatkinsQLambda,
        "peng-q-lambda": PengQLambda,
    } == RULES
    assert set(RULES) == Q_STYLE | SARSA_STYLE


# ------------------------------------------------------------------ single updates


@pytest.mark.parametrize("rule", sorted(RULES))
def test_single_update_exact(rule):
    values = DenseQTable(2, 2)
    values.add(0, 1, 0.5)
    learner = make_learner(rule, values, alpha=0.5, gamma=0.75, trace_decay=0.5)
    learner.start(0, 1)
    error = learner.receive(Feedback(reward=1.0, chosen_value=1.0, best_value=2.0))
    if rule in Q_STYLE:
        # δ = r + γ·best − Q = 1 + 0.75·2.0 − 0.5 = 2.0;  ΔQ = α·δ = 0.5·2.0 = 1.0
        assert error == 2.0
        expected = 1.5
    else:
        # δ = r + γ·chosen − Q = 1 + 0.75·1.0 − 0.5 = 1.25;  ΔQ = 0.5·1.25 = 0.625
        assert error == 1.25
        expected = 1.125
    # Nothing changes before learn().
    assert values.get(0, 1) == 0.5
    assert learner.learn() == abs(error)
    assert learner.last_error == abs(error)
    assert values.get(0, 1) == expected
    # Only the current pair moved.
    assert values.array.tolist() == [[0.0, expected], [0.0, 0.0]]


@pytest.mark.parametrize("rule", sorted(RULES))
def test_single_update_with_the_papers_parameters(rule):
    values = DenseQTable(1, 2)
    values.add(0, 0, 0.5)
    learner = make_learner(rule, values, alpha=0.1, gamma=0.7)
    learner.start(0, 0)
    error = learner.receive(Feedback(1.0, 1.0, 2.0))
    learner.learn()
    # 0.1 and 0.7 are not binary fractions: a few roundings, hence approx with rel=1e-12.
    if rule in Q_STYLE:
        # δ = 1 + 0.7·2.0 − 0.5 = 1.9;  ΔQ = 0.1·1.9 = 0.19
        assert error == pytest.approx(1.9, rel=1e-12)
        assert values.get(0, 0) == pytest.approx(0.69, rel=1e-12)
    else:
        # δ = 1 + 0.7·1.0 − 0.5 = 1.2;  ΔQ = 0.1·1.2 = 0.12
        assert error == pytest.approx(1.2, rel=1e-12)
        assert values.get(0, 0) == pytest.approx(0.62, rel=1e-12)


@pytest.mark.parametrize("rule", sorted(RULES))
def test_terminal_feedback_has_no_bootstrap(rule):
    values = DenseQTable(1, 2)
    values.add(0, 0, 0.5)
    learner = make_learner(rule, values, alpha=0.5, gamma=0.75)
    learner.start(0, 0)
    assert Feedback.terminal(2.0) == Feedback(2.0, 0.0, 0.0)
    # δ = r − Q = 2 − 0.5 = 1.5;  Q = 0.5 + 0.5·1.5 = 1.25
    assert learner.receive(Feedback.terminal(2.0)) == 1.5
    learner.learn()
    assert values.get(0, 0) == 1.25


@pytest.mark.parametrize("rule", sorted(RULES))
@pytest.mark.parametrize("order", ["forward", "reversed"])
def test_messages_of_a_step_share_the_same_current_value(rule, order):
    values = DenseQTable(1, 2)
    values.add(0, 0, 0.5)
    learner = make_learner(rule, values, alpha=0.5, gamma=0.75)
    learner.start(0, 0)
    messages = [(Feedback(1.0, 2.0, 2.0), 1.0), (Feedback(0.0, 0.0, 0.0), 0.5)]
    if order == "reversed":
        messages.reverse()
    errors = [learner.receive(feedback, weight) for feedback, weight in messages]
    # δ₁ = 1 + 0.75·2 − 0.5 = 2.0 (weight 1);  δ₂ = 0 + 0 − 0.5 = −0.5 (weight 0.5), both against
    # Q = 0.5.  ΔQ = α·Σ w·δ = 0.5·(2.0 − 0.25) = 0.875
    assert sorted(errors) == [-0.5, 2.0]
    # Weighted mean |δ| = (1·2.0 + 0.5·0.5) / 1.5 = 2.25 / 1.5 = 1.5 (exact).
    assert learner.learn() == 1.5
    assert values.get(0, 0) == 1.375


def test_learn_without_messages_changes_nothing():
    values = DenseQTable(1, 2)
    values.add(0, 0, 0.5)
    learner = QLearning(values, alpha=0.5)
    learner.start(0, 0)
    assert learner.learn() == 0.0
    assert values.array.tolist() == [[0.5, 0.0]]


def test_zero_weight_message_changes_nothing():
    values = DenseQTable(1, 2)
    learner = QLearning(values, alpha=0.5)
    learner.start(0, 0)
    assert learner.receive(Feedback(4.0, 0.0, 0.0), 0.0) == 4.0
    assert learner.learn() == 0.0
    assert values.array.tolist() == [[0.0, 0.0]]


def test_learn_twice_applies_once():
    values = DenseQTable(1, 2)
    learner = Sarsa(values, alpha=0.5)
    learner.start(0, 1)
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()
    learner.learn()
    # δ = 1 − 0 = 1, ΔQ = 0.5, applied once.
    assert values.get(0, 1) == 0.5


@pytest.mark.parametrize("kind", TABLES)
def test_one_step_rules_keep_no_traces(kind):
    values = q_table(kind, 2, 2)
    for rule in ("q", "sarsa"):
        learner = make_learner(rule, values, alpha=0.5, trace_decay=0.9)
        for state, action in [(0, 0), (1, 0), (0, 1)]:
            learner.start(state, action)
            learner.receive(Feedback(1.0, 0.0, 0.0))
            learner.learn()
            assert learner.eligibility == {}


def test_current_feedback_reports_the_current_pair():
    values = DenseQTable(2, 3)
    values.add(1, 0, 0.25)
    values.add(1, 2, 0.75)
    learner = QLearning(values)
    learner.start(1, 0)
    assert learner.current_feedback(-1.0) == Feedback(-1.0, 0.25, 0.75)


# ---------------------------------------------------------------- trace cases by hand


def sarsa_lambda_three_steps(kind, traces):
    """SARSA(λ), α = 0.5, γ = 0.5, λ = 0.5 (γλ = 0.25); pairs P=(0,0), (1,0), P again."""
    values = q_table(kind, 2, 2)
    learner = SarsaLambda(values, alpha=0.5, gamma=0.5, trace_decay=0.5, traces=traces)
    seen = []
    # Step 1: P. No earlier pairs. δ₁ = 1 + 0.5·0 − Q(P)=0 = 1;  Q(P) = 0 + 0.5·1 = 0.5
    learner.start(0, 0)
    seen.append(learner.eligibility)
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()
    # Step 2: (1,0). P's trace: (0 + 1)·γλ = 0.25.
    # δ₂ = 2 − Q(1,0)=0 = 2;  αδ₂ = 1:  Q(P) += 1·0.25 → 0.75;  Q(1,0) += 1 → 1.0
    learner.start(1, 0)
    seen.append(learner.eligibility)
    learner.receive(Feedback(2.0, 0.0, 0.0))
    learner.learn()
    # Step 3: P again; (1,0) is marked and everything fades by 0.25.
    learner.start(0, 0)
    seen.append(learner.eligibility)
    # δ₃ = 1 − Q(P)=0.75 = 0.25;  αδ₃ = 0.125
    assert learner.receive(Feedback(1.0, 0.0, 0.0)) == 0.25
    learner.learn()
    return values, seen


@pytest.mark.parametrize("kind", TABLES)
def test_accumulating_traces_over_three_steps(kind):
    values, seen = sarsa_lambda_three_steps(kind, "accumulating")
    # Before step 3: e(P) = 0.25·0.25 = 0.0625 (its old visit), e(1,0) = 1·0.25 = 0.25; the
    # current visit of P adds its own 1 on top: P's total trace is 1.0625.
    assert seen == [{}, {(0, 0): 0.25}, {(0, 0): 0.0625, (1, 0): 0.25}]
    # Q(P)   = 0.75 + 0.125·0.0625 + 0.125·1 = 0.75 + 0.0078125 + 0.125 = 0.8828125
    # Q(1,0) = 1.0  + 0.125·0.25              = 1.03125
    assert values.get(0, 0) == 0.8828125
    assert values.get(1, 0) == 1.03125
    assert values.get(0, 1) == 0.0
    assert values.get(1, 1) == 0.0


@pytest.mark.parametrize("kind", TABLES)
def test_replacing_traces_over_three_steps(kind):
    values, seen = sarsa_lambda_three_steps(kind, "replacing")
    # Before step 3: P's old trace is replaced by the visit (e = 1 via the current pair), so
    # only (1,0) remains among the earlier pairs.
    assert seen == [{}, {(0, 0): 0.25}, {(1, 0): 0.25}]
    # Q(P)   = 0.75 + 0.125·1    = 0.875
    # Q(1,0) = 1.0  + 0.125·0.25 = 1.03125
    assert values.get(0, 0) == 0.875
    assert values.get(1, 0) == 1.03125


@pytest.mark.parametrize("kind", TABLES)
@pytest.mark.parametrize("traces", ["accumulating", "replacing"])
def test_consecutive_revisit(kind, traces):
    values = q_table(kind, 2, 2)
    learner = SarsaLambda(values, alpha=0.5, gamma=0.5, trace_decay=0.5, traces=traces)
    learner.start(0, 0)
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()  # Q(P) = 0.5
    learner.start(0, 0)
    # δ = 1 − 0.5 = 0.5, αδ = 0.25.
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()
    if traces == "accumulating":
        # e(P) = 0.25 + 1:  Q(P) = 0.5 + 0.25·1.25 = 0.8125
        assert values.get(0, 0) == 0.8125
    else:
        # e(P) = 1:  Q(P) = 0.5 + 0.25 = 0.75
        assert values.get(0, 0) == 0.75


def watkins_two_steps(kind):
    """Watkins-Q(λ), α = 0.5, γ = 0.5, λ = 0.5: steps (0,0) then (1,0); as in SARSA(λ) above.

    After them Q(0,0) = 0.75, Q(1,0) = 1.0, and e(0,0) = 0.25 before step 2's mark.
    """
    values = q_table(kind, 2, 2)
    learner = WatkinsQLambda(values, alpha=0.5, gamma=0.5, trace_decay=0.5)
    learner.start(0, 0, True)
    learner.receive(Feedback(1.0, 0.0, 0.0))  # δ = 1 (best value 0 here)
    learner.learn()
    learner.start(1, 0, True)
    learner.receive(Feedback(2.0, 0.0, 0.0))  # δ = 2
    learner.learn()
    assert values.get(0, 0) == 0.75
    assert values.get(1, 0) == 1.0
    return values, learner


@pytest.mark.parametrize("kind", TABLES)
def test_watkins_exploratory_choice_cuts_the_traces(kind):
    values, learner = watkins_two_steps(kind)
    # Step 3 chooses (1,1) with Q = 0 < Q(1,0) = 1: exploratory, greedy=False.
    learner.start(1, 1, False)
    assert learner.eligibility == {}
    # δ = 1 − 0 = 1: only (1,1) learns, Q(1,1) = 0.5; earlier pairs keep their values.
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()
    assert values.get(1, 1) == 0.5
    assert values.get(0, 0) == 0.75
    assert values.get(1, 0) == 1.0


@pytest.mark.parametrize("kind", TABLES)
def test_watkins_greedy_choice_fades_the_traces(kind):
    values, learner = watkins_two_steps(kind)
    # The same step 3 flagged greedy: traces fade by γλ = 0.25 instead of being cut.
    learner.start(1, 1, True)
    assert learner.eligibility == {(0, 0): 0.0625, (1, 0): 0.25}
    # δ = 1, αδ = 0.5:  Q(0,0) = 0.75 + 0.5·0.0625 = 0.78125;  Q(1,0) = 1 + 0.5·0.25 = 1.125
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()
    assert values.get(1, 1) == 0.5
    assert values.get(0, 0) == 0.78125
    assert values.get(1, 0) == 1.125


@pytest.mark.parametrize("rule", [SarsaLambda, PengQLambda])
def test_sarsa_lambda_and_peng_ignore_the_greedy_flag(rule):
    values = DenseQTable(2, 2)
    learner = rule(values, alpha=0.5, gamma=0.5, trace_decay=0.5)
    learner.start(0, 0, True)
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()
    learner.start(1, 0, False)
    assert learner.eligibility == {(0, 0): 0.25}


def test_watkins_cut_also_drops_the_just_finished_pair():
    values = DenseQTable(2, 2)
    learner = WatkinsQLambda(values, alpha=0.5, gamma=0.5, trace_decay=0.5)
    learner.start(0, 0, True)
    learner.start(1, 0, False)
    assert learner.eligibility == {}
    # …and the cut is not sticky: the next greedy step traces (1,0) again.
    learner.start(1, 1, True)
    assert learner.eligibility == {(1, 0): 0.25}


def peng_setup(kind, rule):
    values = q_table(kind, 2, 2)
    values.add(1, 0, 0.5)
    values.add(1, 1, 2.0)
    learner = rule(values, alpha=0.5, gamma=0.5, trace_decay=0.5)
    # Step 1: (0,0), δ = 1 + 0.5·0 − 0 = 1, Q(0,0) = 0.5 (no earlier pairs).
    learner.start(0, 0)
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()
    assert values.get(0, 0) == 0.5
    # Step 2: (1,0) with Q(1,0) = 0.5 while max Q(1,·) = 2; e(0,0) = 0.25.
    learner.start(1, 0)
    assert learner.eligibility == {(0, 0): 0.25}
    return values, learner


@pytest.mark.parametrize("kind", TABLES)
def test_peng_earlier_pairs_learn_from_the_state_value_error(kind):
    values, learner = peng_setup(kind, PengQLambda)
    # Message r = 1, best next value v = 1.0:
    #   current pair:  δ  = r + γv − Q(s_t,a_t)   = 1 + 0.5 − 0.5 = 1.0
    #   earlier pairs: δ' = r + γv − max Q(s_t,·) = 1 + 0.5 − 2.0 = −0.5
    assert learner.receive(Feedback(1.0, 0.0, 1.0)) == 1.0
    assert learner.learn() == 1.0
    # Q(0,0) = 0.5 + α·δ'·e = 0.5 + 0.5·(−0.5)·0.25 = 0.4375
    # Q(1,0) = 0.5 + α·δ    = 0.5 + 0.5·1.0         = 1.0
    assert values.get(0, 0) == 0.4375
    assert values.get(1, 0) == 1.0
    assert values.get(1, 1) == 2.0


@pytest.mark.parametrize("kind", TABLES)
def test_watkins_earlier_pairs_learn_from_the_same_error(kind):
    # The same two steps under Watkins-Q(λ) (a contrast to Peng's): earlier pairs get δ too.
    values, learner = peng_setup(kind, WatkinsQLambda)
    learner.receive(Feedback(1.0, 0.0, 1.0))
    learner.learn()
    # Q(0,0) = 0.5 + 0.5·1.0·0.25 = 0.625;  Q(1,0) = 1.0
    assert values.get(0, 0) == 0.625
    assert values.get(1, 0) == 1.0


@pytest.mark.parametrize("kind", TABLES)
def test_peng_revisited_current_pair_gets_both_errors(kind):
    values = q_table(kind, 2, 2)
    values.add(0, 1, 2.0)
    learner = PengQLambda(values, alpha=0.5, gamma=0.5, trace_decay=0.5)
    learner.start(0, 0)
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()  # Q(0,0) = 0.5
    learner.start(0, 0)  # its old visit: e = 0.25; the current visit counts once more
    # δ = 1 + 0.5·1 − 0.5 = 1.0 (current visit);  δ' = 1 + 0.5·1 − 2.0 = −0.5 (old visit)
    learner.receive(Feedback(1.0, 0.0, 1.0))
    learner.learn()
    # Q(0,0) = 0.5 + 0.5·(−0.5)·0.25 + 0.5·1.0 = 0.5 − 0.0625 + 0.5 = 0.9375
    assert values.get(0, 0) == 0.9375


@pytest.mark.parametrize("kind", TABLES)
def test_trace_weighted_by_influence(kind):
    # Two messages (weights 1 and 0.5) move the earlier pairs by the same Σ w·α·δ as the
    # current one.
    values = q_table(kind, 2, 2)
    learner = SarsaLambda(values, alpha=0.5, gamma=0.5, trace_decay=0.5)
    learner.start(0, 0)
    learner.start(1, 0)  # e(0,0) = 0.25, no learning at step 1
    learner.receive(Feedback(1.0, 0.0, 0.0), 1.0)  # δ = 1
    learner.receive(Feedback(2.0, 0.0, 0.0), 0.5)  # δ = 2
    learner.learn()
    # Σ w·α·δ = 1·0.5·1 + 0.5·0.5·2 = 1.0:  Q(1,0) = 1.0;  Q(0,0) = 1.0·0.25 = 0.25
    assert values.get(1, 0) == 1.0
    assert values.get(0, 0) == 0.25


@pytest.mark.parametrize("kind", TABLES)
def test_end_episode_forgets_traces_and_pair(kind):
    values = q_table(kind, 2, 2)
    learner = SarsaLambda(values, alpha=0.5, gamma=0.5, trace_decay=0.5)
    learner.start(0, 0)
    learner.start(1, 0)
    assert learner.eligibility == {(0, 0): 0.25}
    learner.end_episode()
    assert learner.state is None
    assert learner.eligibility == {}
    learner.start(1, 1)  # no previous pair to mark
    assert learner.eligibility == {}


def test_sparse_traces_below_cutoff_are_dropped():
    values = SparseQTable(2)
    learner = SarsaLambda(values, gamma=0.5, trace_decay=0.5, trace_cutoff=0.01)
    learner.start(0, 0)
    learner.start(0, 1)  # e(0,0) = 0.25
    learner.start(0, 1)  # e(0,0) = 0.0625, e(0,1) = 0.25
    learner.start(0, 1)  # e(0,0) = 0.015625, e(0,1) = 0.3125
    assert learner.eligibility == {(0, 0): 0.015625, (0, 1): 0.3125}
    learner.start(0, 1)  # e(0,0) = 0.00390625 < 0.01: dropped
    assert learner.eligibility == {(0, 1): 0.328125}


# ----------------------------------------------------------------- λ = 0 is one-step


def drive_random(learner, seed, n_steps=3000, n_states=6, n_actions=3):
    """A long seeded sequence of start / receive×k / learn calls, with episode ends."""
    rng = np.random.default_rng(seed)
    log = []
    for _ in range(n_steps):
        state = int(rng.integers(n_states))
        action = int(rng.integers(n_actions))
        learner.start(state, action, bool(rng.random() < 0.7))
        for _ in range(int(rng.integers(0, 4))):
            feedback = Feedback(*rng.normal(size=3).tolist())
            weight = float(rng.choice([1.0, 0.6, 0.36, 0.0]))
            log.append(learner.receive(feedback, weight))
        log.append(learner.learn())
        if rng.random() < 0.05:
            learner.end_episode()
    return log


def initial_table(kind, seed=1, n_states=6, n_actions=3):
    start = np.random.default_rng(seed).normal(size=(n_states, n_actions))
    values = DenseQTable(n_states, n_actions) if kind == "dense" else SparseQTable(n_actions)
    for s in range(n_states):
        for a in range(n_actions):
            values.add(s, a, float(start[s, a]))
    return values


def as_array(values, n_states=6):
    return np.array([values.row(s) for s in range(n_states)])


@pytest.mark.parametrize("kind", TABLES)
@pytest.mark.parametrize("traces", ["accumulating", "replacing"])
@pytest.mark.parametrize(
    ("rule", "one_step"),
    [(SarsaLambda, Sarsa), (WatkinsQLambda, QLearning), (PengQLambda, QLearning)],
    ids=["sarsa-lambda", "watkins", "peng"],
)
def test_lambda_zero_is_bit_identical_to_one_step(kind, traces, rule, one_step):
    parameters = {"alpha": 0.3, "gamma": 0.9, "traces": traces}
    zero = initial_table(kind)
    reference = initial_table(kind)
    log_zero = drive_random(rule(zero, trace_decay=0.0, **parameters), seed=5)
    log_reference = drive_random(one_step(reference, **parameters), seed=5)
    assert log_zero == log_reference
    assert np.array_equal(as_array(zero), as_array(reference))
    # The sequence does exercise traces: with λ = 0.9 the result differs.
    traced = initial_table(kind)
    drive_random(rule(traced, trace_decay=0.9, **parameters), seed=5)
    assert not np.allclose(as_array(traced), as_array(reference))


@pytest.mark.parametrize("traces", ["accumulating", "replacing"])
@pytest.mark.parametrize("rule", [SarsaLambda, WatkinsQLambda, PengQLambda])
def test_dense_and_sparse_learners_agree_bit_for_bit_without_cutoff(rule, traces):
    # The two trace stores (array vs dict) do the same arithmetic per pair; with no cutoff they
    # must give identical errors and tables over a long sequence with λ = 0.9.
    parameters = {"alpha": 0.3, "gamma": 0.9, "trace_decay": 0.9, "traces": traces}
    dense = initial_table("dense")
    sparse = initial_table("sparse")
    log_dense = drive_random(rule(dense, trace_cutoff=0.0, **parameters), seed=6)
    log_sparse = drive_random(rule(sparse, trace_cutoff=0.0, **parameters), seed=6)
    assert log_dense == log_sparse
    assert np.array_equal(as_array(dense), as_array(sparse))


# ---------------------------------------------------------------- known-answer MDPs


def run_episode(learner, policy, step, start_state, rng, first_action=None, max_steps=1000):
    """Ordinary temporal TD: start → (act, receive, learn, start next) … → terminal."""
    values = learner.values
    state = start_state
    if first_action is None:
        action, greedy = policy.select(values, state, rng)
    else:
        action, greedy = first_action, values.is_greedy(state, first_action)
    learner.start(state, action, greedy)
    for _ in range(max_steps):
        next_state, reward, done = step(state, action)
        if done:
            learner.receive(Feedback.terminal(reward), 1.0)
            learner.learn()
            break
        next_action, next_greedy = policy.select(values, next_state, rng)
        feedback = Feedback(reward, values.get(next_state, next_action), values.best(next_state))
        learner.receive(feedback, 1.0)
        learner.learn()
        learner.start(next_state, next_action, next_greedy)
        state, action = next_state, next_action
    learner.end_episode()


CHAIN_LENGTH = 5  # states 0..4; reaching 4 ends the episode with reward 1
LEFT, RIGHT = 0, 1


def chain_step(state, action):
    next_state = min(state + 1, CHAIN_LENGTH - 1) if action == RIGHT else max(state - 1, 0)
    done = next_state == CHAIN_LENGTH - 1
    return next_state, (1.0 if done else 0.0), done


def chain_optimum(gamma):
    """Q*(s, right) = γ^(distance−1), distance = 4 − s; left first loses one step (or stays)."""
    q = np.zeros((CHAIN_LENGTH - 1, 2))
    for s in range(CHAIN_LENGTH - 1):
        q[s, RIGHT] = gamma ** (CHAIN_LENGTH - 1 - s - 1)
        left = max(s - 1, 0)
        q[s, LEFT] = gamma * gamma ** (CHAIN_LENGTH - 1 - left - 1)
    return q


def test_chain_optimum_closed_form():
    # γ = 0.9: right from 3 reaches the end (1), from 2 one step later (0.9), …; left from 0
    # stays at 0, so Q*(0, left) = γ·V*(0) = 0.9·0.729.
    q = chain_optimum(0.9)
    assert q[:, RIGHT] == pytest.approx([0.729, 0.81, 0.9, 1.0], rel=1e-12)
    assert q[:, LEFT] == pytest.approx([0.6561, 0.6561, 0.729, 0.81], rel=1e-12)


@pytest.mark.parametrize("rule", sorted(RULES))
@pytest.mark.parametrize("traces", ["accumulating", "replacing"])
def test_chain_converges_to_closed_form(rule, traces):
    # Exploring starts (random first state and action) then greedy actions: every pair keeps
    # being tried and every rule's fixed point is Q* (a greedy SARSA is Q-learning here).
    gamma = 0.9
    values = DenseQTable(CHAIN_LENGTH, 2)
    learner = make_learner(rule, values, alpha=0.5, gamma=gamma, trace_decay=0.8, traces=traces)
    policy = EpsilonGreedy(0.0)
    rng = np.random.default_rng(0)
    for _ in range(400):
        start = int(rng.integers(CHAIN_LENGTH - 1))
        run_episode(learner, policy, chain_step, start, rng, first_action=int(rng.integers(2)))
    # Deterministic transitions and rewards: the error shrinks geometrically; 1e-6 is far
    # below the gaps between the Q* values (≥ 0.07).
    assert values.array[: CHAIN_LENGTH - 1] == pytest.approx(chain_optimum(gamma), abs=1e-6)
    # The terminal state is never a current pair.
    assert values.array[CHAIN_LENGTH - 1].tolist() == [0.0, 0.0]


@pytest.mark.parametrize("rule", ["q", "watkins-q-lambda"])
def test_chain_off_policy_rules_learn_q_star_while_exploring(rule):
    gamma = 0.9
    values = DenseQTable(CHAIN_LENGTH, 2)
    learner = make_learner(rule, values, alpha=0.5, gamma=gamma, trace_decay=0.8)
    rng = np.random.default_rng(1)
    for _ in range(300):
        run_episode(learner, EpsilonGreedy(0.5), chain_step, 0, rng)
    assert values.array[: CHAIN_LENGTH - 1] == pytest.approx(chain_optimum(gamma), abs=1e-6)


def test_chain_on_policy_sarsa_learns_the_exploring_policy_values():
    # Contrast: SARSA while exploring with ε = 0.5 learns Q^π < Q* for "right" at state 0
    # (the exploring policy wanders), so the previous test is not vacuous for Q-style rules.
    gamma = 0.9
    values = DenseQTable(CHAIN_LENGTH, 2)
    learner = Sarsa(values, alpha=0.1, gamma=gamma)
    rng = np.random.default_rng(1)
    for _ in range(1000):
        run_episode(learner, EpsilonGreedy(0.5), chain_step, 0, rng)
    assert values.get(0, RIGHT) < chain_optimum(gamma)[0, RIGHT] - 0.05


# Cliff walking (Sutton & Barto, example 6.6): 4×12, start bottom-left, goal bottom-right,
# the cliff between them; −1 per step, −100 and back to start for stepping into the cliff.
ROWS, COLUMNS = 4, 12
START, GOAL = (3, 0), (3, 11)
MOVES = [(-1, 0), (0, 1), (1, 0), (0, -1)]  # up, right, down, left


def cliff_index(cell):
    return cell[0] * COLUMNS + cell[1]


def cliff_cell(index):
    return divmod(index, COLUMNS)


def cliff_step(state, action):
    row, column = cliff_cell(state)
    d_row, d_column = MOVES[action]
    row = min(max(row + d_row, 0), ROWS - 1)
    column = min(max(column + d_column, 0), COLUMNS - 1)
    if row == 3 and 1 <= column <= 10:
        return cliff_index(START), -100.0, False
    return cliff_index((row, column)), -1.0, (row, column) == GOAL


def greedy_path(values, max_steps=100):
    state = cliff_index(START)
    path = [cliff_cell(state)]
    rng = np.random.default_rng(0)
    for _ in range(max_steps):
        state, reward, done = cliff_step(state, values.greedy_action(state, rng))
        path.append(cliff_cell(state))
        assert reward == -1.0, "the greedy path fell off the cliff"
        if done:
            return path
    raise AssertionError("the greedy path never reaches the goal")


def train_cliff(rule, seed, episodes=500):
    values = DenseQTable(ROWS * COLUMNS, 4)
    learner = make_learner(rule, values, alpha=0.5, gamma=1.0)
    policy = EpsilonGreedy(0.1)
    rng = np.random.default_rng(seed)
    for _ in range(episodes):
        run_episode(learner, policy, cliff_step, cliff_index(START), rng)
    return values


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cliff_q_learning_walks_the_edge(seed):
    path = greedy_path(train_cliff("q", seed))
    # Optimal: up, 11 × right along row 2, down: 13 steps.
    assert len(path) - 1 == 13
    assert path == [(3, 0)] + [(2, c) for c in range(12)] + [(3, 11)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cliff_sarsa_takes_the_safer_path(seed):
    path = greedy_path(train_cliff("sarsa", seed))
    # Longer than the edge path: it climbs at least two rows away from the cliff, and walks at
    # most one step along the row next to it (Q-learning's path walks 11).
    assert len(path) - 1 > 13
    assert min(row for row, _ in path) <= 1
    along_edge = sum(a[0] == b[0] == 2 for a, b in itertools.pairwise(path))
    assert along_edge <= 1


# ----------------------------------------------------------------------- bad input

BAD_UNIT_INTERVAL = [-0.1, 1.5, float("nan"), float("inf"), float("-inf")]


@pytest.mark.parametrize("alpha", [0, 0.0, -0.1, 1.5, float("nan"), float("inf")])
def test_bad_alpha(alpha):
    with pytest.raises(ValueError, match="alpha"):
        QLearning(DenseQTable(1, 2), alpha=alpha)


def test_alpha_one_is_allowed():
    assert QLearning(DenseQTable(1, 2), alpha=1).alpha == 1.0


@pytest.mark.parametrize("gamma", BAD_UNIT_INTERVAL)
def test_bad_gamma(gamma):
    with pytest.raises(ValueError, match="gamma"):
        Sarsa(DenseQTable(1, 2), gamma=gamma)


@pytest.mark.parametrize("trace_decay", BAD_UNIT_INTERVAL)
def test_bad_trace_decay(trace_decay):
    with pytest.raises(ValueError, match="trace_decay"):
        SarsaLambda(DenseQTable(1, 2), trace_decay=trace_decay)


@pytest.mark.parametrize("trace_cutoff", [-1e-4, 2.0, float("nan")])
def test_bad_trace_cutoff(trace_cutoff):
    with pytest.raises(ValueError, match="trace_cutoff"):
        SarsaLambda(DenseQTable(1, 2), trace_cutoff=trace_cutoff)


@pytest.mark.parametrize("epsilon", BAD_UNIT_INTERVAL)
def test_bad_epsilon(epsilon):
    with pytest.raises(ValueError, match="epsilon"):
        EpsilonGreedy(epsilon)


@pytest.mark.parametrize("temperature", [0.0, -0.5, float("nan"), float("inf")])
def test_bad_temperature(temperature):
    with pytest.raises(ValueError, match="temperature"):
        Softmax(temperature)


def test_unknown_rule():
    with pytest.raises(ValueError, match="rule"):
        make_learner("expected-sarsa", DenseQTable(1, 2))


@pytest.mark.parametrize("traces", ["dutch", "", None])
def test_unknown_traces_kind(traces):
    with pytest.raises(ValueError, match="traces"):
        SarsaLambda(DenseQTable(1, 2), traces=traces)


@pytest.mark.parametrize(
    ("name", "value"),
    [("alpha", "0.1"), ("gamma", None), ("trace_decay", True), ("trace_cutoff", [0.1])],
)
def test_non_numbers_are_type_errors(name, value):
    with pytest.raises(TypeError, match=name):
        make_learner("sarsa-lambda", DenseQTable(1, 2), **{name: value})


def test_make_learner_passes_parameters():
    learner = make_learner(
        "watkins-q-lambda", DenseQTable(1, 2), alpha=0.25, gamma=0.5, trace_decay=0.75
    )
    assert type(learner) is WatkinsQLambda
    assert (learner.alpha, learner.gamma, learner.trace_decay) == (0.25, 0.5, 0.75)
    assert learner.traces == "accumulating"


@pytest.mark.parametrize("kind", TABLES)
def test_accumulating_and_replacing_differ_on_a_revisit_with_another_pair_between(kind):
    """Pairs A=(0,0), B=(1,0), A, C=(1,1); SARSA(λ), α = 0.5, γ = 0.5, λ = 0.5 (γλ = 0.25).

    Rewards are 0 and every next value 0, so only traces tell the rules apart: A's trace
    when C starts is 0.25·(1 + 0.0625) accumulating and 0.25·1 replacing.
    """
    seen = {}
    for traces in ("accumulating", "replacing"):
        learner = SarsaLambda(
            q_table(kind, 2, 2), alpha=0.5, gamma=0.5, trace_decay=0.5, traces=traces
        )
        for state, action in ((0, 0), (1, 0), (0, 0), (1, 1)):
            learner.start(state, action)
            learner.receive(Feedback(0.0, 0.0, 0.0))
            learner.learn()
        seen[traces] = learner.eligibility
    # Accumulating: A fades to 0.25, then 0.0625 when A starts again; its second visit adds 1
    # when C starts (1.0625) and fades by 0.25: 0.265625. B: 1·0.25·0.25 = 0.0625.
    assert seen["accumulating"] == {(0, 0): 0.265625, (1, 0): 0.0625}
    # Replacing: A's old trace is dropped at its revisit; its new visit is 1, faded: 0.25.
    assert seen["replacing"] == {(0, 0): 0.25, (1, 0): 0.0625}


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from([("sarsa-lambda", "sarsa"), ("watkins-q-lambda", "q"), ("peng-q-lambda", "q")]),
    st.integers(0, 2**32 - 1),
    st.sampled_from(["accumulating", "replacing"]),
)
def test_lambda_zero_is_the_one_step_rule(pair, seed, traces):
    tables = []
    for name in pair:
        rng = np.random.default_rng(seed)
        values = DenseQTable(4, 3)
        learner = RULES[name](values, alpha=0.3, gamma=0.9, trace_decay=0.0, traces=traces)
        for _ in range(50):
            learner.start(int(rng.integers(4)), int(rng.integers(3)), bool(rng.random() < 0.7))
            for _ in range(int(rng.integers(1, 4))):
                learner.receive(Feedback(*rng.normal(size=3).tolist()), float(rng.random()))
            learner.learn()
        tables.append(values.array)
    assert np.array_equal(tables[0], tables[1])
