"""DifferenceRewardSegment: every message carries r − r_−i, on both engines, rows equal."""

import numpy as np
import pandas as pd
import pytest

from mesa_rtd_models.mjr import DifferenceRewardSegment, MultiJointRobot, Segment
from mesa_rtd_models.mjr.engine import run_compiled
from tests.models.mjr.test_engine import assert_equal_runs

CREDITED = {"segment_class": DifferenceRewardSegment}


@pytest.mark.parametrize("n_segments", [3, 5])
@pytest.mark.parametrize(
    "algorithm",
    [
        "rtd-q",
        "rtd-sarsa-lambda",
        "rtd-peng-q-lambda",
        "independent-q",
        "hysteretic-q",
        "lenient-q",
    ],
)
def test_the_engine_equals_the_model(algorithm, n_segments):
    assert_equal_runs(
        7, n_segments=n_segments, algorithm=algorithm, max_episodes=12, max_episode_steps=150,
        **CREDITED,
    )  # fmt: skip


@pytest.mark.parametrize(
    "params",
    [
        {"environment_feedback": "every-agent", "algorithm": "rtd-sarsa-lambda"},
        {"max_influence_distance": 1, "algorithm": "rtd-q"},
        {"reward": "sparse", "algorithm": "rtd-watkins-q-lambda"},
        {"action_noise": 0.2, "algorithm": "rtd-q", "initial_pose": "random"},
    ],
    ids=lambda params: next(iter(params)),
)
def test_options_equal_the_model(params):
    assert_equal_runs(3, n_segments=4, max_episodes=10, max_episode_steps=150, **CREDITED, **params)


@pytest.mark.parametrize("engine", ["mesa", "compiled"])
@pytest.mark.parametrize("algorithm", ["rtd-sarsa-lambda", "independent-q"])
def test_a_constant_step_cost_credits_nothing(engine, algorithm):
    # Under step-cost every step costs −1 whoever rotated, so r − r_−i = −1 − (−1) = 0 in every
    # message of a step that does not reach the target: nothing is learnt. 10 steps cannot reach
    # it from the straight pose at n = 3 (19 at least), so every value stays 0. Plain segments
    # learn −α·… from the same steps.
    params = {"n_segments": 3, "algorithm": algorithm, "reward": "step-cost"}
    params |= {"max_episodes": 2, "max_episode_steps": 10}
    credited = _tables(engine, 0, **params, **CREDITED)
    plain = _tables(engine, 0, **params)
    assert all(np.all(table == 0.0) for table in credited)
    assert all(np.any(table < 0.0) for table in plain)


def _tables(engine, seed, **params):
    if engine == "compiled":
        return run_compiled(seed, **params).tables
    arm = MultiJointRobot(rng=seed, **params)
    arm.run_model()
    return [segment.learner.values.array for segment in arm.learners]


def test_the_credit_changes_what_is_learnt():
    params = {"n_segments": 4, "algorithm": "rtd-sarsa-lambda", "max_episodes": 6}
    credited = run_compiled(1, **params, **CREDITED)
    plain = run_compiled(1, **params)
    assert not credited.episodes.equals(plain.episodes)


@pytest.mark.parametrize(
    ("params", "reason"),
    [
        ({"algorithm": "jal"}, "messages are not credited"),
        ({"algorithm": "local-joint"}, "messages are not credited"),
        ({"algorithm": "rtd-modular-sarsa-lambda"}, "messages are not credited"),
        ({"algorithm": "difference-rewards"}, "with difference-rewards"),
        ({"bootstrap": "next-decision"}, "next-decision"),
        ({"torque_budget": 1}, "torque_budget"),
    ],
    ids=lambda value: value if isinstance(value, str) else None,
)
def test_what_the_engine_does_not_credit_is_refused_by_name(params, reason):
    with pytest.raises(ValueError, match=rf"^segment_class=.*{reason}.*use the Mesa model"):
        run_compiled(0, n_segments=4, max_episodes=1, **CREDITED, **params)


def test_a_subclass_runs_on_the_mesa_model_only():
    class Mine(DifferenceRewardSegment):
        pass

    with pytest.raises(ValueError, match=r"^segment_class=.*Segment and DifferenceRewardSegment"):
        run_compiled(0, n_segments=3, max_episodes=1, segment_class=Mine)
    arm = MultiJointRobot(n_segments=3, max_episodes=1, rng=0, segment_class=Mine)
    arm.run_model()


def test_a_hook_written_as_notebook_02_does_equals_the_shipped_class():
    class Hooked(Segment):
        def receive(self, feedback, distance=1):
            credited = feedback.reward - self.model.reward_without(self.index)
            return super().receive(feedback.with_reward(credited), distance)

    params = {"n_segments": 4, "algorithm": "rtd-sarsa-lambda", "max_episodes": 8}
    hooked = MultiJointRobot(rng=2, segment_class=Hooked, **params)
    hooked.run_model()
    compiled = run_compiled(2, **params, **CREDITED)
    pd.testing.assert_frame_equal(
        compiled.episodes, hooked.datacollector.get_model_vars_dataframe(), check_exact=True
    )
