"""Joint RL: the composite-action codec and the JointAgent, by hand.

The members are :class:`tests.helpers.Fixed` agents, as in ``test_activation.py``: they observe
fixed states and their actions do nothing, so every choice and update is known in advance.
"""

import mesa
import numpy as np
import pytest

from mesa_rtd import (
    CompositeAction,
    EpsilonGreedy,
    InfluenceActivation,
    InfluenceGraph,
    JointAgent,
    QLearning,
    SparseQTable,
)
from tests.helpers import Fixed

ALPHA = 0.5


def test_composite_action_round_trip():
    codec = CompositeAction(2, 3)
    assert codec.n_actions == 9
    # Member 0 is the least significant digit.
    assert codec.encode([1, 0]) == 1
    assert codec.encode([0, 1]) == 3
    assert codec.encode([2, 2]) == 8
    assert codec.decode(5) == [2, 1]
    pairs = [codec.decode(composite) for composite in range(9)]
    assert sorted(map(tuple, pairs)) == [(i, j) for i in range(3) for j in range(3)]
    for composite in range(9):
        assert codec.encode(codec.decode(composite)) == composite


def test_composite_action_three_members():
    codec = CompositeAction(3, 4)
    assert codec.n_actions == 64
    # 1 + 2·4 + 3·16 = 57
    assert codec.encode([1, 2, 3]) == 57
    assert codec.decode(57) == [1, 2, 3]


def test_composite_action_wrong_length():
    with pytest.raises(ValueError, match="actions"):
        CompositeAction(2, 3).encode([1])


def joint_setup(values=None):
    model = mesa.Model(rng=0)
    members = [Fixed(model, "m0", 1), Fixed(model, "m1", 2)]
    values = SparseQTable(9) if values is None else values
    learner = QLearning(values, alpha=ALPHA, gamma=0.75)
    joint = JointAgent(model, members, 3, learner=learner, policy=EpsilonGreedy(0.0))
    graph = InfluenceGraph([(joint, members[0]), (joint, members[1])])
    return joint, members, InfluenceActivation(graph)


def test_joint_agent_one_update_by_hand():
    values = SparseQTable(9)
    values.add((1, 2), 5, 0.5)  # composite 5 = member actions [2, 1]
    joint, members, activation = joint_setup(values)
    assert activation.environment_facing == (joint,)
    activation.act()
    # The only value above the initial 0 is the greedy one.
    assert (joint.learner.state, joint.learner.action) == ((1, 2), 5)
    assert [m.performed for m in members] == [[2], [1]]
    activation.feed_back(1.0)
    # δ = 1 + 0.75·max Q((1,2),·)=0.5 − 0.5 = 0.875;  Q = 0.5 + 0.5·0.875 = 0.9375
    assert values.get((1, 2), 5) == 0.9375
    assert joint.last_rtd_error == 0.875
    # Only the updated pair is stored.
    assert values.n_entries == 1
    assert len(values) == 1


def test_joint_agent_members_perform_the_decoded_action():
    joint, members, activation = joint_setup()
    composites = []
    for _ in range(20):
        activation.act()
        composites.append(joint.learner.action)
    # Composite a* = a0 + 3·a1: member 0 gets a* mod 3, member 1 gets a* div 3.
    assert members[0].performed == [c % 3 for c in composites]
    assert members[1].performed == [c // 3 for c in composites]
    # All-tied table: the choices vary (drawn from model.rng).
    assert len(set(composites)) > 1


def test_joint_agent_refuses_a_table_of_the_wrong_size():
    model = mesa.Model(rng=0)
    members = [Fixed(model, "m0", 1), Fixed(model, "m1", 2)]
    with pytest.raises(ValueError, match="learner"):
        JointAgent(model, members, 3, learner=QLearning(SparseQTable(6)), policy=EpsilonGreedy(0.0))


def test_joint_state_is_the_members_states():
    joint, members, _ = joint_setup()
    members[1].fixed_state = 7
    assert joint.observe() == (1, 7)
    assert np.array_equal(joint.learner.values.row((1, 7)), np.zeros(9))


def test_composite_action_refuses_out_of_range_actions():
    codec = CompositeAction(2, 3)
    with pytest.raises(ValueError, match=r"actions must be in \[0, 3\)"):
        codec.encode([3, 0])
    with pytest.raises(ValueError, match=r"composite must be in \[0, 9\)"):
        codec.decode(9)
