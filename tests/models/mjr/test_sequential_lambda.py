"""A known defect, pinned: λ rules on segments that act one after another, under a sparse reward.

Under sequential acting a segment's environment feedback bootstraps on the state it sees after
the whole step, which is not the state it next acts from (the segments before it move first), so
the λ-return no longer telescopes. The same learners acting simultaneously learn the task. When
the defect is fixed the first test passes and, being a strict xfail, fails the suite: remove the
mark then.
"""

import pytest

from mesa_rtd import InfluenceActivation, SarsaLambda
from models.mjr import MultiJointRobot

TASK = dict(
    n_segments=4,
    reward="sparse",
    cell_size=0.5,
    max_episode_steps=200,
    max_episodes=150,
    algorithm="independent-q",
    learner_class=SarsaLambda,
)


def _final_success(seed, simultaneous):
    arm = MultiJointRobot(rng=seed, **TASK)
    if simultaneous:
        arm.activation = InfluenceActivation(
            arm.activation.graph, max_distance=0, simultaneous=True
        )
    arm.run_model()
    return arm.datacollector.get_model_vars_dataframe().tail(30)["Success"].mean()


@pytest.mark.xfail(
    strict=True,
    reason="sequential segments bootstrap on the post-step state, not their next decision state",
)
@pytest.mark.parametrize("seed", [0, 1])
def test_sequential_sarsa_lambda_learns_a_sparse_task(seed):
    assert _final_success(seed, simultaneous=False) >= 0.9


@pytest.mark.parametrize("seed", [0, 1])
def test_the_same_learners_acting_simultaneously_do(seed):
    assert _final_success(seed, simultaneous=True) >= 0.9
