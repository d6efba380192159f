"""Sweep definitions: a grid of arm runs, checked before anything runs.

Holds :class:`Sweep` (algorithms × n_segments × seeds × other model parameters) and
:class:`RunSpec`, one run of it. Running them is :mod:`batch.runner`'s business, storing them
:mod:`batch.store`'s.
"""

from __future__ import annotations

import inspect
import itertools
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from mesa_rtd._validation import check_int
from models.mjr import ALGORITHMS, MultiJointRobot

#: The paper's comparison (§4.2): Joint-RL, the two baselines and RTD with the base rules.
PAPER_ALGORITHMS = (
    "jal",
    "local-joint",
    "independent-q",
    "rtd-q",
    "rtd-sarsa-lambda",
    "rtd-watkins-q-lambda",
    "rtd-peng-q-lambda",
)
#: Parameters a sweep sets itself; the rest of the model's keyword parameters may be swept.
# segment_reporters would turn one row per episode into one per segment and episode.
_RESERVED = {"algorithm", "n_segments", "max_episodes", "rng", "segment_reporters"}


def _model_parameters() -> dict[str, inspect.Parameter]:
    return dict(inspect.signature(MultiJointRobot).parameters)


@dataclass(frozen=True)
class Sweep:
    """A full-factorial grid of arm runs.

    Args:
        algorithms: Algorithm names (see :data:`models.mjr.ALGORITHMS`).
        n_segments: Segment counts.
        seeds: Integer seeds; each combination runs once per seed.
        episodes: ``max_episodes`` of every run.
        parameters: Other model parameters, each a list of values to sweep.
    """

    algorithms: tuple[str, ...] = PAPER_ALGORITHMS
    n_segments: tuple[int, ...] = (3, 4, 5)
    seeds: tuple[int, ...] = (0, 1, 2)
    episodes: int = 200
    parameters: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)

    @classmethod
    def create(
        cls,
        algorithms: Iterable[str] = PAPER_ALGORITHMS,
        n_segments: Iterable[int] = (3, 4, 5),
        seeds: int | Iterable[int] = 3,
        episodes: int = 200,
        parameters: Mapping[str, Any] | None = None,
    ) -> Sweep:
        """Build and check a sweep; ``seeds`` may be a count (seeds 0…n−1) or a list.

        Raises:
            ValueError: If any part of the grid is invalid, before anything runs.
        """
        if isinstance(seeds, int) and not isinstance(seeds, bool):
            seeds = range(check_int("seeds", seeds, low=1))
        sweep = cls(
            algorithms=_as_tuple("algorithms", algorithms),
            n_segments=_as_tuple("n_segments", n_segments),
            seeds=_as_tuple("seeds", seeds),
            episodes=episodes,
            parameters={
                name: _as_tuple(name, values) for name, values in (parameters or {}).items()
            },
        )
        sweep.validate()
        return sweep

    def validate(self) -> None:
        """Check every value, and build one model of every combination, before any run starts.

        Raises:
            ValueError: Naming the parameter and what is allowed.
        """
        for algorithm in self.algorithms:
            if algorithm not in ALGORITHMS:
                raise ValueError(
                    f"algorithms: unknown algorithm {algorithm!r}; valid: {', '.join(ALGORITHMS)}"
                )
        for n in self.n_segments:
            check_int("n_segments", n, low=2)
        for seed in self.seeds:
            check_int("seeds", seed, low=0)
        if len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds must be distinct, got {list(self.seeds)}")
        check_int("episodes", self.episodes, low=1)
        known = _model_parameters()
        for name, values in self.parameters.items():
            if name in _RESERVED:
                raise ValueError(
                    f"parameter {name!r} is set by the sweep itself; use its own option"
                )
            if name not in known:
                raise ValueError(
                    f"unknown model parameter {name!r}; "
                    f"valid: {', '.join(sorted(set(known) - _RESERVED))}"
                )
            if not values:
                raise ValueError(f"parameter {name!r} has an empty list of values")
        for combination in self.combinations():
            try:
                MultiJointRobot(**combination, max_episodes=1, rng=0)
            except (TypeError, ValueError) as error:
                shown = ", ".join(f"{k}={v!r}" for k, v in combination.items())
                raise type(error)(f"{error} (in the combination {shown})") from None

    def combinations(self) -> list[dict[str, Any]]:
        """Every combination of model parameters (without seeds), in run order."""
        names = ["algorithm", "n_segments", *self.parameters]
        grids = [self.algorithms, self.n_segments, *self.parameters.values()]
        return [dict(zip(names, values, strict=True)) for values in itertools.product(*grids)]

    @property
    def n_runs(self) -> int:
        """Number of training runs."""
        return len(self.combinations()) * len(self.seeds)

    def runs(self) -> list[RunSpec]:
        """Every run, numbered in combination order with the seed fastest."""
        return [
            RunSpec(
                run=index * len(self.seeds) + k,
                parameters={**combination, "max_episodes": self.episodes},
                seed=seed,
            )
            for index, combination in enumerate(self.combinations())
            for k, seed in enumerate(self.seeds)
        ]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (classes, such as a ``segment_class``, by their name)."""
        description = asdict(self)
        description["algorithms"] = list(self.algorithms)
        description["n_segments"] = list(self.n_segments)
        description["seeds"] = list(self.seeds)
        description["parameters"] = {
            name: [_describe(v) for v in values] for name, values in self.parameters.items()
        }
        return description

    @classmethod
    def from_dict(cls, description: Mapping[str, Any]) -> Sweep:
        """Inverse of :meth:`to_dict` (also the shape of a TOML sweep file).

        Raises:
            ValueError: On unknown keys or invalid values.
        """
        allowed = {"algorithms", "n_segments", "seeds", "episodes", "parameters"}
        unknown = set(description) - allowed
        if unknown:
            raise ValueError(
                f"unknown sweep keys {sorted(unknown)}; allowed: {', '.join(sorted(allowed))}"
            )
        return cls.create(**description)


def _describe(value: Any) -> Any:
    if isinstance(value, type):
        return f"{value.__module__}:{value.__qualname__}"
    return value


def _as_tuple(name: str, values: Any) -> tuple[Any, ...]:
    if isinstance(values, str) or not isinstance(values, Iterable):
        values = [values]
    values = tuple(values)
    if not values:
        raise ValueError(f"{name} needs at least one value")
    return values


@dataclass(frozen=True)
class RunSpec:
    """One training run of a sweep.

    Attributes:
        run: Its number within the sweep.
        parameters: Model keyword parameters (one value each), ``max_episodes`` included.
        seed: The model's ``rng``.
    """

    run: int
    parameters: Mapping[str, Any]
    seed: int

    @property
    def max_steps(self) -> int:
        """A step cap the run never reaches: the model stops itself after ``max_episodes``."""
        episode_steps = self.parameters.get("max_episode_steps", 1000)
        return self.parameters["max_episodes"] * episode_steps + 1
