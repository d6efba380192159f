"""The arm's world: its geometry, the target grid, and the pluggable state encoder and reward.

Holds :class:`Arm` (base, pivot, reach, grid, initial pose, reachability and target draws),
:class:`TargetGrid`, :func:`forward_kinematics`, the default state encoder
:class:`LinkOrientation` and the default reward :class:`GrandPrixReward`. The arithmetic
itself is in :mod:`models.mjr.physics`, shared with the compiled engine; this module gives it
the objects the Mesa model holds.

Angles are whole numbers of 5° steps (72 to a full turn), so rotations are exact integer
arithmetic: a full turn returns to the start pose bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from mesa_rtd.validation import check_int, check_real
from models.mjr import physics
from models.mjr.physics import COS, ROTATIONS, SIN, STEP_DEGREES, TURN, point_distance

#: Action indices.
LEFT, NONE, RIGHT = 0, 1, 2
#: Heading of the root link: straight up.
ROOT_HEADING = TURN // 4
#: Bearing of the default target from the root's pivot, in degrees counter-clockwise from +x.
DEFAULT_TARGET_BEARING = 45.0
#: Fraction of the reach at which the default target lies.
DEFAULT_TARGET_REACH = 0.7

# Kept for code that imported the tables under their old names.
_COS, _SIN = COS, SIN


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
    xs = [0.0] * (len(headings) + 1)
    ys = [0.0] * (len(headings) + 1)
    physics.forward_kinematics(headings, base[0], base[1], segment_length, COS, SIN, xs, ys)
    return list(zip(xs, ys, strict=True))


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
        return physics.cell_of(x, y, self.cell_size)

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
        return physics.cell_distance_range(cell[0], cell[1], self.cell_size, *point)


class Arm:
    """The geometry of an arm of ``n_segments`` equal links over its target grid.

    The root link is fixed and points up from the centre of a square world of side
    ``2 (n_segments + 0.5) segment_length``; every other segment turns about the joint where
    it starts. The reach is the distance from the root's pivot (the end of the root link) to
    the straightened tip, ``(n_segments − 1) segment_length``.

    Args:
        n_segments: All segments, root and terminal included (≥ 2).
        segment_length: Length of each link (> 0).
        grid_size: Target cells per side of the world (≥ 2).
    """

    def __init__(self, n_segments: int, segment_length: float, grid_size: int) -> None:
        self.n_segments = n_segments
        self.segment_length = segment_length
        self.reach = (n_segments - 1) * segment_length
        self.world_size = 2 * (n_segments + 0.5) * segment_length
        self.grid = TargetGrid(self.world_size, grid_size)
        self.base = (self.world_size / 2, self.world_size / 2)
        #: Headings of the pose every episode starts from: all links straight up.
        self.initial_headings = (ROOT_HEADING,) * n_segments
        # Scratch buffers of the kinematics (joint x and y, tip last).
        self._xs = [0.0] * (n_segments + 1)
        self._ys = [0.0] * (n_segments + 1)
        self.pivot = self.points(self.initial_headings)[1]
        self.start_tip = self.tip(self.initial_headings)

    def _kinematics(self, headings: Sequence[int]) -> tuple[float, float]:
        x, y = self.base
        return physics.forward_kinematics(
            headings, x, y, self.segment_length, COS, SIN, self._xs, self._ys
        )

    def tip(self, headings: Sequence[int]) -> tuple[float, float]:
        """The tip of the pose ``headings``."""
        return self._kinematics(headings)

    def points(self, headings: Sequence[int]) -> list[tuple[float, float]]:
        """The start of every link and the tip of the pose ``headings``."""
        self._kinematics(headings)
        return list(zip(self._xs, self._ys, strict=True))

    def place(self, headings: Sequence[int], positions: np.ndarray) -> tuple[float, float]:
        """Write the start of every link of the pose into ``positions`` (n × 2); return the tip."""
        tip = self._kinematics(headings)
        # A column at a time from the float lists: numpy converts those much faster than a
        # list of point tuples, and this runs every step.
        positions[:, 0] = self._xs[:-1]
        positions[:, 1] = self._ys[:-1]
        return tip

    def default_target(self) -> tuple[int, int]:
        """The cell about 0.7 of the reach from the pivot at bearing 45°.

        A one-joint arm's target is on its circle (ratio 1).
        """
        ratio = DEFAULT_TARGET_REACH if self.n_segments > 2 else 1.0
        bearing = math.radians(DEFAULT_TARGET_BEARING)
        return self.grid.cell_of(
            self.pivot[0] + ratio * self.reach * math.cos(bearing),
            self.pivot[1] + ratio * self.reach * math.sin(bearing),
        )

    def check_target(self, target: Any) -> tuple[int, int]:
        """``target`` as a cell after checking it is a reachable cell of the grid.

        ``None`` is :meth:`default_target`.

        Raises:
            ValueError: Naming ``target`` (or its column or row) and what is allowed.
        """
        if target is None:
            return self.default_target()
        message = f"target must be None, 'random' or a (column, row) cell; got {target!r}"
        if isinstance(target, str):
            raise ValueError(message)
        try:
            column, row = target
        except (TypeError, ValueError):
            raise ValueError(message) from None
        cell = (check_int("target column", column), check_int("target row", row))
        if not self.grid.contains(cell):
            raise ValueError(
                f"target {cell} is outside the grid: columns and rows must be in "
                f"[0, {self.grid.grid_size - 1}]"
            )
        if not self.reachable(cell):
            raise ValueError(
                f"target {cell} is beyond the arm's reach: no pose of the "
                f"{self.n_segments}-segment arm puts its tip in that cell"
            )
        return cell

    def reachable(self, cell: tuple[int, int]) -> bool:
        """Whether some pose puts the tip in ``cell``."""
        near, _far = self.grid.distance_range(cell, self.pivot)
        if near > self.reach:
            return False
        if self.n_segments - 1 > 2:
            # 72^k poses cover the disc of radius `reach` far more finely than a cell.
            return True
        x, y = self.base
        return physics.pose_reaches(
            cell[0], cell[1], list(self.initial_headings), x, y, self.segment_length,
            self.grid.cell_size, COS, SIN, TURN, self._xs, self._ys,
        )  # fmt: skip

    def other_cell_reachable(self) -> bool:
        """Whether a cell other than the start cell is reachable (by the straight arm)."""
        start = self.grid.cell_of(*self.start_tip)
        for turn in range(TURN):
            headings = [ROOT_HEADING] + [(ROOT_HEADING + turn) % TURN] * (self.n_segments - 1)
            if self.grid.cell_of(*self.tip(headings)) != start:
                return True
        return False

    def draw_target(self, rng: Any) -> tuple[int, int]:
        """A random reachable cell (:func:`models.mjr.physics.draw_target`) from ``rng``."""
        x, y = self.base
        ok, column, row = physics.draw_target(
            rng, list(self.initial_headings), x, y, self.segment_length, self.grid.cell_size,
            COS, SIN, TURN, self._xs, self._ys,
        )  # fmt: skip
        if not ok:
            # Unreachable in practice: the model checks that other cells are reachable, and a
            # random pose lands outside the start cell far more often than once in 1000 draws.
            raise RuntimeError("could not draw a random target away from the start cell")
        return (column, row)


class StateEncoder(Protocol):
    """Maps a segment's situation to an integer state in ``[0, n_states)``."""

    n_states: int

    def __call__(self, model, index: int) -> int:
        """State of the segment at chain position ``index`` (0 = root)."""


class LinkOrientation:
    """A segment's state: the absolute orientation of the link it rotates, in 72 bins of 5°.

    The link it rotates is the next one in the chain. It is what a joint would sense with an
    absolute angle encoder; it does not include the target, so a policy learned with it is for
    one fixed target. The compiled engine runs it as code :attr:`code` of
    :func:`models.mjr.physics.encode_state`.
    """

    n_states = TURN
    code = physics.STATE_ENCODERS["link-orientation"]

    def __call__(self, model, index: int) -> int:  # noqa: D102
        return physics.link_orientation(model.headings, index)

    def __repr__(self) -> str:
        return "LinkOrientation()"


class Reward(Protocol):
    """The terminal segment's measure of one time step."""

    def __call__(self, previous_distance: float, distance: float, reached: bool) -> float:
        """Reward for a step that moved the tip from ``previous_distance`` to ``distance``."""


class GrandPrixReward:
    """Reward the decrease in tip-to-target distance, plus a grand prix on reaching the target.

    The compiled engine runs it as code :attr:`code` of
    :func:`models.mjr.physics.step_reward` with :attr:`parameters`.

    Args:
        grand_prix: Bonus on reaching the target cell (the paper's "grand-prix reward").
        scale: Factor on the distance decrease.
    """

    code = physics.REWARDS["grand-prix"]

    def __init__(self, grand_prix: float = 10.0, scale: float = 1.0) -> None:
        self.grand_prix = check_real("grand_prix", grand_prix)
        self.scale = check_real("scale", scale)

    @property
    def parameters(self) -> tuple[float, ...]:
        """The numbers :func:`models.mjr.physics.step_reward` takes for this reward."""
        return (self.grand_prix, self.scale)

    def __call__(self, previous_distance: float, distance: float, reached: bool) -> float:  # noqa: D102
        return physics.grand_prix_reward(
            previous_distance, distance, reached, self.grand_prix, self.scale
        )

    def __repr__(self) -> str:
        return f"GrandPrixReward(grand_prix={self.grand_prix!r}, scale={self.scale!r})"


__all__ = [
    "DEFAULT_TARGET_BEARING",
    "DEFAULT_TARGET_REACH",
    "LEFT",
    "NONE",
    "RIGHT",
    "ROOT_HEADING",
    "ROTATIONS",
    "STEP_DEGREES",
    "TURN",
    "Arm",
    "GrandPrixReward",
    "LinkOrientation",
    "Reward",
    "StateEncoder",
    "TargetGrid",
    "forward_kinematics",
    "point_distance",
]
