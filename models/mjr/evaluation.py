"""Greedy episodes on held-out targets: :class:`Evaluation`, a mixin of the model.

:meth:`Evaluation.evaluate` measures what the learners learned without changing it: it acts
as the model's ``step()`` does but gives no feedback, and puts the episode under way and
``model.rng`` back afterwards. Its compiled counterpart,
:func:`~mesa_rtd_models.mjr.engine.evaluate_compiled`, returns the same frame from an engine
run's tables.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mesa_rtd.policies import EpsilonGreedy
from mesa_rtd.validation import check_int
from mesa_rtd.wirings import greedy_actions
from mesa_rtd_models.mjr.arguments import MAX_INT64
from mesa_rtd_models.mjr.episodes import EpisodeStats

#: Seed of :meth:`Evaluation.evaluate`'s generators: ``[EVALUATION_SEED, 0]`` draws the
#: held-out targets, ``[EVALUATION_SEED, 1]`` the evaluation episodes' own draws.
EVALUATION_SEED = 14

__all__ = ["EVALUATION_SEED", "Evaluation"]


class Evaluation:
    """:meth:`evaluate` of :class:`~mesa_rtd_models.mjr.model.MultiJointRobot` (mixed into it)."""

    def evaluate(
        self, targets: Sequence[Sequence[int]] | None = None, episodes: int = 20
    ) -> pd.DataFrame:
        """Greedy episodes on held-out target cells, leaving what was learned as it was.

        Made for any-target learning (``target="random"`` with a state that sees the target),
        and allowed for a fixed-target model too: it then shows how its policy, learned for one
        cell, does elsewhere (``targets=[model.target]`` evaluates it on its own cell).
        :func:`~mesa_rtd_models.mjr.engine.evaluate_compiled` returns the same frame on the
        compiled engine, from an engine run's tables (``distributed-q`` excepted).

        Each episode starts from the initial pose, and the learning agents act greedily (ε = 0,
        ties broken at random; the ``"random"`` algorithm keeps acting at random) until the tip
        reaches the episode's target or ``max_episode_steps`` pass; ``action_noise`` applies as
        in training, and so does ``torque_budget`` (a step over it fails). Nothing learns: no
        feedback is given and no learner starts a pair, so the Q-values, traces and current
        pairs, the environment feedback a ``"next-decision"`` arm has pending (it never calls
        the activation's ``act``, which would deliver it), the episode under way (pose, target,
        figures), the episode counter, the data collector's rows and ``model.rng`` are as they
        were (its random draws come from generators of their own, seeded from
        :data:`EVALUATION_SEED`, so the same learners give the same
        frame).

        Args:
            targets: The cells, ``(column, row)`` each, checked as ``target`` is; episode k aims
                at ``targets[k % len(targets)]``. ``None``: ``episodes`` cells drawn as
                ``target="random"`` draws them (the tip's cell in a uniformly random pose, never
                the start cell) from a generator seeded ``[EVALUATION_SEED, 0]``: the same cells
                for every model of this geometry, independent of the training's draws, with no
                cell excluded (a training target may come up again).
            episodes: How many episodes (≥ 1).

        Returns:
            One row per episode: ``target`` (the ``(column, row)`` cell), ``Steps`` (int) and
            ``Success`` (bool).

        Raises:
            ValueError: Naming ``targets`` (and the cell) or ``episodes``.
            TypeError: For a ``targets`` or ``episodes`` of the wrong type.
        """
        episodes = check_int("episodes", episodes, low=1, high=MAX_INT64)
        cells = self._evaluation_targets(targets, episodes)
        policy = EpsilonGreedy(0.0) if self.learns else self.policy
        saved = (
            list(self.headings), self.target, self.episode, self.step_rotations,
            self.previous_distance, self.step_reward, self.rng,
        )  # fmt: skip
        rows: list[tuple[tuple[int, int], int, bool]] = []
        try:
            self.rng = rng = np.random.default_rng([EVALUATION_SEED, 1])
            for k in range(episodes):
                self.target = cells[k % len(cells)]
                self.headings[:] = self.arm.initial_headings
                self.update_pose()
                self.episode = EpisodeStats()  # rotate() counts the root's turns here
                steps, reached = 0, False
                while not reached and steps < self.max_episode_steps:
                    self.step_rotations = [0] * self.n_segments
                    start = list(self.headings)
                    # As activation.act() does, without TDLearner.start: no pair, no trace.
                    greedy_actions(self.activation, rng, policy)
                    if self.torque_budget is not None:
                        self._keep_torque_budget(start, 0.0)  # the step's turns may fail
                    self.update_pose()
                    steps += 1
                    reached = self.reached()
                rows.append((self.target, steps, reached))
        finally:
            (
                self.headings[:], self.target, self.episode, self.step_rotations,
                self.previous_distance, self.step_reward, self.rng,
            ) = saved  # fmt: skip
            self.update_pose()
        frame = pd.DataFrame(rows, columns=["target", "Steps", "Success"])
        return frame.astype({"Steps": np.int64, "Success": bool})

    def _evaluation_targets(self, targets: Any, episodes: int) -> list[tuple[int, int]]:
        """The cells of :meth:`evaluate`, checked."""
        if targets is None:
            if not self.arm.other_cell_reachable():
                raise ValueError(
                    f"targets=None draws cells other than the start cell; with grid_size="
                    f"{self.grid_size} the {self.n_segments}-segment arm has none: give targets"
                )
            rng = np.random.default_rng([EVALUATION_SEED, 0])
            return [self.arm.draw_target(rng) for _ in range(episodes)]
        if isinstance(targets, str) or not isinstance(targets, Iterable):
            raise TypeError(
                f"targets must be None or a list of (column, row) cells, got {targets!r}"
            )
        targets = list(targets)
        if not targets:
            raise ValueError("targets must hold at least one (column, row) cell, or be None")
        cells = []
        for k, cell in enumerate(targets):
            if cell is None or isinstance(cell, str):
                raise ValueError(f"targets[{k}] must be a (column, row) cell, got {cell!r}")
            try:
                cells.append(self.arm.check_target(cell))
            except (TypeError, ValueError) as error:
                raise type(error)(f"targets[{k}]: {error}") from None
        return cells
