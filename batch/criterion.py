"""The convergence criterion's step bound, derived from the fewest steps the task needs.

Each step every acting segment turns its own joint by −5°, 0 or +5°, and a turn moves only that
joint's angle to the link before it. So the poses an arm can reach in ``t`` steps from its start
are exactly those whose every joint angle lies within ``t`` steps (5° each) of the start's, and
the fewest steps the task needs is the smallest ``t`` for which one such pose puts the tip in the
target cell (:func:`fewest_steps`): a breadth-first search over poses, done box by box.

A learner that acts greedily on a learnt shortest path still explores (ε-greedy), so its
episodes are longer than the fewest steps. :func:`step_bound` measures how much longer: an
*oracle* that turns every joint straight towards a pose of the fewest steps, and explores as
ε-greedy does, is run for :data:`ORACLE_EPISODES` episodes; the bound is the 95th percentile of
its mean steps over windows of the criterion's length. A learner as good as the oracle then
meets the criterion in 19 windows of 20, at every n, which no fixed share of
``max_episode_steps`` did (10% of 200 steps is 20, while the straight 3-segment arm needs 19).
From a random start pose the fewest steps vary by episode and are at most :data:`HALF_TURN`
(every joint within half a turn of any angle), so the bound is twice that.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from mesa_rtd_models.mjr import MultiJointRobot, physics
from mesa_rtd_models.mjr.physics import COS, SIN, TURN

#: Steps of the most any joint must turn (half a turn, 36 × 5°).
HALF_TURN = TURN // 2
#: Oracle episodes per bound (100 windows of 20).
ORACLE_EPISODES = 2000
#: Episodes per window of the convergence criterion.
WINDOW = 20
#: Poses enumerated at most per box before the search samples instead.
MAX_ENUMERATED = 20_000_000
#: Poses sampled in a box too large to enumerate.
SAMPLES = 400_000


#: :func:`fewest_steps` of the shipped studies' tasks, as the search finds them:
#: (n_segments, cell_size, grid_size) → (steps, angles, exact). The search takes 10 s over
#: n = 3…12, a tenth of a report; ``tests/batch/test_criterion.py`` runs it again for every
#: entry, so an entry the arm's geometry no longer gives fails there.
FOUND: dict[tuple[int, float | None, int | None], tuple[int, tuple[int, ...], bool]] = {
    (2, 0.5, None): (6, (-6,), True),
    (3, 0.5, None): (19, (-19, 19), True),
    (4, 0.5, None): (12, (2, -11, -12), True),
    (5, 0.5, None): (9, (3, -7, -9, -9), True),
    (6, 0.5, None): (7, (4, -6, -7, -7, -7), True),
    (7, 0.5, None): (6, (3, -3, -6, -6, -6, -6), True),
    (8, 0.5, None): (5, (4, -3, -5, -5, -5, -5, -5), True),
    (9, 0.5, None): (5, (5, -4, -4, -3, -5, -5, -4, -2), False),
    (10, 0.5, None): (5, (5, -3, -2, -5, -3, -5, -4, -3, -4), False),
    (11, 0.5, None): (5, (3, 0, 0, -5, -5, -5, -5, -1, -3, -3), False),
    (12, 0.5, None): (4, (2, -1, 1, -4, -2, -4, -4, -3, -4, -3, -4), False),
    (15, 0.5, None): (4, (0, 0, 0, 3, -2, -3, -3, -4, -4, -2, -4, -2, -4, 2), False),
    (20, 0.5, None): (
        3,
        (3, 2, -3, -1, -1, -2, -3, -2, 0, -1, -3, 2, -3, -3, -3, -3, -2, 0, -3),
        False,
    ),
    (25, 0.5, None): (
        3,
        (3, 3, -2, 3, -1, -3, -3, -3, -2, 0, -1, -3, -2, -3, -3, 0, -1, 1, -2, -1, 3, -1, 0, -3),
        False,
    ),
    (30, 0.5, None): (
        3,
        (
            2,
            -1,
            0,
            0,
            -3,
            -2,
            3,
            3,
            -1,
            -2,
            2,
            -1,
            -3,
            -2,
            -2,
            -2,
            -3,
            -3,
            0,
            0,
            -2,
            0,
            -2,
            1,
            -3,
            -3,
            1,
            0,
            -3,
        ),
        False,
    ),
    (2, None, 20): (9, (-9,), True),
    (3, None, 20): (17, (-17, 17), True),
    (4, None, 20): (10, (-1, -8, -10), True),
    (5, None, 20): (8, (0, -4, -8, -8), True),
    (6, None, 20): (6, (3, -6, -5, -6, -6), True),
    (7, None, 20): (6, (-1, 3, -6, -6, -6, -6), True),
    (8, None, 20): (4, (-2, 1, -4, -4, -3, -4, -4), True),
    (9, None, 20): (4, (0, -1, -2, -4, -4, -4, -3, 0), False),
    (10, None, 20): (4, (3, -3, -3, -4, -3, -2, -2, -4, -3), False),
    (11, None, 20): (3, (1, 0, -3, -3, -3, -3, -1, -3, -3, -1), False),
    (12, None, 20): (3, (2, -1, -3, -1, -3, -3, -3, -1, -3, -2, -3), False),
}


@dataclass(frozen=True)
class Shortest:
    """The fewest steps from the start pose to the target cell, and a pose that takes them.

    ``exact`` is false where the boxes were sampled rather than enumerated: then ``steps`` is
    an upper bound (a pose was found in that box; a smaller box may hold one too).
    """

    steps: int
    angles: tuple[int, ...]
    exact: bool


#: A task's target and link length: ``None`` and 1.0 are the model's defaults.
Target = tuple[int, int] | None


def _geometry(
    n_segments: int,
    cell_size: float | None,
    grid_size: int | None,
    target: Target = None,
    segment_length: float = 1.0,
) -> MultiJointRobot:
    params = {"cell_size": cell_size} if cell_size is not None else {"grid_size": grid_size}
    if target is not None:
        params["target"] = target
    return MultiJointRobot(
        n_segments=n_segments, algorithm="random", rng=0, segment_length=segment_length, **params
    )


def _tips(arm: MultiJointRobot, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tips of poses given by their joint angles (relative, in steps), one per row."""
    cos_t, sin_t = np.array(COS), np.array(SIN)
    heading = np.full(angles.shape[0], arm.arm.initial_headings[0], np.int64)
    x = np.full(angles.shape[0], arm.base[0] + arm.segment_length * cos_t[heading[0]])
    y = np.full(angles.shape[0], arm.base[1] + arm.segment_length * sin_t[heading[0]])
    for k in range(angles.shape[1]):
        heading = (heading + angles[:, k]) % TURN
        x = x + arm.segment_length * cos_t[heading]
        y = y + arm.segment_length * sin_t[heading]
    return x, y


def _hits(arm: MultiJointRobot, angles: np.ndarray) -> np.ndarray:
    """Rows of ``angles`` whose tip is in the target cell, checked exactly as the model does."""
    x, y = _tips(arm, angles)
    size = arm.grid.cell_size
    column, row = arm.target
    slack = 1e-9 * size  # the vectorised sums may round otherwise than the model's
    near = (
        (x >= column * size - slack)
        & (x < (column + 1) * size + slack)
        & (y >= row * size - slack)
        & (y < (row + 1) * size + slack)
    )
    found = []
    for angles_row in angles[near]:
        headings = [arm.arm.initial_headings[0]]
        for a in angles_row:
            headings.append((headings[-1] + int(a)) % TURN)
        tip = physics.tip_position(headings, *arm.base, arm.segment_length, COS, SIN)
        if physics.cell_of(*tip, size) == tuple(arm.target):
            found.append(angles_row)
    return np.array(found, np.int64).reshape(-1, angles.shape[1])


def _box(arm: MultiJointRobot, t: int, start: np.ndarray, rng: np.random.Generator):
    """A pose within ``t`` steps of ``start`` (joint angles) with its tip in the target, or None.

    Returns ``(angles or None, exact)``: exact when every pose of the box was tried.
    """
    acting = start.size
    span = np.arange(-t, t + 1)
    if (2 * t + 1) ** acting <= MAX_ENUMERATED:
        # Chunks over the first joint keep the arrays small.
        combinations = list(itertools.product(span, repeat=acting - 1))
        # (one row of no columns for a single acting joint: reshape(-1, 0) is ambiguous)
        rest = np.array(combinations, np.int64).reshape(len(combinations), acting - 1)
        for first in span:
            angles = np.column_stack([np.full(rest.shape[0], first), rest]) + start
            hits = _hits(arm, angles)
            if len(hits):
                return tuple(int(a) for a in hits[0]), True
        return None, True
    angles = rng.integers(-t, t + 1, size=(SAMPLES, acting)) + start
    hits = _hits(arm, angles)
    return (tuple(int(a) for a in hits[0]) if len(hits) else None), False


@functools.cache
def fewest_steps(
    n_segments: int,
    cell_size: float | None = None,
    grid_size: int | None = 20,
    target: Target = None,
    segment_length: float = 1.0,
) -> Shortest:
    """The fewest steps from the straight pose to the target cell (see the module).

    Args:
        n_segments: The arm's segments.
        cell_size: The target cell's side (``None``: ``grid_size`` cells per side).
        grid_size: Cells per side where ``cell_size`` is ``None``.
        target: The target cell, ``(column, row)`` (``None``: the model's default).
        segment_length: Each link's length.
    """
    key = (n_segments, cell_size, None if cell_size is not None else grid_size)
    if target is None and segment_length == 1.0 and key in FOUND:
        return Shortest(*FOUND[key])
    return search_fewest_steps(*key, target, segment_length)


def search_fewest_steps(
    n_segments: int,
    cell_size: float | None = None,
    grid_size: int | None = 20,
    target: Target = None,
    segment_length: float = 1.0,
) -> Shortest:
    """:func:`fewest_steps` by the search, box by box, whether or not :data:`FOUND` holds it."""
    arm = _geometry(n_segments, cell_size, grid_size, target, segment_length)
    rng = np.random.default_rng(24)
    start = np.zeros(n_segments - 1, np.int64)
    exact = True
    for t in range(1, HALF_TURN + 1):
        angles, enumerated = _box(arm, t, start, rng)
        exact = exact and enumerated
        if angles is not None:
            return Shortest(t, angles, exact)
    raise RuntimeError(f"no pose of the {n_segments}-segment arm reaches its target")


def _oracle_steps(
    arm: MultiJointRobot,
    goal: tuple[int, ...],
    epsilon: float,
    max_steps: int,
    episodes: int,
    budget: int | None = None,
) -> np.ndarray:
    """Steps of ``episodes`` episodes of the ε-greedy oracle walking towards ``goal``.

    Under a torque ``budget`` the oracle's greedy turns are those of the first ``budget`` joints
    (root first) still away from the goal, and a step whose turns, explored ones included,
    exceed the budget fails (the pose stays), as the model's does.
    """
    rng = np.random.default_rng(2024)
    goal_angles = np.array(goal, np.int64)
    steps = np.empty(episodes, np.int64)
    size = arm.grid.cell_size
    target = tuple(arm.target)
    for e in range(episodes):
        angles = np.zeros(len(goal), np.int64)
        taken = 0
        while taken < max_steps:
            taken += 1
            greedy = np.sign(goal_angles - angles)
            if budget is not None:
                greedy[np.flatnonzero(greedy)[budget:]] = 0
            explore = rng.random(len(goal)) < epsilon
            random_turn = rng.integers(-1, 2, size=len(goal))
            turns = np.where(explore, random_turn, greedy)
            if budget is None or np.count_nonzero(turns) <= budget:
                angles = angles + turns
            headings = [arm.arm.initial_headings[0]]
            for a in angles:
                headings.append((headings[-1] + int(a)) % TURN)
            tip = physics.tip_position(headings, *arm.base, arm.segment_length, COS, SIN)
            if physics.cell_of(*tip, size) == target:
                break
        steps[e] = taken
    return steps


@functools.cache
def step_bound(
    n_segments: int,
    cell_size: float | None = None,
    grid_size: int | None = 20,
    epsilon: float = 0.1,
    max_episode_steps: int = 1000,
    initial_pose: str = "straight",
    torque_budget: int | None = None,
    random_target: bool = False,
    target: Target = None,
    segment_length: float = 1.0,
) -> float:
    """The criterion's most mean steps per episode over a window (see the module).

    The 95th percentile of the ε-greedy oracle's window means from the straight pose to the
    target (``None``: the model's default; under ``torque_budget`` if given), at most
    ``max_episode_steps``; from a random pose or to random targets, twice :data:`HALF_TURN`.
    """
    if initial_pose == "random" or random_target:
        return float(min(2 * HALF_TURN, max_episode_steps))
    arm = _geometry(n_segments, cell_size, grid_size, target, segment_length)
    shortest = fewest_steps(n_segments, cell_size, grid_size, target, segment_length)
    steps = _oracle_steps(
        arm, shortest.angles, epsilon, max_episode_steps, ORACLE_EPISODES, torque_budget
    )
    windows = steps[: ORACLE_EPISODES // WINDOW * WINDOW].reshape(-1, WINDOW).mean(axis=1)
    return float(min(math.ceil(np.percentile(windows, 95) * 10) / 10, max_episode_steps))


__all__ = ["FOUND", "HALF_TURN", "Shortest", "fewest_steps", "search_fewest_steps", "step_bound"]
