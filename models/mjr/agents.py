"""The arm's segments: Mesa agents on a continuous space that learn with RTD.

Holds :class:`Segment`. Segment 0 is the root R (fixed in place; it rotates every following
segment), the last is the terminal T (it learns nothing and only measures the tip); the model
does the geometry and the segment only asks for it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from mesa.experimental.continuous_space import ContinuousSpaceAgent

from mesa_rtd import CollectiveAgent
from models.mjr.world import ROTATIONS

if TYPE_CHECKING:
    from models.mjr.model import MultiJointRobot


class Segment(CollectiveAgent, ContinuousSpaceAgent):
    """One segment of the arm; its position is the joint it starts at.

    Args:
        model: The arm.
        index: Position in the chain, 0 for the root.
        **kwargs: ``learner``, ``policy``, ``influence_decay`` for :class:`CollectiveAgent`.
    """

    model: MultiJointRobot

    def __init__(self, model: MultiJointRobot, index: int, **kwargs: Any) -> None:
        super().__init__(model.space, model, **kwargs)
        self.index = index

    def observe(self) -> int:
        """State from the model's state encoder (default: orientation of the next link)."""
        return self.model.state_encoder(self.model, self.index)

    def perform(self, action: int) -> None:
        """Rotate every following segment 5° left, not at all, or 5° right."""
        self.model.rotate(self.index, ROTATIONS[action])

    @property
    def rtd_error(self) -> float:
        """Mean |RTD error| of this segment over the current episode (NaN if it does not learn)."""
        return self.episode_rtd_error

    def __repr__(self) -> str:
        return f"Segment({self.index})"
