"""The convergence criterion's step bound: the fewest steps by hand and by search, reachable."""

import numpy as np
import pytest

from mesa_rtd_batch import analysis, criterion
from mesa_rtd_models.mjr import MultiJointRobot


@pytest.mark.parametrize(("n", "steps"), [(2, 6), (3, 19), (4, 12), (5, 9), (6, 7)])
def test_fewest_steps_from_the_straight_pose(n, steps):
    # Issue 24's numbers at cells of half a segment, found here by the box-by-box search (and
    # a single acting joint, whose box of poses has one column).
    shortest = criterion.search_fewest_steps(n, 0.5, None)
    assert shortest.exact and shortest.steps == steps
    assert max(abs(a) for a in shortest.angles) == steps
    # The pose found does reach the target, in the model itself.
    arm = MultiJointRobot(n_segments=n, algorithm="random", cell_size=0.5, rng=0)
    headings = [arm.headings[0]]
    for a in shortest.angles:
        headings.append((headings[-1] + a) % 72)
    arm.headings[:] = headings
    arm.update_pose()
    assert arm.reached()
    # And no pose one step nearer does (the box of steps − 1 holds none).
    smaller, exact = criterion._box(
        arm, steps - 1, np.zeros(n - 1, np.int64), np.random.default_rng(0)
    )
    assert smaller is None and exact


def test_the_bound_is_reachable_and_the_old_criterion_is_not():
    # At n = 3 and 200-step episodes the old bound (10%: 20 steps) is below what an ε-greedy
    # learner on the shortest path (19 steps) takes; the new one lets the oracle converge.
    bound = criterion.step_bound(3, 0.5, None, 0.1, 200)
    assert 19 < bound < 40
    arm = MultiJointRobot(n_segments=3, algorithm="random", cell_size=0.5, rng=0)
    steps = criterion._oracle_steps(arm, criterion.fewest_steps(3, 0.5, None).angles, 0.1, 200, 200)
    success = np.ones(len(steps), bool)
    assert analysis.convergence_episode(success, steps, 200) is None
    assert analysis.convergence_episode(success, steps, 200, step_bound=bound) is not None


def test_random_start_poses_take_the_half_turn_bound():
    assert criterion.step_bound(5, 0.5, None, 0.1, 200, "random") == 2 * criterion.HALF_TURN
    assert criterion.step_bound(5, 0.5, None, 0.1, 50, "random") == 50


def test_a_torque_budget_lengthens_the_oracles_episodes():
    free = criterion.step_bound(4, 0.5, None, 0.1, 200)
    budgeted = criterion.step_bound(4, 0.5, None, 0.1, 200, torque_budget=1)
    assert budgeted > free


def _reaches(n, cell_size, grid_size, angles, **arm_parameters):
    """Whether the pose of these joint angles puts the model's tip in its target cell."""
    size = {"cell_size": cell_size} if cell_size is not None else {"grid_size": grid_size}
    arm = MultiJointRobot(n_segments=n, algorithm="random", rng=0, **size, **arm_parameters)
    headings = [arm.headings[0]]
    for a in angles:
        headings.append((headings[-1] + a) % 72)
    arm.headings[:] = headings
    arm.update_pose()
    return arm.reached()


@pytest.mark.parametrize("key", sorted(criterion.FOUND, key=str), ids=str)
def test_every_tabulated_fewest_steps_is_what_the_search_finds(key):
    # The table spares the report the search; were the arm's geometry or the search to
    # change, the entry would be stale, and here it fails.
    assert criterion.search_fewest_steps(*key) == criterion.Shortest(*criterion.FOUND[key])
    shortest = criterion.fewest_steps(*key)
    assert _reaches(*key, shortest.angles)
    assert max(abs(a) for a in shortest.angles) == shortest.steps


def test_a_task_not_tabulated_is_searched(monkeypatch):
    calls = []
    real = criterion.search_fewest_steps
    monkeypatch.setattr(
        criterion, "search_fewest_steps", lambda *key: calls.append(key) or real(*key)
    )
    criterion.fewest_steps.cache_clear()
    try:
        shortest = criterion.fewest_steps(4, 0.7, None)
        assert calls == [(4, 0.7, None, None, 1.0)] and _reaches(4, 0.7, None, shortest.angles)
        criterion.fewest_steps(5, 0.5, 20)  # the grid means nothing beside a cell size
        assert calls == [(4, 0.7, None, None, 1.0)]
    finally:
        criterion.fewest_steps.cache_clear()


def test_an_explicit_target_gets_its_own_fewest_steps_and_bound():
    # The tester's case: a bound from the default target's 17 steps, where (12, 14) needs 21.
    shortest = criterion.fewest_steps(3, None, 20, (12, 14))
    assert shortest.exact and shortest.steps == 21
    assert _reaches(3, None, 20, shortest.angles, target=(12, 14))
    arm = MultiJointRobot(n_segments=3, algorithm="random", grid_size=20, target=(12, 14), rng=0)
    smaller, exact = criterion._box(arm, 20, np.zeros(2, np.int64), np.random.default_rng(0))
    assert smaller is None and exact
    default = analysis._step_bound({"n_segments": 3}, 1000)
    own = analysis._step_bound({"n_segments": 3, "target": "[12, 14]"}, 1000)
    assert default < 21 < own  # reachable for a learner on (12, 14)'s shortest path
    assert own == criterion.step_bound(3, None, 20, 0.1, 1000, target=(12, 14))
    # Another link length is searched on its own arm; listed targets vary by episode.
    longer = criterion.fewest_steps(4, 0.5, None, segment_length=1.3)
    # (the arena scales with the link: the same 12 steps)
    assert _reaches(4, 0.5, None, longer.angles, segment_length=1.3)
    cycled = analysis._step_bound({"n_segments": 3, "target_cells": "[[12, 14]]"}, 1000)
    assert cycled == 2 * criterion.HALF_TURN
