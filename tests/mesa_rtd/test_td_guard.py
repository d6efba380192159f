"""The overshoot guard: values stay finite at α = γ = λ = influence_decay = 1, on both engines.

The guard has two parts (``TDLearner.learn``): a step whose gain on Q(s_t, a_t) exceeds 1 is
scaled back, and no value leaves the range [low − slack, high + slack] (low/high: the values at
the episode's start and the targets given since; slack: the |rewards| given since). The
``GuardSteps`` column counts the learning steps either part changed.
"""

import math

import numpy as np
import pandas as pd
import pytest

from mesa_rtd import DenseQTable, Feedback, SarsaLambda, SparseQTable
from models.mjr import ALGORITHMS, MultiJointRobot
from models.mjr.engine import run_compiled

EDGE = {"alpha": 1.0, "gamma": 1.0, "trace_decay": 1.0, "influence_decay": 1.0}
LAMBDA_RULES = ["sarsa-lambda", "watkins-q-lambda", "peng-q-lambda"]


def table(kind, n_states):
    return DenseQTable(n_states, 1) if kind == "dense" else SparseQTable(1)


@pytest.mark.parametrize("kind", ["dense", "sparse"])
def test_a_trace_step_stops_at_the_range_by_hand(kind):
    values = table(kind, 3)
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
    values = table(kind, 2)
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


def edge_params(algorithm, traces, joint_rule):
    return dict(
        n_segments=4, algorithm=algorithm, traces=traces, joint_rule=joint_rule,
        max_episodes=3, max_episode_steps=300, **EDGE,
    )  # fmt: skip


def max_abs_value(arm):
    if arm.joint_agent is not None:
        return max(abs(v) for *_, v in arm.joint_agent.learner.values.items())
    return max(float(np.abs(s.learner.values.array).max()) for s in arm.learners)


@pytest.mark.parametrize("traces", ["accumulating", "replacing"])
@pytest.mark.parametrize("algorithm", sorted(ALGORITHMS))
def test_every_algorithm_at_the_edge_is_finite_and_equal_on_both_engines(algorithm, traces):
    joint_rule = "peng-q-lambda" if algorithm == "jal" else "sarsa-lambda"
    params = edge_params(algorithm, traces, joint_rule)
    arm = MultiJointRobot(rng=3, **params)
    arm.run_model()
    rows = arm.datacollector.get_model_vars_dataframe()
    result = run_compiled(3, **params)
    pd.testing.assert_frame_equal(result.episodes, rows, check_exact=True)
    assert math.isfinite(max_abs_value(arm))
    assert np.isfinite(rows.MeanRTDError).all()
    if ALGORITHMS[algorithm].rule in LAMBDA_RULES:
        assert rows.GuardSteps.sum() > 0  # the edge is where the guard works


@pytest.mark.parametrize("algorithm", sorted(ALGORITHMS))
def test_long_edge_runs_stay_finite_and_grow_at_most_by_the_rewards(algorithm):
    # Unguarded, the λ rules reach |Q| ≈ 1e93 or NaN within a few episodes here.
    result = run_compiled(
        0, n_segments=5, algorithm=algorithm, joint_rule="sarsa-lambda", max_episodes=40,
        max_episode_steps=400, **EDGE,
    )  # fmt: skip
    if algorithm == "jal":
        biggest = float(np.abs(result.tables[0].values).max())
    else:
        biggest = max(float(np.abs(t).max()) for t in result.tables)
    assert np.isfinite(result.episodes.MeanRTDError).all()
    # Each message carries |r| ≤ 10 + the arm's diameter; a learner hears at most 4 per step,
    # and the range widens by those |r| at most, step after step.
    steps = int(result.episodes.Steps.sum())
    assert biggest <= 4 * steps * (10 + 2 * 5.5 * math.sqrt(2))


def test_the_defaults_never_guard():
    rows = run_compiled(0, n_segments=12, algorithm="rtd-sarsa-lambda", max_episodes=60).episodes
    assert rows.GuardSteps.sum() == 0


def test_the_edge_of_the_papers_ranges_guards_and_reports_it_on_both_engines():
    # n = 12, influence decay 0.7, λ 0.99, α 0.1: the step's gain passes 1 now and then.
    params = dict(
        n_segments=12, algorithm="rtd-sarsa-lambda", influence_decay=0.7, trace_decay=0.99,
        max_episodes=4, max_episode_steps=300,
    )  # fmt: skip
    arm = MultiJointRobot(rng=1, **params)
    arm.run_model()
    rows = arm.datacollector.get_model_vars_dataframe()
    pd.testing.assert_frame_equal(run_compiled(1, **params).episodes, rows, check_exact=True)
    assert rows.GuardSteps.sum() > 0
