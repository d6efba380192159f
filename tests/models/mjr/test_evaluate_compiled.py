"""``evaluate_compiled``: the Mesa model's greedy evaluation on the engine, frame for frame."""

import numpy as np
import pandas as pd
import pytest

from mesa_rtd_models.mjr import MultiJointRobot
from mesa_rtd_models.mjr.engine import JointTable, evaluate_compiled, run_compiled
from mesa_rtd_models.mjr.model import ALGORITHMS

#: Any-target learning's task, short: random targets the state sees.
ANY_TARGET = {
    "target": "random",
    "state_encoder": "target-relative",
    "cell_size": 0.5,
    "max_episode_steps": 60,
    "max_episodes": 40,
}
EVALUATED = [name for name in ALGORITHMS if name != "distributed-q"]
#: Options that change how an evaluation acts or where it starts (on top of ANY_TARGET).
OPTIONS = {
    "action noise": {"algorithm": "rtd-sarsa-lambda", "action_noise": 0.2},
    "noise, simultaneous": {"algorithm": "local-joint", "action_noise": 0.2},
    "noise, joint": {"algorithm": "jal", "action_noise": 0.2},
    "torque budget": {
        "algorithm": "rtd-q",
        "torque_budget": 1,
        "torque_penalty": 1.0,
        "state_encoder": "predecessor-action",
    },
    "random pose": {"algorithm": "rtd-watkins-q-lambda", "initial_pose": "random"},
    "every-agent, next-decision": {
        "algorithm": "rtd-q",
        "environment_feedback": "every-agent",
        "bootstrap": "next-decision",
    },
    "replacing traces": {"algorithm": "rtd-peng-q-lambda", "traces": "replacing"},
    "the paper's fixed target": {
        "algorithm": "rtd-q",
        "target": None,
        "state_encoder": "link-orientation",
    },
    "step-cost, five segments": {"algorithm": "jal", "reward": "step-cost", "n_segments": 5},
}


def both(seed, targets, episodes, **params):
    """The Mesa model's evaluation after its own training, and the engine's of its tables."""
    model = MultiJointRobot(rng=seed, **params)
    model.run_model()
    mesa = model.evaluate(targets=targets, episodes=episodes)
    tables = run_compiled(seed, **params).tables
    return mesa, evaluate_compiled(tables, targets=targets, episodes=episodes, **params)


def some_cells(k, **params):
    """``k`` cells the arm's tip can reach, away from its start cell, in a seeded order."""
    arm = MultiJointRobot(rng=0, **params).arm
    start = arm.grid.cell_of(*arm.start_tip)
    side = arm.grid.grid_size
    cells = [(c, r) for c in range(side) for r in range(side) if arm.reachable((c, r))]
    cells = [cell for cell in cells if cell != start]
    order = np.random.default_rng(1).permutation(len(cells))[:k]
    return [cells[i] for i in order]


@pytest.mark.parametrize("algorithm", EVALUATED)
def test_every_algorithm_evaluates_as_the_mesa_model_does(algorithm):
    params = ANY_TARGET | {"algorithm": algorithm, "n_segments": 3}
    targets = some_cells(4, **params)
    mesa, compiled = both(3, targets, 12, **params)
    pd.testing.assert_frame_equal(mesa, compiled, check_exact=True)
    assert list(compiled["target"]) == [targets[k % 4] for k in range(12)]


@pytest.mark.parametrize("option", OPTIONS)
def test_each_option_evaluates_as_the_mesa_model_does(option):
    params = ANY_TARGET | {"n_segments": 4} | OPTIONS[option]
    mesa, compiled = both(5, None, 15, **params)  # the seeded draw of cells, as evaluate's
    pd.testing.assert_frame_equal(mesa, compiled, check_exact=True)


def test_the_frame_holds_the_greedy_policy_not_a_constant():
    """Trained tables reach more held-out targets than untrained ones, which tie everywhere."""
    params = ANY_TARGET | {"algorithm": "independent-q", "n_segments": 3, "max_episodes": 400}
    tables = run_compiled(0, **params).tables
    untrained = [np.zeros_like(table) for table in tables]
    learnt = evaluate_compiled(tables, episodes=60, **params)
    blank = evaluate_compiled(untrained, episodes=60, **params)
    assert learnt["Success"].mean() > blank["Success"].mean() + 0.15
    assert learnt["Steps"].mean() < blank["Steps"].mean()


def test_a_joint_table_is_read_entry_for_entry():
    """A JAL table rebuilt from its entries gives the frame of the run that wrote it."""
    params = ANY_TARGET | {"algorithm": "jal", "n_segments": 4, "max_episodes": 80}
    (table,) = run_compiled(2, **params).tables
    assert len(table) > 100
    shuffled = np.random.default_rng(0).permutation(len(table))
    reordered = JointTable(table.states[shuffled], table.actions[shuffled], table.values[shuffled])
    first = evaluate_compiled([table], episodes=30, **params)
    pd.testing.assert_frame_equal(first, evaluate_compiled([reordered], episodes=30, **params))
    empty = JointTable(np.zeros((0, 3), np.int64), np.zeros(0, np.int64), np.zeros(0))
    assert not evaluate_compiled([empty], episodes=30, **params).equals(first)


@pytest.mark.parametrize(
    ("tables", "message"),
    [
        ([np.zeros((3456, 3))], r"tables: 1 given, the model has 2 learners"),
        ([np.zeros((3456, 3)), np.zeros((72, 3))], r"tables\[1\] must be a \(3456, 3\) array"),
    ],
)
def test_tables_that_do_not_fit_are_refused_by_name(tables, message):
    with pytest.raises(ValueError, match=message):
        evaluate_compiled(tables, **ANY_TARGET | {"algorithm": "rtd-q", "n_segments": 3})


def test_a_dense_table_for_jal_is_refused_by_name():
    with pytest.raises(ValueError, match=r"tables\[0\] must be a JointTable"):
        evaluate_compiled([np.zeros((72, 3))], algorithm="jal", n_segments=3)


def test_distributed_q_is_refused_by_name():
    with pytest.raises(ValueError, match=r"algorithm='distributed-q'.*stored policy"):
        evaluate_compiled([np.zeros((72, 3))] * 2, algorithm="distributed-q", n_segments=3)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"episodes": 0}, r"episodes"),
        ({"targets": []}, r"targets must hold at least one"),
        ({"targets": [(99, 99)]}, r"targets\[0\]"),
        ({"segment_class": object}, r"segment_class"),
    ],
)
def test_bad_arguments_are_refused_by_name(arguments, message):
    with pytest.raises((TypeError, ValueError), match=message):
        evaluate_compiled([np.zeros((72, 3))] * 2, algorithm="rtd-q", n_segments=3, **arguments)


def _joint(states, actions, values):
    return [JointTable(np.array(states), np.array(actions), np.array(values))]


@pytest.mark.parametrize(
    ("tables", "message"),
    [
        ([np.full((72, 3), "x"), np.zeros((72, 3))], r"tables\[0\] must be a \(72, 3\) array"),
        ([np.zeros((72, 3)), [[1j] * 3] * 72], r"tables\[1\] must be a \(72, 3\) array"),
        ([np.zeros((72, 3)), None], r"tables\[1\] must be a \(72, 3\) array"),
    ],
)
def test_tables_that_are_not_numbers_are_refused_by_name(tables, message):
    with pytest.raises(ValueError, match=message):
        evaluate_compiled(tables, algorithm="rtd-q", n_segments=3)


@pytest.mark.parametrize(
    ("tables", "message"),
    [
        (_joint([[0, 72]], [0], [1.0]), r"every segment state must be an integer in \[0, 72\)"),
        (_joint([[0, -1]], [0], [1.0]), r"every segment state must be an integer in \[0, 72\)"),
        (_joint([[0, 1]], [9], [1.0]), r"every joint action must be an integer in \[0, 9\)"),
        (_joint([[0, 1]], [0.5], [1.0]), r"every joint action must be an integer"),
        (_joint([[0, 1, 2]], [0], [1.0]), r"JointTable of 2-segment states"),
        (_joint([[0, 1]], [0, 1], [1.0, 2.0]), r"JointTable of 2-segment states"),
        (_joint([[0, 1]], [0], ["a"]), r"JointTable of 2-segment states"),
    ],
)
def test_joint_tables_that_do_not_fit_are_refused_by_name(tables, message):
    with pytest.raises(ValueError, match=message):
        evaluate_compiled(tables, algorithm="jal", n_segments=3)


@pytest.mark.parametrize("tables", [None, 5, "ab", {0: 1}])
def test_tables_that_are_not_a_list_are_refused_by_name(tables):
    with pytest.raises(ValueError, match=r"tables must be a list of tables, one per learner"):
        evaluate_compiled(tables, algorithm="rtd-q", n_segments=3)


def test_the_trainings_seed_may_be_among_the_parameters_and_changes_nothing():
    params = ANY_TARGET | {"algorithm": "rtd-q", "n_segments": 3}
    tables = run_compiled(4, **params).tables
    plain = evaluate_compiled(tables, episodes=10, **params)
    pd.testing.assert_frame_equal(plain, evaluate_compiled(tables, episodes=10, rng=4, **params))
