"""RTD on a 3-agent chain A → B → C → T in a Mesa model, checked against eq. (4)–(9) by hand.

Agents observe fixed states and their actions do nothing; their dense tables hold chosen
numbers and ε = 0, so every chosen action and every update is known in advance. All numbers are
binary fractions (α = 0.5, γ ∈ {0.25, 0.5, 0.75}, influence decay 0.5), so Q values are compared
with ==. The JointAgent and CompositeAction are tested in ``test_joint.py``.
"""

import mesa
import pytest

from mesa_rtd import (
    DenseQTable,
    EpsilonGreedy,
    Feedback,
    InfluenceActivation,
    InfluenceGraph,
    QLearning,
    Sarsa,
)
from tests.helpers import Fixed

ALPHA = 0.5
S_A, S_B, S_C = 1, 0, 1  # the agents' fixed states


def values_with(state, row, n_states=2):
    table = DenseQTable(n_states, len(row))
    for action, value in enumerate(row):
        table.add(state, action, value)
    return table


def agent(model, name, state, row, rule=Sarsa, gamma=0.75, decay=0.5, log=None):
    learner = rule(values_with(state, row), alpha=ALPHA, gamma=gamma)
    return Fixed(
        model,
        name,
        state,
        log=log,
        learner=learner,
        policy=EpsilonGreedy(0.0),
        influence_decay=decay,
    )


def chain(rules=(Sarsa, Sarsa, Sarsa), gammas=(0.75, 0.75, 0.75), decay=0.5, log=None, **kw):
    """A → B → C → T; returns (model, A, B, C, T, activation)."""
    model = mesa.Model(rng=0)
    a = agent(model, "A", S_A, [0.0, 0.25, 2.0], rules[0], gammas[0], decay, log)
    b = agent(model, "B", S_B, [0.5, 0.0, 0.25], rules[1], gammas[1], decay, log)
    c = agent(model, "C", S_C, [0.25, 1.0, 0.5], rules[2], gammas[2], decay, log)
    t = Fixed(model, "T", 0, log=log)  # the terminal segment: no learner
    # Edges listed out of order: the acting order must come from the graph, not the listing.
    graph = InfluenceGraph([(c, t), (b, c), (a, b)])
    return model, a, b, c, t, InfluenceActivation(graph, **kw)


def q(agent_, state, action):
    return agent_.learner.values.get(state, action)


# ------------------------------------------------------------------------ structure


def test_chain_structure():
    _, a, b, c, t, activation = chain()
    assert activation.acting_order() == (a, b, c)
    assert activation.feedback_order() == (c, b, a)
    # C hears no learning agent downstream (T does not learn): it faces the environment.
    assert activation.environment_facing == (c,)
    assert activation.upstream == {c: ((b, 1), (a, 2)), b: ((a, 1),), a: ()}
    assert t not in activation.agents


def test_greedy_choices_start_the_learners():
    _, a, b, c, _, activation = chain()
    activation.act()
    # ε = 0: each takes the maximum of its row.
    assert (a.learner.state, a.learner.action) == (S_A, 2)
    assert (b.learner.state, b.learner.action) == (S_B, 0)
    assert (c.learner.state, c.learner.action) == (S_C, 1)
    assert (a.performed, b.performed, c.performed) == ([2], [0], [1])


# ---------------------------------------------------------------- eq. (6)–(9) by hand


def test_sarsa_chain_update_matches_equations_6_to_9():
    _, a, b, c, _, activation = chain()
    activation.act()  # a = 2, b = 0, c = 1
    mean_error = activation.feed_back(1.0, terminal=False)

    # C (environment-facing), SARSA with ε = 0: its next value is the policy's expected value of
    # its current state, (1 − 0)·max Q_C(s_c,·) + 0·mean = 1.0.
    #   δ_C = r + γ·1.0 − Q_C(s_c,c) = 1 + 0.75·1.0 − 1.0 = 0.75
    #   Q_C(s_c,c) = 1.0 + 0.5·0.75 = 1.375
    assert q(c, S_C, 1) == 1.375
    assert c.last_rtd_error == 0.75

    # C sends r + γ·Q_C(s_c,c) with its value AFTER its update (1.375), to B (d=1) and A (d=2).
    # B, eq. (7):  δ_BC = 1 + 0.75·1.375 − Q_B(s_b,b)=0.5 = 1 + 1.03125 − 0.5 = 1.53125
    #   Q_B(s_b,b) = 0.5 + 0.5·1·1.53125 = 0.5 + 0.765625 = 1.265625
    assert q(b, S_B, 0) == 1.265625
    assert b.last_rtd_error == 1.53125

    # A, eq. (8), weight i(2) = 0.5:  δ_AC = 1 + 0.75·1.375 − 2.0 = 0.03125
    # A, eq. (6), weight i(1) = 1, B's value after its update (1.265625):
    #   δ_AB = 1 + 0.75·1.265625 − 2.0 = 1 + 0.94921875 − 2.0 = −0.05078125
    # Both against the same Q_A(s_a,a) = 2.0, summed:
    #   ΔQ_A = 0.5·(0.5·0.03125 + 1·(−0.05078125)) = 0.5·(−0.03515625) = −0.017578125
    #   Q_A(s_a,a) = 2.0 − 0.017578125 = 1.982421875
    assert q(a, S_A, 2) == 1.982421875
    # Weighted mean |δ| = (0.5·0.03125 + 1·0.05078125) / 1.5 (a division by 3: approx).
    assert a.last_rtd_error == pytest.approx((0.5 * 0.03125 + 0.05078125) / 1.5, rel=1e-12)
    assert mean_error == pytest.approx(
        (0.75 + 1.53125 + (0.5 * 0.03125 + 0.05078125) / 1.5) / 3, rel=1e-12
    )

    # Nothing else in the tables moved.
    assert a.learner.values.row(S_A).tolist() == [0.0, 0.25, 1.982421875]
    assert b.learner.values.row(S_B).tolist() == [1.265625, 0.0, 0.25]
    assert c.learner.values.row(S_C).tolist() == [0.25, 1.375, 0.5]
    for agent_, other in ((a, 0), (b, 1), (c, 0)):
        assert agent_.learner.values.row(other).tolist() == [0.0, 0.0, 0.0]


def test_mixed_rules_each_use_their_own_next_value_and_gamma():
    # C and B are Q-learners (best value), A is SARSA (chosen value); γ_C = 0.75, γ_B = 0.5,
    # γ_A = 0.25. C's row is [1.0, 0.875, 0.0] so that its update costs c = 0 the maximum.
    _, a, b, c, _, activation = chain(rules=(Sarsa, QLearning, QLearning), gammas=(0.25, 0.5, 0.75))
    c.learner.values.array[S_C] = [1.0, 0.875, 0.0]
    activation.act()
    assert c.learner.action == 0
    activation.feed_back(-1.0)

    # C: δ_C = −1 + 0.75·max Q_C(s_c,·)=1.0 − 1.0 = −1.25;  Q_C(s_c,0) = 1.0 − 0.625 = 0.375
    assert q(c, S_C, 0) == 0.375
    # C's message after its update: chosen 0.375, best max(0.375, 0.875, 0) = 0.875.
    assert c.feedback(-1.0) == Feedback(-1.0, 0.375, 0.875)

    # B (Q-learning, γ 0.5) bootstraps from the best: δ_BC = −1 + 0.5·0.875 − 0.5 = −1.0625
    #   Q_B(s_b,0) = 0.5 − 0.53125 = −0.03125;  B's message: chosen −0.03125, best 0.25
    assert q(b, S_B, 0) == -0.03125
    assert b.feedback(-1.0) == Feedback(-1.0, -0.03125, 0.25)

    # A (SARSA, γ 0.25) bootstraps from the chosen values:
    #   from C (d=2, w=0.5): δ_AC = −1 + 0.25·0.375 − 2.0 = −2.90625
    #   from B (d=1, w=1):   δ_AB = −1 + 0.25·(−0.03125) − 2.0 = −3.0078125
    #   ΔQ_A = 0.5·(0.5·(−2.90625) + (−3.0078125)) = 0.5·(−4.4609375) = −2.23046875
    #   Q_A(s_a,2) = 2.0 − 2.23046875 = −0.23046875
    assert q(a, S_A, 2) == -0.23046875


def test_terminal_feedback_gives_c_only_the_reward():
    _, a, b, c, _, activation = chain()
    activation.act()
    activation.feed_back(1.0, terminal=True)
    # δ_C = r − Q_C = 1 − 1.0 = 0;  Q_C stays 1.0, so C's message is r + γ·1.0 to B:
    #   δ_BC = 1 + 0.75·1.0 − 0.5 = 1.25;  Q_B = 0.5 + 0.625 = 1.125
    assert q(c, S_C, 1) == 1.0
    assert c.last_rtd_error == 0.0
    assert q(b, S_B, 0) == 1.125
    # A: δ_AC = 1 + 0.75 − 2 = −0.25 (w 0.5);  δ_AB = 1 + 0.75·1.125 − 2 = −0.15625 (w 1)
    #   ΔQ_A = 0.5·(−0.125 − 0.15625) = −0.140625;  Q_A = 1.859375
    assert q(a, S_A, 2) == 1.859375


def test_environment_feedback_bootstraps_from_the_state_observed_after_acting():
    _, _a, b, c, _, activation = chain()
    c.learner.values.array[0] = [0.0, 2.0, 0.0]  # C's row for the state it moves to

    def perform_and_move(action):
        c.performed.append(action)
        c.fixed_state = 0

    c.perform = perform_and_move
    activation.act()
    assert c.learner.state == S_C
    activation.feed_back(1.0)
    # The pair is still (s_c = 1, c = 1); the next value is max Q_C(0,·) = 2.0:
    #   δ_C = 1 + 0.75·2.0 − 1.0 = 1.5;  Q_C(1,1) = 1.0 + 0.75 = 1.75
    assert q(c, S_C, 1) == 1.75
    assert q(c, 0, 1) == 2.0
    # The message to B carries the pair's value 1.75:
    #   δ_BC = 1 + 0.75·1.75 − 0.5 = 1.8125;  Q_B = 0.5 + 0.90625 = 1.40625
    assert q(b, S_B, 0) == 1.40625


def test_environment_feedback_uses_the_policys_expected_value():
    model = mesa.Model(rng=0)
    c = Fixed(
        model,
        "C",
        S_C,
        learner=Sarsa(values_with(S_C, [0.25, 1.0, 0.25])),
        policy=EpsilonGreedy(0.5),
    )
    # Expected SARSA: (1 − 0.5)·1.0 + 0.5·mean(0.25, 1.0, 0.25)=0.5 = 0.75;  best 1.0
    assert c.environment_feedback(2.0, terminal=False) == Feedback(2.0, 0.75, 1.0)
    assert c.environment_feedback(2.0, terminal=True) == Feedback(2.0, 0.0, 0.0)


def test_agent_choose_starts_the_learner_without_the_activation():
    _model, a, *_ = chain()
    assert a.choose() == 2
    assert (a.learner.state, a.learner.action, a.learner.greedy) == (S_A, 2, True)
    # Hand-driven RTD: B's message arrives at A directly.
    # δ = 1 + 0.75·1.0 − 2.0 = −0.25;  Q_A = 2.0 + 0.5·(−0.25) = 1.875
    assert a.receive(Feedback(1.0, 1.0, 1.0), distance=1) == -0.25
    a.learn()
    assert q(a, S_A, 2) == 1.875


def test_distance_two_feedback_weight():
    _, a, *_ = chain(decay=0.5)
    assert [a.feedback_weight(d) for d in (1, 2, 3)] == [1.0, 0.5, 0.25]


# ---------------------------------------------------------------- variations


def test_max_distance_one_removes_c_to_a():
    _, a, b, c, _, activation = chain(max_distance=1)
    assert activation.upstream == {c: ((b, 1),), b: ((a, 1),), a: ()}
    assert activation.environment_facing == (c,)
    activation.act()
    activation.feed_back(1.0)
    # C and B as in the full case: 1.375 and 1.265625. A hears only B:
    #   ΔQ_A = 0.5·(−0.05078125) = −0.025390625;  Q_A = 1.974609375
    assert q(c, S_C, 1) == 1.375
    assert q(b, S_B, 0) == 1.265625
    assert q(a, S_A, 2) == 1.974609375
    assert a.last_rtd_error == 0.05078125


def test_max_distance_zero_makes_every_agent_environment_facing():
    _, a, b, c, _, activation = chain(max_distance=0)
    assert activation.environment_facing == (a, b, c)
    assert activation.upstream == {a: (), b: (), c: ()}
    activation.act()
    activation.feed_back(1.0)
    # Each learns alone: δ = r + γ·max Q(s,·) − Q(s,chosen)  (SARSA with ε = 0: expected = max)
    #   A: 1 + 0.75·2.0 − 2.0 = 0.5      → Q_A = 2.0 + 0.25   = 2.25
    #   B: 1 + 0.75·0.5 − 0.5 = 0.875    → Q_B = 0.5 + 0.4375 = 0.9375
    #   C: 1 + 0.75·1.0 − 1.0 = 0.75     → Q_C = 1.0 + 0.375  = 1.375
    assert q(a, S_A, 2) == 2.25
    assert q(b, S_B, 0) == 0.9375
    assert q(c, S_C, 1) == 1.375


def test_split_reward_shares_the_environment_reward():
    _, a, b, c, _, activation = chain(max_distance=0, split_reward=True)
    activation.act()
    activation.feed_back(3.0)
    # Each of the three gets 3/3 = 1: the same numbers as the previous test.
    assert q(a, S_A, 2) == 2.25
    assert q(b, S_B, 0) == 0.9375
    assert q(c, S_C, 1) == 1.375


def test_zero_influence_decay_gives_weight_zero_at_distance_two():
    _, a, b, _c, _, activation = chain(decay=0.0)
    assert a.feedback_weight(2) == 0.0
    assert a.feedback_weight(1) == 1.0
    activation.act()
    activation.feed_back(1.0)
    # A: 0·δ_AC + 1·δ_AB:  ΔQ_A = 0.5·(−0.05078125) = −0.025390625;  Q_A = 1.974609375
    assert q(b, S_B, 0) == 1.265625
    assert q(a, S_A, 2) == 1.974609375
    # The weight-0 message does not count in the mean error either.
    assert a.last_rtd_error == 0.05078125


def test_act_root_to_terminal_learn_terminal_to_root():
    log = []
    _, _a, _b, _c, t, activation = chain(log=log)
    activation.act()
    activation.feed_back(1.0)
    assert log == [
        ("act", "A"),
        ("observe", "A"),
        ("perform", "A"),
        ("act", "B"),
        ("observe", "B"),
        ("perform", "B"),
        ("act", "C"),
        ("observe", "C"),
        ("perform", "C"),
        ("observe", "C"),  # C's environment feedback reads its state after acting
        ("learn", "C"),
        ("learn", "B"),
        ("learn", "A"),
    ]
    assert t.performed == []


def test_simultaneous_activation_observes_everything_first():
    log = []
    _, *_, activation = chain(log=log, simultaneous=True)
    activation.act()
    assert log == [
        ("observe", "A"),
        ("observe", "B"),
        ("observe", "C"),
        ("perform", "A"),
        ("perform", "B"),
        ("perform", "C"),
    ]


def test_end_episode_forgets_every_learner_pair():
    _, a, b, c, _, activation = chain()
    activation.act()
    activation.end_episode()
    assert [x.learner.state for x in (a, b, c)] == [None, None, None]


def test_bad_arguments():
    model = mesa.Model(rng=0)
    with pytest.raises(ValueError, match="policy"):
        Fixed(model, "X", 0, learner=QLearning(DenseQTable(1, 2)))
    with pytest.raises(ValueError, match="influence_decay"):
        Fixed(model, "X", 0, influence_decay=1.5)
    lonely = Fixed(model, "T", 0)
    with pytest.raises(ValueError, match="graph"):
        InfluenceActivation(InfluenceGraph([], nodes=[lonely]))
    _, *_, activation = chain()
    with pytest.raises(ValueError, match="max_distance"):
        InfluenceActivation(activation.graph, max_distance=-1)
