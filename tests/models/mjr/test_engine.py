"""The compiled engine equals the Mesa model: same rows, same Q-tables, same draws.

Every comparison is exact: the per-episode frames with ``check_exact``, the dense Q-tables byte
for byte, JAL's sparse entries in order, and the generator's state after the run (so the two
drew the same numbers, as many of them).
"""

import math

import numpy as np
import pandas as pd
import pytest

from mesa_rtd import QLearning
from mesa_rtd.values import DenseQTable
from mesa_rtd_models.mjr import ALGORITHMS, MultiJointRobot, Segment
from mesa_rtd_models.mjr.engine import (
    COMPILED_PHYSICS,
    MAX_JOINT_SEGMENTS,
    EngineResult,
    JointTable,
    compensated_mean,
    run_compiled,
)
from mesa_rtd_models.mjr.world import GrandPrixReward, LinkOrientation, point_distance
from tests.helpers import run_arm

RULES = ["q", "sarsa", "sarsa-lambda", "watkins-q-lambda", "peng-q-lambda"]


def assert_equal_runs(seed, **params) -> tuple[EngineResult, MultiJointRobot]:
    result = run_compiled(seed, **params)
    arm = run_arm(rng=seed, **params)
    expected = arm.datacollector.get_model_vars_dataframe()
    pd.testing.assert_frame_equal(result.episodes, expected, check_exact=True)
    assert list(result.episodes.columns) == list(expected.columns)
    assert (result.episodes.dtypes == expected.dtypes).all()
    if arm.joint_agent is not None:
        values = arm.joint_agent.learner.values
        (table,) = result.tables
        assert isinstance(table, JointTable)
        assert len(table) == values.n_entries
        assert list(table.items()) == list(values.items())
        assert table.to_dict() == {(s, a): v for s, a, v in values.items()}
    else:
        assert len(result.tables) == arm.n_segments - 1
        for mine, segment in zip(result.tables, arm.learners, strict=True):
            theirs = segment.learner.values.array
            assert np.array_equal(mine, theirs)
            assert mine.dtype == theirs.dtype and mine.tobytes() == theirs.tobytes()
    assert result.rng_state == arm.rng.bit_generator.state
    return result, arm


@pytest.mark.parametrize("n_segments", [3, 5, 8])
@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_every_algorithm_equals_the_model(algorithm, n_segments):
    seed = 100 * n_segments + list(ALGORITHMS).index(algorithm)
    assert_equal_runs(
        seed, n_segments=n_segments, algorithm=algorithm, max_episodes=8, max_episode_steps=250
    )


@pytest.mark.parametrize("algorithm", ["rtd-sarsa-lambda", "rtd-peng-q-lambda", "jal"])
def test_long_runs_that_learn_to_reach(algorithm):
    # Enough episodes for the arm to succeed: ties thin out, traces grow over long episodes.
    result, _ = assert_equal_runs(
        7, n_segments=4, algorithm=algorithm, max_episodes=80, max_episode_steps=400
    )
    assert result.episodes.Success.sum() >= 10
    assert result.episodes.Steps.max() == 400


@pytest.mark.parametrize("algorithm", ["jal", "local-joint"])
@pytest.mark.parametrize("joint_rule", RULES)
def test_every_joint_rule(algorithm, joint_rule):
    assert_equal_runs(
        3, n_segments=4, algorithm=algorithm, joint_rule=joint_rule, max_episodes=10,
        max_episode_steps=200,
    )  # fmt: skip


@pytest.mark.parametrize(
    "algorithm", ["rtd-sarsa-lambda", "rtd-watkins-q-lambda", "rtd-peng-q-lambda", "jal"]
)
def test_replacing_traces(algorithm):
    assert_equal_runs(
        5, n_segments=5, algorithm=algorithm, traces="replacing", joint_rule="sarsa-lambda",
        max_episodes=10, max_episode_steps=250,
    )  # fmt: skip


@pytest.mark.parametrize("algorithm", ["rtd-sarsa-lambda", "rtd-q", "jal", "independent-q"])
def test_random_target(algorithm):
    _, arm = assert_equal_runs(
        11, n_segments=5, algorithm=algorithm, target="random", max_episodes=10,
        max_episode_steps=200,
    )  # fmt: skip
    assert arm.random_target


@pytest.mark.parametrize("distance", [0, 1, 2])
@pytest.mark.parametrize("algorithm", ["rtd-sarsa-lambda", "rtd-q"])
def test_max_influence_distance(algorithm, distance):
    assert_equal_runs(
        13, n_segments=6, algorithm=algorithm, max_influence_distance=distance, max_episodes=8,
        max_episode_steps=250,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("algorithm", "seed", "limit"), [("rtd-sarsa-lambda", 1, 0.374), ("jal", 4, 0.237)]
)
def test_rtd_error_limit_stops_early(algorithm, seed, limit):
    # Errors start small (all values 0) and grow; these runs pass below the limit mid-way.
    result, arm = assert_equal_runs(
        seed, n_segments=4, algorithm=algorithm, rtd_error_limit=limit, max_episodes=200,
        max_episode_steps=300,
    )  # fmt: skip
    assert 1 < len(result.episodes) < 200 and not arm.running
    assert result.episodes.MeanRTDError.iloc[-1] < limit
    assert (result.episodes.MeanRTDError.iloc[:-1] >= limit).all()


@pytest.mark.parametrize("algorithm", ["rtd-sarsa-lambda", "rtd-watkins-q-lambda", "jal"])
def test_gain_guard_at_alpha_gamma_lambda_one(algorithm):
    result, _ = assert_equal_runs(
        17, n_segments=5, algorithm=algorithm, alpha=1.0, gamma=1.0, trace_decay=1.0,
        influence_decay=1.0, joint_rule="peng-q-lambda", max_episodes=6, max_episode_steps=300,
    )  # fmt: skip
    assert np.isfinite(result.episodes.MeanRTDError).all()


@pytest.mark.parametrize(
    "params",
    [
        {"epsilon": 0.0, "influence_decay": 0.0, "max_episodes": 3},
        {"epsilon": 1.0, "trace_decay": 0.0},
        {"alpha": 0.9, "gamma": 0.99, "trace_decay": 0.95, "epsilon": 0.5},
        {"grid_size": 7, "segment_length": 0.37, "deadlock_window": 13},
        {"grid_size": 50, "segment_length": 3.0, "deadlock_window": 500},
        {"target": (10, 12)},
        {"reward": GrandPrixReward(grand_prix=3.5, scale=0.3), "state_encoder": LinkOrientation()},
        {"n_segments": 2, "max_episodes": 12},
    ],
    ids=lambda params: ",".join(params),
)
def test_numeric_parameters(params):
    params = {"n_segments": 5, "max_episodes": 6, "max_episode_steps": 250, **params}
    assert_equal_runs(23, **params)


def test_deadlocks_are_detected_alike():
    result, _ = assert_equal_runs(
        1, n_segments=6, algorithm="rtd-sarsa-lambda", epsilon=0.0, max_episodes=4,
        max_episode_steps=300,
    )  # fmt: skip
    assert result.episodes.Deadlock.any()


def test_joint_state_past_one_int64_word():
    # 11 segment states: 72^11 overflows int64, so the key needs its second word.
    result, _ = assert_equal_runs(
        4, n_segments=12, algorithm="jal", max_episodes=2, max_episode_steps=300
    )
    (table,) = result.tables
    assert table.states.shape[1] == 11
    assert len(table) > 0


@pytest.mark.parametrize(
    ("params", "name"),
    [
        ({"policy": "softmax"}, "policy"),
        ({"state_encoder": type("Encoder", (LinkOrientation,), {})()}, "state_encoder"),
        ({"reward": type("Reward", (GrandPrixReward,), {})()}, "reward"),
        ({"segment_class": type("Mine", (Segment,), {})}, "segment_class"),
        ({"learner_class": QLearning}, "learner_class"),
        ({"segment_reporters": True}, "segment_reporters"),
        ({"algorithm": "jal", "n_segments": MAX_JOINT_SEGMENTS + 1}, "n_segments"),
    ],
    ids=lambda value: value if isinstance(value, str) else None,
)
def test_what_the_engine_lacks_is_refused(params, name):
    with pytest.raises(ValueError, match=rf"^{name}=.*use the Mesa model"):
        run_compiled(0, max_episodes=1, **params)


@pytest.mark.parametrize("seed", [None, 1.5, True, np.random.default_rng(0)])
def test_the_seed_must_be_an_integer(seed):
    with pytest.raises(ValueError, match=r"^rng=.*integer seed.*use the Mesa model"):
        run_compiled(seed, max_episodes=1)


def test_the_models_own_checks_apply():
    with pytest.raises(ValueError, match="alpha"):
        run_compiled(0, alpha=0.0)
    with pytest.raises(ValueError, match="target"):
        run_compiled(0, n_segments=3, target=(0, 0))
    with pytest.raises(TypeError):
        run_compiled(0, no_such_parameter=1)


def test_numpy_integer_seed_is_the_same_seed():
    a = run_compiled(np.int64(9), n_segments=3, max_episodes=3, max_episode_steps=100)
    b = run_compiled(9, n_segments=3, max_episodes=3, max_episode_steps=100)
    pd.testing.assert_frame_equal(a.episodes, b.episodes, check_exact=True)


# ------------------------------------------------ the kernels' arithmetic, where rows are blunt
def adversarial_floats(rng, n):
    scale = 10.0 ** rng.integers(-20, 20, size=n)
    values = rng.normal(size=n) * scale
    values[rng.random(n) < 0.2] = rng.choice([1e16, -1e16, 1.0, 0.0, -0.0])
    return values.tolist()


def test_compensated_mean_is_cpythons_sum():
    # Python 3.12's sum() of floats is Neumaier-compensated, not left to right.
    rng = np.random.default_rng(3)
    plain_differs = 0
    for _ in range(3000):
        values = adversarial_floats(rng, int(rng.integers(1, 8)))
        mine = compensated_mean(np.array(values))
        theirs = sum(values) / len(values)
        assert mine == theirs and math.copysign(1, mine) == math.copysign(1, theirs)
        plain = 0.0
        for x in values:
            plain += x
        plain_differs += plain / len(values) != theirs
    assert plain_differs > 100  # so a plain sum in the kernels would be caught


def test_mean_of_a_row_is_dense_tables_mean():
    rng = np.random.default_rng(4)
    table = DenseQTable(1, 3)
    for _ in range(3000):
        table.array[0] = adversarial_floats(rng, 3)
        assert compensated_mean(table.array[0]) == table.mean(0)


def left_to_right_deadlock(points, cell_size):
    """The deadlock test written out: a plain left-to-right mean, the largest distance to it."""
    sum_x = sum_y = 0.0
    for x, y in points:
        sum_x += x
        sum_y += y
    mean_x, mean_y = sum_x / len(points), sum_y / len(points)
    spread = max(point_distance(x, y, mean_x, mean_y) for x, y in points)
    return spread < cell_size, spread


def test_deadlock_test_is_one_function_in_both_engines_at_the_boundary():
    # Rows only show the deadlock flag; here the cell size sits on the tip's spread to the
    # last bit, so any difference in the mean, its summation order or the window flips it.
    arm = MultiJointRobot(n_segments=4, rng=0, deadlock_window=37)
    window = arm.deadlock_window
    rng = np.random.default_rng(6)
    compensated_differs = 0
    for _ in range(400):
        n_points = int(rng.integers(1, 130))
        offset = rng.normal(size=2) * 10.0 ** rng.integers(0, 4)
        points = rng.normal(size=(n_points, 2)) * 10.0 ** rng.integers(-4, 1) + offset
        arm.tip_trail.clear()
        arm.tip_trail.extend(map(tuple, points.tolist()))
        trail = list(arm.tip_trail)[-window:]
        _, spread = left_to_right_deadlock(trail, 1.0)
        ring = np.zeros((window, 2))
        for k, point in enumerate(points):
            ring[k % window] = point
        count = min(n_points, window)
        for cell in (spread, math.nextafter(spread, math.inf), math.nextafter(spread, 0.0)):
            arm.grid.cell_size = cell
            expected, _ = left_to_right_deadlock(trail, cell)
            assert arm.is_deadlock() == expected
            compiled = COMPILED_PHYSICS.is_deadlock(
                ring[:, 0].copy(), ring[:, 1].copy(), n_points - count, count, cell
            )
            assert compiled == expected
        plain_x = 0.0
        for x, _ in trail:
            plain_x += x
        compensated_differs += sum(x for x, _ in trail) != plain_x
    # CPython's sum() gives another mean often enough that a switch back to it is caught.
    assert compensated_differs > 20


@pytest.mark.parametrize("traces", ["accumulating", "replacing"])
@pytest.mark.parametrize("state_encoder", ["target-relative", "pose"])
@pytest.mark.parametrize("rule", ["sarsa-lambda", "watkins-q-lambda", "peng-q-lambda"])
def test_traces_over_a_large_table_equal_the_model(rule, state_encoder, traces):
    """Thousands of states: an episode's marked entries are a few among a wide span, so the
    engine fades and applies them by their list, not their span (``_short_span``)."""
    assert_equal_runs(
        7, n_segments=5, algorithm=f"rtd-{rule}", state_encoder=state_encoder, traces=traces,
        target="random", max_episodes=25, max_episode_steps=150,
    )  # fmt: skip
