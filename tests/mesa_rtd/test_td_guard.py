"""The overshoot guard of the TD rules, by hand: a step past the values' range is scaled back.

The guard has two parts (``TDLearner.learn``): a step whose gain on Q(s_t, a_t) exceeds 1 is
scaled back, and no value leaves the range [low − slack, high + slack] (low/high: the values at
the episode's start and the targets given since; slack: the |rewards| given since). The
``GuardSteps`` column counts the learning steps either part changed. The arm at the edge of
the parameters, on both engines, is in ``tests/models/mjr/test_engine_guard.py``.
"""

import pytest

from mesa_rtd import RULES, DenseQTable, Feedback, SarsaLambda
from tests.helpers import q_table


@pytest.mark.parametrize("kind", ["dense", "sparse"])
def test_a_trace_step_stops_at_the_range_by_hand(kind):
    values = q_table(kind, 3, 1)
    learner = SarsaLambda(values, alpha=1.0, gamma=1.0, trace_decay=1.0)
    # Step 1, pair 0: δ = 1 + 0 − 0 = 1 (target 1; slack 1). Q(0) = 1.
    learner.start(0, 0)
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()
    # Step 2, pair 1; e(0) = 1. δ = 1 + 5 − 0 = 6 (target 6; slack 2): range [−2, 8].
    # Q(0) = 1 + 6·1 = 7, Q(1) = 0 + 6 = 6: both inside.
    learner.start(1, 0)
    learner.receive(Feedback(1.0, 5.0, 5.0))
    learner.learn()
    assert (values.get(0, 0), values.get(1, 0)) == (7.0, 6.0)
    assert learner.guard_steps == 0
    # Step 3, pair 2; e(0) = e(1) = 1. δ = 1 + 10 − 0 = 11 (target 11; slack 3): [−3, 14].
    # Unguarded, Q(0) = 18 and Q(1) = 17; both stop at 14. Q(2) = 11.
    learner.start(2, 0)
    learner.receive(Feedback(1.0, 10.0, 10.0))
    learner.learn()
    assert (values.get(0, 0), values.get(1, 0), values.get(2, 0)) == (14.0, 14.0, 11.0)
    assert learner.guard_steps == 1


@pytest.mark.parametrize("kind", ["dense", "sparse"])
def test_a_value_set_by_hand_widens_the_range_instead_of_being_pulled_in(kind):
    values = q_table(kind, 2, 1)
    learner = SarsaLambda(values, alpha=1.0, gamma=1.0, trace_decay=1.0)
    learner.start(0, 0)
    learner.receive(Feedback(1.0, 0.0, 0.0))
    learner.learn()
    values.set(0, 0, 100.0)
    # δ = 1 + 1 − 0 = 2, range [−2, 4]; Q(0) = 102 is past 4 but the table holds 100: it stops
    # there, not at 4.
    learner.start(1, 0)
    learner.receive(Feedback(1.0, 1.0, 1.0))
    learner.learn()
    assert (values.get(0, 0), values.get(1, 0)) == (100.0, 2.0)
    assert learner.guard_steps == 1


def test_an_overshooting_step_is_scaled_back_by_hand():
    # α = 1 and two messages of weight 1: Σ rate = 2 > 1, so the summed step is halved.
    # Q = 0; errors 2 − 0 = 2 and 4 − 0 = 4 (γ·0 next values): unscaled ΔQ = 6, scaled ΔQ = 3.
    values = DenseQTable(1, 1)
    learner = RULES["q"](values, alpha=1.0, gamma=0.5)
    learner.start(0, 0)
    learner.receive(Feedback(2.0, 0.0, 0.0))
    learner.receive(Feedback(4.0, 0.0, 0.0))
    learner.learn()
    assert values.array[0, 0] == 3.0
    # at α = 0.25 the gain is 0.5: no scaling, ΔQ = 0.25·(2 − 3) + 0.25·(4 − 3) = 0
    learner.alpha = 0.25
    learner.start(0, 0)
    learner.receive(Feedback(2.0, 0.0, 0.0))
    learner.receive(Feedback(4.0, 0.0, 0.0))
    learner.learn()
    assert values.array[0, 0] == 3.0
