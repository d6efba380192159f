"""The arm's segments: Mesa agents on a continuous space that learn with RTD.

Holds :class:`Segment`. Segment 0 is the root R (fixed in place; it rotates every following
segment), the last is the terminal T (it learns nothing and only measures the tip); the model
does the geometry and the segment only asks for it, through the few members :class:`ArmModel`
lists (this module does not import the model).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

from mesa.experimental.continuous_space import ContinuousSpace, ContinuousSpaceAgent

from mesa_rtd import CollectiveAgent
from models.mjr.physics import ROTATIONS


class ArmModel(Protocol):
    """What a segment needs of its model (:class:`~models.mjr.model.MultiJointRobot` has it)."""

    space: ContinuousSpace
    state_encoder: Any
    learns: bool

    def rotate(self, index: int, steps: int) -> None:
        """Segment ``index`` turns every following segment by ``steps`` × 5°."""

    def performed_action(self, action: int) -> int:
        """The action performed when ``action`` was chosen (it may slip: ``action_noise``)."""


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
        """State from the model's state encoder (default: orientation of the next link)."""
        return self.model.state_encoder(self.model, self.index)

    def perform(self, action: int) -> None:
        """Rotate every following segment 5° left, not at all, or 5° right.

        The rotation may slip to another (the model's ``action_noise``); the learner keeps the
        action it chose.
        """
        self.model.rotate(self.index, ROTATIONS[self.model.performed_action(action)])

    @property
    def rtd_error(self) -> float:
        """Mean |RTD error| of this segment over the current episode (NaN if it does not learn)."""
        if not self.model.learns:
            return math.nan  # the "random" algorithm's segments hold values but never learn
        return self.episode_rtd_error

    def __repr__(self) -> str:
        return f"Segment({self.index})"
