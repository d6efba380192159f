"""The arm's segments: Mesa agents on a continuous space that learn with RTD.

Holds :class:`Segment` and :class:`DifferenceRewardSegment`. Segment 0 is the root R (fixed in
place; it rotates every following segment), the last is the terminal T (it learns nothing and
only measures the tip); the model does the geometry and the segment only asks for it, through
the few members :class:`ArmModel` lists (this module does not import the model).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

from mesa.experimental.continuous_space import ContinuousSpace, ContinuousSpaceAgent

from mesa_rtd import CollectiveAgent, Feedback
from mesa_rtd_models.mjr.physics import ROTATIONS


class ArmModel(Protocol):
    """What a segment needs of its model (:class:`~mesa_rtd_models.mjr.model.MultiJointRobot`)."""

    space: ContinuousSpace
    #: The state encoder the segments observe through (a user's is checked; see the model).
    encode_state: Any
    learns: bool
    #: Whether a segment learns from its difference reward (the algorithm's wiring).
    difference_rewards: bool

    def rotate(self, index: int, steps: int) -> None:
        """Segment ``index`` turns every following segment by ``steps`` × 5°."""

    def performed_action(self, action: int) -> int:
        """The action performed when ``action`` was chosen (it may slip: ``action_noise``)."""

    def reward_without(self, index: int) -> float:
        """The step's reward had segment ``index`` not rotated."""


class Segment(CollectiveAgent, ContinuousSpaceAgent):
    """One segment of the arm; its position is the joint it starts at.

    Args:
        model: The arm.
        index: Position in the chain, 0 for the root.
        **kwargs: ``learner``, ``policy``, ``influence_decay`` for :class:`CollectiveAgent`.
    """

    model: ArmModel

    def __init__(self, model: ArmModel, index: int, **kwargs: Any) -> None:
        super().__init__(model.space, model, **kwargs)
        self.index = index

    def observe(self) -> int:
        """State from the model's state encoder (default: orientation of the next link).

        Raises:
            ValueError: If a user's encoder gives anything but an integer in ``[0, n_states)``.
        """
        return self.model.encode_state(self.model, self.index)

    def perform(self, action: int) -> None:
        """Rotate every following segment 5° left, not at all, or 5° right.

        The rotation may slip to another (the model's ``action_noise``); the learner keeps the
        action it chose.
        """
        self.model.rotate(self.index, ROTATIONS[self.model.performed_action(action)])

    def environment_feedback(self, reward: float, terminal: bool) -> Feedback:
        """The environment's feedback; with difference rewards its reward is D_i = r − r_−i.

        Difference rewards: Wolpert & Tumer (2002), "Optimal payoff functions for members of
        collectives" (the "wonderful life utility": the world utility minus the utility with
        agent i clamped to a null action, here "no rotation").

        r_−i is :meth:`~mesa_rtd_models.mjr.model.MultiJointRobot.reward_without` (the same physics
        function as r, with this segment's rotation undone); the step stays terminal if it
        reached the target, since the episode ends either way. A learner that asks for it
        (:attr:`~mesa_rtd.td.TDLearner.wants_successor`) is told the state it is now in.
        """
        model = self.model
        if model.difference_rewards:
            reward = reward - model.reward_without(self.index)
        feedback = super().environment_feedback(reward, terminal)
        learner = self.learner
        if learner.wants_successor:
            learner.successor = None if terminal else self.observe()
        return feedback

    @property
    def rtd_error(self) -> float:
        """Mean |RTD error| of this segment over the current episode (NaN if it does not learn)."""
        if not self.model.learns:
            return math.nan  # the "random" algorithm's segments hold values but never learn
        return self.episode_rtd_error

    def __repr__(self) -> str:
        return f"Segment({self.index})"


class DifferenceRewardSegment(Segment):
    """A segment credited with the difference it made: each message's reward r becomes r − r_−i.

    Every message the segment hears, the environment's and those of the segments downstream,
    carries r − r_−i instead of r, r_−i being
    :meth:`~mesa_rtd_models.mjr.model.MultiJointRobot.reward_without` for this segment: the
    step's reward had it not rotated (Wolpert & Tumer's difference rewards, applied to every
    message of an RTD rule rather than to an independent learner's one; notebook 02 writes it
    with this hook). The rule's wiring, influence traces and update stay as they are.

    The compiled engine (:func:`~mesa_rtd_models.mjr.engine.run_compiled`) runs this class as it
    is (``segment_class=DifferenceRewardSegment``, rows equal to the Mesa model's); a subclass of
    it, like any other ``segment_class``, runs on the Mesa model only.
    """

    def receive(self, feedback: Feedback, distance: int = 1) -> float:  # noqa: D102
        credited = feedback.reward - self.model.reward_without(self.index)
        return super().receive(feedback.with_reward(credited), distance)

    def receive_all(self, messages: list[tuple[Feedback, float]]) -> float:  # noqa: D102
        without = self.model.reward_without(self.index)
        return super().receive_all([(f.with_reward(f.reward - without), w) for f, w in messages])
