"""The arm's world: 5° geometry, the target grid, and the pluggable state encoder and reward.

Holds the angle tables, :func:`forward_kinematics`, :class:`TargetGrid`, the default state
encoder :class:`LinkOrientation` and the default reward :class:`GrandPrixReward`.

Angles are whole numbers of 5° steps (72 to a full turn), so rotations are exact integer
arithmetic: a full turn returns to the start pose bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

from mesa_rtd._validation import check_real

#: 5° steps in a full turn.
TURN = 72
#: Degrees per step.
STEP_DEGREES = 360 / TURN
#: Rotation of each action, in steps: left (counter-clockwise) 5°, none, right 5°.
ROTATIONS = (1, 0, -1)
#: Action indices.
LEFT, NONE, RIGHT = 0, 1, 2

_COS = tuple(math.cos(math.radians(k * STEP_DEGREES)) for k in range(TURN))
_SIN = tuple(math.sin(math.radians(k * STEP_DEGREES)) for k in range(TURN))


def point_distance(x0: float, y0: float, x1: float, y1: float) -> float:
    """Euclidean distance between two points.

    The square root of the sum of squares rather than ``math.hypot``: CPython's hypot is an
    algorithm of its own, while this formula is rounded the same way in every IEEE
    implementation, so a compiled engine reproduces it bit for bit.
    """
    dx, dy = x1 - x0, y1 - y0
    return math.sqrt(dx * dx + dy * dy)


def forward_kinematics(
    base: tuple[float, float], headings: Sequence[int], segment_length: float
) -> list[tuple[float, float]]:
    """Joint positions of a chain of equal links.

    Args:
        base: Where link 0 starts.
        headings: Absolute heading of each link, in 5° steps counter-clockwise from +x.
        segment_length: Length of every link.

    Returns:
        ``len(headings) + 1`` points: the start of each link, then the tip.
    """
    x, y = base
    points = [(x, y)]
    for heading in headings:
        x += segment_length * _COS[heading]
        y += segment_length * _SIN[heading]
        points.append((x, y))
    return points


class TargetGrid:
    """A square world of ``grid_size`` × ``grid_size`` cells.

    Args:
        size: Side of the world.
        grid_size: Cells per side.
    """

    def __init__(self, size: float, grid_size: int) -> None:
        self.size = size
        self.grid_size = grid_size
        self.cell_size = size / grid_size

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The (column, row) cell containing point (x, y)."""
        return (math.floor(x / self.cell_size), math.floor(y / self.cell_size))

    def center(self, cell: tuple[int, int]) -> tuple[float, float]:
        """Centre of ``cell``."""
        return ((cell[0] + 0.5) * self.cell_size, (cell[1] + 0.5) * self.cell_size)

    def contains(self, cell: tuple[int, int]) -> bool:
        """Whether ``cell`` lies on the grid."""
        return 0 <= cell[0] < self.grid_size and 0 <= cell[1] < self.grid_size

    def distance_range(
        self, cell: tuple[int, int], point: tuple[float, float]
    ) -> tuple[float, float]:
        """Nearest and farthest distance from ``point`` to any point of ``cell``."""
        x0, y0 = cell[0] * self.cell_size, cell[1] * self.cell_size
        x1, y1 = x0 + self.cell_size, y0 + self.cell_size
        px, py = point
        near = point_distance(0.0, 0.0, max(x0 - px, 0.0, px - x1), max(y0 - py, 0.0, py - y1))
        far = point_distance(
            0.0, 0.0, max(abs(px - x0), abs(px - x1)), max(abs(py - y0), abs(py - y1))
        )
        return near, far


class StateEncoder(Protocol):
    """Maps a segment's situation to an integer state in ``[0, n_states)``."""

    n_states: int

    def __call__(self, model, index: int) -> int:
        """State of the segment at chain position ``index`` (0 = root)."""


class LinkOrientation:
    """A segment's state: the absolute orientation of the link it rotates, in 72 bins of 5°.

    The link it rotates is the next one in the chain. It is what a joint would sense with an
    absolute angle encoder; it does not include the target, so a policy learned with it is for
    one fixed target.
    """

    n_states = TURN

    def __call__(self, model, index: int) -> int:  # noqa: D102
        return model.headings[index + 1]

    def __repr__(self) -> str:
        return "LinkOrientation()"


class Reward(Protocol):
    """The terminal segment's measure of one time step."""

    def __call__(self, previous_distance: float, distance: float, reached: bool) -> float:
        """Reward for a step that moved the tip from ``previous_distance`` to ``distance``."""


class GrandPrixReward:
    """Reward the decrease in tip-to-target distance, plus a grand prix on reaching the target.

    Args:
        grand_prix: Bonus on reaching the target cell (the paper's "grand-prix reward").
        scale: Factor on the distance decrease.
    """

    def __init__(self, grand_prix: float = 10.0, scale: float = 1.0) -> None:
        self.grand_prix = check_real("grand_prix", grand_prix)
        self.scale = check_real("scale", scale)

    def __call__(self, previous_distance: float, distance: float, reached: bool) -> float:  # noqa: D102
        reward = self.scale * (previous_distance - distance)
        return reward + self.grand_prix if reached else reward

    def __repr__(self) -> str:
        return f"GrandPrixReward(grand_prix={self.grand_prix!r}, scale={self.scale!r})"
