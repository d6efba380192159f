"""``InfluenceActivation(feedback_reward=...)``: what a message upstream carries, by hand.

The chain A → B → C → T of ``test_activation.py``: fixed states, ε = 0, SARSA learners with
chosen tables, α = 0.5, γ = 0.75, influence decay 0.5; every number a binary fraction, so
values are compared with ==. With ``"terminal"`` only C (acting on the terminal T) hears the
step's reward; B and A learn from messages of reward 0 and the sender's values.
"""

import mesa
import pytest

from mesa_rtd import DenseQTable, EpsilonGreedy, InfluenceActivation, InfluenceGraph, Sarsa
from mesa_rtd.activation import FEEDBACK_REWARDS
from tests.helpers import Fixed

ALPHA, GAMMA = 0.5, 0.75
S_A, S_B, S_C = 1, 0, 1


def agent(model, name, state, row):
    table = DenseQTable(2, len(row))
    for action, value in enumerate(row):
        table.add(state, action, value)
    learner = Sarsa(table, alpha=ALPHA, gamma=GAMMA)
    return Fixed(
        model, name, state, learner=learner, policy=EpsilonGreedy(0.0), influence_decay=0.5
    )


def chain(**kwargs):
    """A → B → C → T; greedy choices A: 2 (Q 2.0), B: 0 (Q 0.5), C: 1 (Q 1.0)."""
    model = mesa.Model(rng=0)
    a = agent(model, "A", S_A, [0.0, 0.25, 2.0])
    b = agent(model, "B", S_B, [0.5, 0.0, 0.25])
    c = agent(model, "C", S_C, [0.25, 1.0, 0.5])
    t = Fixed(model, "T", 0)
    return a, b, c, InfluenceActivation(InfluenceGraph([(a, b), (b, c), (c, t)]), **kwargs)


def q(agent_, state, action):
    return agent_.learner.values.get(state, action)


def test_the_default_is_all_and_the_options_are_named():
    assert FEEDBACK_REWARDS == ("all", "terminal")
    *_, activation = chain()
    assert activation.feedback_reward == "all"


def test_terminal_feedback_by_hand():
    a, b, c, activation = chain(feedback_reward="terminal")
    activation.act()
    received = []
    for member in (a, b):
        original = member.receive

        def spy(feedback, distance=1, _original=original, _name=member.name):
            received.append((_name, feedback.reward, distance))
            return _original(feedback, distance)

        member.receive = spy
    # The activation reads which agents override receive when it is built.
    activation = InfluenceActivation(activation.graph, feedback_reward="terminal")
    activation.feed_back(2.0, terminal=True)
    # C faces the environment: δ_C = 2 + γ·0 − 1.0 = 1.0; Q_C = 1.0 + 0.5·1.0 = 1.5.
    assert c.last_rtd_error == 1.0
    assert q(c, S_C, 1) == 1.5
    # Every message upstream carries reward 0.
    assert received == [("B", 0.0, 1), ("A", 0.0, 2), ("A", 0.0, 1)]
    # B hears (0, Q_C = 1.5): δ_B = 0 + 0.75·1.5 − 0.5 = 0.625; Q_B = 0.5 + 0.5·0.625.
    assert b.last_rtd_error == 0.625
    assert q(b, S_B, 0) == 0.8125
    # A hears C at distance 2 (weight 0.5): δ = 0 + 0.75·1.5 − 2.0 = −0.875, and B at
    # distance 1: δ = 0 + 0.75·0.8125 − 2.0 = −1.390625. Weighted mean |δ|:
    # (1.390625 + 0.5·0.875) / 1.5 = 1.21875; Q_A = 2.0 + 0.5·(−1.390625 + 0.5·(−0.875)).
    assert a.last_rtd_error == 1.21875
    assert q(a, S_A, 2) == 1.0859375


def test_all_feedback_by_hand_differs():
    a, b, c, activation = chain(feedback_reward="all")
    activation.act()
    activation.feed_back(2.0, terminal=True)
    assert q(c, S_C, 1) == 1.5  # the environment-facing agent learns the same either way
    # B: δ = 2 + 0.75·1.5 − 0.5 = 2.625. A: from C 2 + 1.125 − 2 = 1.125, from B
    # 2 + 0.75·1.8125 − 2 = 1.359375.
    assert b.last_rtd_error == 2.625
    assert q(b, S_B, 0) == 1.8125
    assert a.last_rtd_error == (1.359375 + 0.5 * 1.125) / 1.5
    assert q(a, S_A, 2) == 2.0 + 0.5 * (1.359375 + 0.5 * 1.125)


def test_without_messages_feedback_reward_changes_nothing():
    # max_distance=0: independent learners, each hears the environment's reward itself.
    learned = []
    for mode in FEEDBACK_REWARDS:
        a, b, c, activation = chain(feedback_reward=mode, max_distance=0)
        activation.act()
        activation.feed_back(2.0, terminal=False)
        learned.append([q(a, S_A, 2), q(b, S_B, 0), q(c, S_C, 1)])
    assert learned[0] == learned[1]
    # Each: δ = 2 + 0.75·best(own state after) − Q; A: 2 + 0.75·2.0 − 2.0 = 1.5.
    assert learned[0][0] == 2.0 + 0.5 * 1.5


@pytest.mark.parametrize("value", ["none", "Terminal", None, 0, True])
def test_a_bad_feedback_reward_is_refused_by_name(value):
    with pytest.raises(ValueError, match=r"^feedback_reward must be one of 'all', 'terminal'"):
        chain(feedback_reward=value)
