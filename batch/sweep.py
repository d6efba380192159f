"""Sweep definitions: a grid of arm runs, checked before anything runs.

Holds :class:`Sweep` (algorithms × n_segments × seeds × other model parameters, optionally
with further grids beside the first, as scikit-learn's ``ParameterGrid`` takes a list of grids)
and :class:`RunSpec`, one run of it. Running them is :mod:`mesa_rtd_batch.runner`'s business,
storing them :mod:`mesa_rtd_batch.store`'s.
"""

from __future__ import annotations

import importlib
import inspect
import itertools
import math
import os
import sys
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from mesa_rtd.registry import run_user_code
from mesa_rtd.validation import check_int
from mesa_rtd_batch.protocol import (
    DEFAULT_MODEL,
    accepted_algorithms,
    episode_steps,
    load_model,
    model_parameters,
)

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
#: Parameters a sweep sets itself (and the model's ``sweep_size``); the rest of the model's
#: keyword parameters may be swept.
# segment_reporters would turn one row per episode into one per segment and episode.
_RESERVED = {"algorithm", "n_segments", "max_episodes", "rng", "segment_reporters"}


def _reserved(size: str) -> set[str]:
    return (_RESERVED - {"n_segments"}) | {size}


def _model_parameters(model: type) -> dict[str, inspect.Parameter]:
    return model_parameters(model)


#: The largest grid a sweep accepts: beyond it, validation and the run list alone take minutes
#: and the sweep weeks; split it into several sweeps.
MAX_RUNS = 1_000_000
#: The most values one list (algorithms, n_segments, a parameter) may hold: each value is
#: checked by building a model, so this bounds the checks (seeds are only counted).
MAX_VALUES = 1_000
#: Models :meth:`Sweep.validate` builds at most to check combinations beyond the minimum
#: (about half a millisecond each): every combination while the grid is this small.
CHECK_BUDGET = 1_000


@dataclass(frozen=True)
class Sweep:
    """A full-factorial grid of runs of a model (the arm by default).

    Args:
        algorithms: Algorithm names (see :data:`mesa_rtd_models.mjr.ALGORITHMS`; registered
            names too, :func:`mesa_rtd_models.mjr.algorithms.algorithm_names`).
        n_segments: The values of the model's ``sweep_size`` parameter (the arm's segment
            counts; in a TOML file and in ``sweep.json`` listed under that parameter's name).
        seeds: Integer seeds; each combination runs once per seed.
        episodes: ``max_episodes`` of every run.
        parameters: Other model parameters, each a list of values to sweep.
        grids: Further grids run after the first, each a table that may replace its
            ``algorithms``, ``n_segments`` and the values of some of its ``parameters`` (the
            others, the seeds and the episodes are the first grid's). So a parameter that
            belongs to some learners only (``max_influence_distance`` to RTD) is swept for them
            alone instead of repeating every other learner's identical runs.
        plugins: Modules to import before anything is checked, in this process and in every
            worker (:func:`load_plugins`): they register rules of one's own with
            :func:`mesa_rtd.register_algorithm`, whose names ``algorithms`` may then hold.
        model: The model class as ``MODULE:CLASS`` (:mod:`mesa_rtd_batch.protocol`), like
            ``mesa.batch_run(model_cls, ...)``; the arm by default.
    """

    algorithms: tuple[str, ...] = PAPER_ALGORITHMS
    n_segments: tuple[int, ...] = (3, 4, 5)
    seeds: tuple[int, ...] = (0, 1, 2)
    episodes: int = 200
    parameters: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)
    grids: tuple[Mapping[str, Any], ...] = ()
    plugins: tuple[str, ...] = ()
    model: str = DEFAULT_MODEL

    @property
    def model_class(self) -> type:
        """The model class :attr:`model` names (imported on first use)."""
        return load_model(self.model)

    @property
    def size_name(self) -> str:
        """The model's ``sweep_size`` parameter, which :attr:`n_segments` lists."""
        return self.model_class.sweep_size

    @classmethod
    def create(
        cls,
        algorithms: Iterable[str] = PAPER_ALGORITHMS,
        n_segments: Iterable[int] = (3, 4, 5),
        seeds: int | Iterable[int] = 3,
        episodes: int = 200,
        parameters: Mapping[str, Any] | None = None,
        grids: Iterable[Mapping[str, Any]] = (),
        plugins: Iterable[str] = (),
        model: str = DEFAULT_MODEL,
    ) -> Sweep:
        """Build and check a sweep; ``seeds`` may be a count (seeds 0…n−1) or a list.

        ``plugins`` are imported first (:func:`load_plugins`), so that the rules they register
        are known when ``algorithms`` is checked; a module named twice is imported once.

        Raises:
            ValueError: If any part of the grid is invalid, before anything runs.
            TypeError: If a value has the wrong type (a table where a list belongs, …).
        """
        if isinstance(seeds, int) and not isinstance(seeds, bool):
            # A count is checked before it becomes a list: seeds = 10**12 must not fill memory.
            seeds = range(check_int("seeds", seeds, low=1, high=MAX_RUNS))
        if parameters is None:
            parameters = {}
        if not isinstance(parameters, Mapping):
            raise TypeError(
                "parameters must be a table of NAME = [values…] (in TOML a [parameters] "
                f"section), got {type(parameters).__name__} {parameters!r}"
            )
        for name in parameters:
            if not isinstance(name, str):
                raise TypeError(f"parameters: a parameter name must be a string, got {name!r}")
        parameters = {name: _as_tuple(name, values) for name, values in parameters.items()}
        plugins = _plugin_names(plugins)
        load_plugins(plugins)
        load_model(model, "model")  # after the plugins: its algorithm names may be theirs
        sweep = cls(
            algorithms=_as_tuple("algorithms", algorithms),
            n_segments=_as_tuple("n_segments", n_segments),
            seeds=_as_tuple("seeds", seeds, limit=MAX_RUNS),
            episodes=episodes,
            parameters=parameters,
            grids=_further_grids(grids, parameters),
            plugins=plugins,
            model=model,
        )
        sweep.validate()
        return sweep

    def validate(self) -> None:
        """Check every value, with models built from the grid, before any run starts.

        Every value of every list is checked, and every (algorithm, n_segments) pair, by
        building a model. Some values are invalid only together (a target beyond a short
        arm's reach, a grid too coarse for a random target); so while the grid has at most
        :data:`CHECK_BUDGET` combinations every combination is built, as a run would build it.
        Beyond that, each value of each parameter is built with every n_segments and with every
        algorithm (the other parameters at their first value) if that fits the budget, else
        with every algorithm if that fits ten budgets (some values are refused with some
        algorithms only), and otherwise once, beside the first values of the others. A
        combination left out of the check that the model still refuses stops the sweep when its
        run starts.

        Raises:
            ValueError: Naming the parameter and what is allowed.
            TypeError: Naming the parameter whose value has the wrong type.
        """
        if getattr(self, "_checked", False):
            return
        load_plugins(_plugin_names(self.plugins))  # before the names they register are read
        model = load_model(self.model, "model")
        size = model.sweep_size
        reserved = _reserved(size)
        known_algorithms = accepted_algorithms(model)
        for algorithms, n_segments, _ in self._grids():
            for algorithm in algorithms:
                if not isinstance(algorithm, str) or algorithm not in known_algorithms:
                    raise ValueError(
                        f"algorithms: unknown algorithm {algorithm!r}; valid: "
                        f"{', '.join(known_algorithms)}"
                    )
            for n in n_segments:
                check_int(size, n, low=2 if self.model == DEFAULT_MODEL else 1)
        for seed in self.seeds:
            check_int("seeds", seed, low=0)
        check_int("episodes", self.episodes, low=1)
        known = _model_parameters(model)
        for name, values in self.parameters.items():
            if name in reserved:
                raise ValueError(
                    f"parameter {name!r} is set by the sweep itself; use its own option"
                )
            if name not in known:
                raise ValueError(
                    f"unknown model parameter {name!r}; "
                    f"valid: {', '.join(sorted(set(known) - reserved))}"
                )
            if not values:
                raise ValueError(f"parameter {name!r} has an empty list of values")
        for place, (algorithms, n_segments, parameters) in enumerate(self._grids()):
            lists = {"algorithms": algorithms, size: n_segments, **parameters}
            if place == 0:
                lists["seeds"] = self.seeds
            for name, values in lists.items():
                key = name  # as the user wrote it: a further grid's own list by its key path
                if place and name in ("algorithms", "n_segments"):
                    key = f"grids[{place}].{name}" if name in self.grids[place - 1] else name
                elif place:
                    own = self.grids[place - 1].get("parameters", {})
                    key = f"grids[{place}].parameters.{name}" if name in own else name
                if name == "target":
                    _check_targets(key, values)
                if name != "seeds" and len(values) > MAX_VALUES:
                    raise ValueError(
                        f"{key} has {len(values):,} values; at most {MAX_VALUES:,} per list "
                        "(each is checked by building a model): split the sweep"
                    )
                _check_distinct(key, values)
        if self.n_runs > MAX_RUNS:
            raise ValueError(
                f"the grid has {self.n_runs:,} runs ({self._shape()}), more than "
                f"{MAX_RUNS:,}: split it into several sweeps"
            )
        self._check_disjoint()
        budget = CHECK_BUDGET // len(self._grids())
        for place, grid in enumerate(self._grids()):
            where = f" of grids[{place}]" if place else ""
            for combination in _checked(*grid, budget, self.size_name):
                try:
                    model(**combination, max_episodes=1, rng=0)
                except (TypeError, ValueError) as error:
                    shown = ", ".join(f"{k}={v!r}" for k, v in combination.items())
                    raise type(error)(f"{error} (in the combination {shown}{where})") from None
                except Exception as error:  # a model of one's own whose __init__ is broken
                    shown = ", ".join(f"{k}={v!r}" for k, v in combination.items())
                    reason = " ".join(str(error).split()) or "no message"
                    raise ValueError(
                        f"model {self.model}: building it with {shown}{where} raised "
                        f"{type(error).__name__}: {reason}"
                    ) from None
        object.__setattr__(self, "_checked", True)  # frozen: a flag outside the fields

    def _grids(self) -> list[tuple[tuple[str, ...], tuple[int, ...], dict[str, tuple]]]:
        """Each grid's (algorithms, n_segments, parameters), the first grid first."""
        grids = [(self.algorithms, self.n_segments, dict(self.parameters))]
        for grid in self.grids:
            grids.append(
                (
                    grid.get("algorithms", self.algorithms),
                    grid.get("n_segments", self.n_segments),
                    {**self.parameters, **grid.get("parameters", {})},
                )
            )
        return grids

    def _grid_sizes(self) -> list[int]:
        """Combinations (without seeds) of each grid."""
        return [
            len(algorithms) * len(n_segments) * math.prod(map(len, parameters.values()))
            for algorithms, n_segments, parameters in self._grids()
        ]

    def _check_disjoint(self) -> None:
        # A combination in two grids would run twice and count its copies as independent.
        if not self.grids:
            return
        seen: set[tuple] = set()
        for combination in self.iter_combinations():
            key = tuple(_identity(v) for v in combination.values())
            if key in seen:
                shown = ", ".join(f"{k}={v!r}" for k, v in combination.items())
                raise ValueError(
                    f"grids overlap: the combination {shown} is in more than one grid "
                    "(it would run the same runs twice)"
                )
            seen.add(key)

    def _shape(self) -> str:
        sizes = [
            f"{len(self.algorithms)} algorithms",
            f"{len(self.n_segments)} segment counts",
            f"{len(self.seeds)} seeds",
            *(f"{len(values)} values of {name}" for name, values in self.parameters.items()),
        ]
        shape = " × ".join(sizes)
        return f"{shape}, and {len(self.grids)} further grids" if self.grids else shape

    def checked_combinations(self) -> list[dict[str, Any]]:
        """The combinations :meth:`validate` builds a model of (see there), without seeds."""
        budget = CHECK_BUDGET // len(self._grids())
        chosen = []
        for algorithms, n_segments, parameters in self._grids():
            chosen += _checked(algorithms, n_segments, parameters, budget, self.size_name)
        return chosen

    def iter_combinations(self) -> Iterator[dict[str, Any]]:
        """Every combination of model parameters (without seeds), in run order, one by one."""
        size = self.size_name
        for algorithms, n_segments, parameters in self._grids():
            names = ["algorithm", size, *parameters]
            grids = [algorithms, n_segments, *parameters.values()]
            for values in itertools.product(*grids):
                yield dict(zip(names, values, strict=True))

    def combinations(self) -> list[dict[str, Any]]:
        """Every combination of model parameters (without seeds), in run order."""
        return list(self.iter_combinations())

    @property
    def n_runs(self) -> int:
        """Number of training runs."""
        return sum(self._grid_sizes()) * len(self.seeds)

    def iter_runs(self) -> Iterator[RunSpec]:
        """Every run, one by one, numbered in combination order with the seed fastest."""
        for index, combination in enumerate(self.iter_combinations()):
            for k, seed in enumerate(self.seeds):
                yield RunSpec(
                    run=index * len(self.seeds) + k,
                    parameters={**combination, "max_episodes": self.episodes},
                    seed=seed,
                    model=self.model,
                )

    def spec(self, run: int) -> RunSpec:
        """The run numbered ``run``, as :meth:`iter_runs` would give it, without iterating.

        Raises:
            ValueError: If ``run`` is not a number of this sweep (0 … ``n_runs`` − 1).
        """
        if not 0 <= run < self.n_runs:
            raise ValueError(f"run {run} is outside this sweep's {self.n_runs} runs")
        index, k = divmod(run, len(self.seeds))
        sizes, place = self._grid_sizes(), 0
        while index >= sizes[place]:
            index -= sizes[place]
            place += 1
        algorithms, n_segments, parameters = self._grids()[place]
        names = ["algorithm", self.size_name, *parameters]
        grids = [algorithms, n_segments, *parameters.values()]
        values = []
        # The last grid varies fastest, as in itertools.product.
        for grid in reversed(grids):
            index, place = divmod(index, len(grid))
            values.append(grid[place])
        combination = dict(zip(names, reversed(values), strict=True))
        return RunSpec(
            run=run,
            parameters={**combination, "max_episodes": self.episodes},
            seed=self.seeds[k],
            model=self.model,
        )

    def runs(self) -> list[RunSpec]:
        """Every run, numbered in combination order with the seed fastest."""
        return list(self.iter_runs())

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (classes, such as a ``segment_class``, by their name)."""
        description = asdict(self)
        description["algorithms"] = list(self.algorithms)
        description["n_segments"] = list(self.n_segments)
        description["seeds"] = list(self.seeds)
        description["parameters"] = {
            name: [_describe(v) for v in values] for name, values in self.parameters.items()
        }
        # Written only when there are further grids: a one-grid sweep's description (and so
        # the sweep.json that --resume compares) is what it always was.
        del description["grids"]
        if self.grids:
            description["grids"] = [
                {
                    key: (
                        {n: [_describe(v) for v in vs] for n, vs in value.items()}
                        if key == "parameters"
                        else list(value)
                    )
                    for key, value in grid.items()
                }
                for grid in self.grids
            ]
        # Only when there are some: the sweep.json of a sweep without plugins stays as it was,
        # so that --resume and `compare` still recognise folders written before plugins.
        plugins = description.pop("plugins")
        if plugins:
            description["plugins"] = list(plugins)
        # Likewise the model, named only when it is not the arm; its sizes go under its own
        # sweep_size name.
        model = description.pop("model")
        if model != DEFAULT_MODEL:
            size = self.size_name
            description = {"model": model, **description}
            description[size] = description.pop("n_segments")
            for grid in description.get("grids", []):
                if "n_segments" in grid:
                    grid[size] = grid.pop("n_segments")
        return description

    @classmethod
    def from_dict(cls, description: Mapping[str, Any]) -> Sweep:
        """Inverse of :meth:`to_dict` (also the shape of a TOML sweep file).

        Raises:
            ValueError: On unknown keys or invalid values.
            TypeError: On values of the wrong type.
        """
        if not isinstance(description, Mapping):
            raise TypeError(f"a sweep is a table of keys, got {type(description).__name__}")
        description = dict(description)
        model = description.get("model", DEFAULT_MODEL)
        size = "n_segments"
        if model != DEFAULT_MODEL:
            load_plugins(_plugin_names(description.get("plugins", ())))
            size = load_model(model, "model").sweep_size
        allowed = {"algorithms", size, "seeds", "episodes", "parameters", "grids"}
        allowed |= {"plugins", "model"}
        unknown = set(description) - allowed
        if unknown:
            raise ValueError(
                f"unknown sweep keys {sorted(map(str, unknown))}; "
                f"allowed: {', '.join(sorted(allowed))}"
            )
        if size in description:
            description["n_segments"] = description.pop(size)
        grids = description.get("grids")
        if size != "n_segments" and isinstance(grids, list):
            description["grids"] = [
                {("n_segments" if k == size else k): v for k, v in grid.items()}
                if isinstance(grid, Mapping) and "n_segments" not in grid
                else grid
                for grid in grids
            ]
        return cls.create(**description)


#: What a further grid may replace.
GRID_KEYS = ("algorithms", "n_segments", "parameters")


def _further_grids(
    grids: Iterable[Mapping[str, Any]], parameters: Mapping[str, tuple[Any, ...]]
) -> tuple[dict[str, Any], ...]:
    """The further grids, checked and with their lists as tuples."""
    if isinstance(grids, Mapping | str) or not isinstance(grids, Iterable):
        raise TypeError(
            "grids must be a list of tables (in TOML [[grids]] sections), got "
            f"{type(grids).__name__} {grids!r}"
        )
    # Counted before any is checked: each is checked, and its combinations built, in turn.
    grids = list(itertools.islice(grids, MAX_VALUES + 1))
    if len(grids) > MAX_VALUES:
        raise ValueError(
            f"grids: more than {MAX_VALUES:,} further grids; at most {MAX_VALUES:,} (each is "
            "checked by building models): split the sweep"
        )
    checked = []
    for place, grid in enumerate(grids, start=1):
        name = f"grids[{place}]"
        if not isinstance(grid, Mapping):
            raise TypeError(f"{name} must be a table, got {type(grid).__name__} {grid!r}")
        unknown = sorted(map(str, set(grid) - set(GRID_KEYS)))
        if unknown:
            raise ValueError(
                f"{name}: unknown keys {unknown}; a further grid may set {', '.join(GRID_KEYS)} "
                "(seeds and episodes are the sweep's)"
            )
        if not grid:
            raise ValueError(f"{name} sets nothing: it would repeat the first grid")
        entry: dict[str, Any] = {}
        for key in ("algorithms", "n_segments"):
            if key in grid:
                entry[key] = _as_tuple(f"{name}.{key}", grid[key])
        if "parameters" in grid:
            own = grid["parameters"]
            if not isinstance(own, Mapping):
                raise TypeError(f"{name}.parameters must be a table of NAME = [values…]")
            for parameter in own:
                if parameter not in parameters:
                    raise ValueError(
                        f"{name}.parameters: {parameter!r} is not swept by the first grid; add "
                        "it to the sweep's parameters (with the value the other runs take) so "
                        "that every run has it"
                    )
            entry["parameters"] = {
                p: _as_tuple(f"{name}.parameters.{p}", v) for p, v in own.items()
            }
        checked.append(entry)
    return tuple(checked)


#: Parameters that the model or the engine refuses in some combinations with each other: in a
#: grid too large to build whole, every combination of their values is built all the same.
_TOGETHER = ("segment_class", "bootstrap", "torque_budget", "torque_penalty")


def _checked(
    algorithms: tuple[str, ...],
    n_segments: tuple[int, ...],
    parameters: Mapping[str, tuple[Any, ...]],
    budget: int,
    size: str = "n_segments",
) -> list[dict[str, Any]]:
    """The combinations of one grid that :meth:`Sweep.validate` builds, within ``budget``."""
    names = ["algorithm", size, *parameters]
    grids = [algorithms, n_segments, *parameters.values()]
    if math.prod(map(len, grids)) <= budget:
        return [dict(zip(names, v, strict=True)) for v in itertools.product(*grids)]
    first = [values[0] for values in grids]
    # Every (algorithm, n_segments) pair with the parameters at their first value ...
    chosen = [(a, n, *first[2:]) for a in algorithms for n in n_segments]
    # ... and each further value of each parameter, across n_segments and algorithms.
    others = [
        (place, value) for place, values in enumerate(grids[2:], start=2) for value in values[1:]
    ]
    axes = len(n_segments) + len(algorithms) - 1  # the pairs below
    across = len(chosen) + len(others) * axes <= budget
    # Some values are refused with some algorithms only (bootstrap="next-decision" with
    # difference rewards; on the engine, with the cooperative rules): each value is built with
    # every algorithm while that stays within ten budgets (half a millisecond a model).
    by_algorithm = len(others) * len(algorithms) <= 10 * budget
    for place, value in others:
        if across:
            pairs = [(first[0], n) for n in n_segments] + [(a, first[1]) for a in algorithms[1:]]
        elif by_algorithm:
            pairs = [(a, first[1]) for a in algorithms]
        else:
            pairs = [(first[0], first[1])]
        for algorithm, n in pairs:
            values = [algorithm, n, *first[2:]]
            values[place] = value
            chosen.append(tuple(values))
    together = [place for place, name in enumerate(names) if name in _TOGETHER]
    if len(together) > 1:
        for combination in itertools.product(*(grids[place] for place in together)):
            for algorithm in algorithms:
                values = [algorithm, *first[1:]]
                for place, value in zip(together, combination, strict=True):
                    values[place] = value
                chosen.append(tuple(values))
    return [dict(zip(names, values, strict=True)) for values in chosen]


def _plugin_names(plugins: Any) -> tuple[str, ...]:
    """``plugins`` as a tuple of module names, each once, in order; refused if not names."""
    if (
        isinstance(plugins, str)
        or not isinstance(plugins, Iterable)
        or isinstance(plugins, Mapping)
    ):
        raise TypeError(f"plugins must be a list of module names, got {plugins!r}")
    names = tuple(itertools.islice(plugins, MAX_VALUES + 1))
    if len(names) > MAX_VALUES:
        raise ValueError(f"plugins has more than {MAX_VALUES:,} modules")
    for name in names:
        if not isinstance(name, str) or not all(part.isidentifier() for part in name.split(".")):
            raise ValueError(
                f"--plugin {name!r}: not a module name (dotted Python identifiers, as for import)"
            )
    return tuple(dict.fromkeys(names))


def load_plugins(modules: Iterable[str], *, working_directory: bool = True) -> None:
    """Import each module (once per process): its rules register themselves on import.

    Modules are found on ``sys.path``, with the working directory appended when it is not on it
    (the ``mesa-rtd`` script does not put it there, ``python -m`` does) unless
    ``working_directory`` is false, so that a plugin file beside the sweep imports as it would
    from ``python -m mesa_rtd_batch.cli``. Worker processes call this too, before their first
    run (:func:`mesa_rtd_batch.runner.execute_run`): registrations made at run time are not
    inherited by a spawned worker. Only modules the user named are imported: a sweep.json's
    list is never imported of itself (see :func:`mesa_rtd_batch.report.read_sweep`).

    Raises:
        ValueError: Naming ``--plugin`` and the module that cannot be imported, and why (an
            exception or an exit while it is imported, :func:`mesa_rtd.registry.run_user_code`).
    """
    modules = list(modules)
    if not modules:
        return
    here = os.getcwd()
    if working_directory and here not in sys.path and "" not in sys.path:
        sys.path.append(here)
    for module in modules:
        if module in sys.modules:
            continue
        try:
            run_user_code(lambda module=module: importlib.import_module(module), module)
        except ValueError as error:
            raise ValueError(f"--plugin {module}: cannot import it ({error})") from None


def _describe(value: Any) -> Any:
    if isinstance(value, type):
        return f"{value.__module__}:{value.__qualname__}"
    return value


def _as_tuple(name: str, values: Any, limit: int = MAX_RUNS) -> tuple[Any, ...]:
    if isinstance(values, Mapping):
        # Iterating a table would sweep its keys: refuse it rather than guess.
        raise TypeError(f"{name} must be a list of values, got a table {dict(values)!r}")
    if isinstance(values, str) or not isinstance(values, Iterable):
        values = [values]
    values = tuple(itertools.islice(values, limit + 1))
    if not values:
        raise ValueError(f"{name} needs at least one value")
    if len(values) > limit:
        raise ValueError(f"{name} has more than {limit:,} values")
    return values


def _identity(value: Any) -> Any:
    """A hashable key under which two values that give the same runs are equal."""
    if isinstance(value, bool):
        return ("bool", value)  # True == 1, but they are different settings
    if isinstance(value, list | tuple):
        return ("seq", tuple(_identity(v) for v in value))
    try:
        hash(value)
    except TypeError:
        return ("repr", repr(value))
    return value


def _check_targets(name: str, values: tuple[Any, ...]) -> None:
    """Refuse a list of targets that is not one: each value is None, a name or a pair.

    ``target = [12, 12]`` would sweep two targets of 12; the one target (12, 12) is
    ``[[12, 12]]``, a list of one pair.
    """
    for value in values:
        if value is None or isinstance(value, str):
            continue
        if not isinstance(value, list | tuple) or len(value) != 2:
            hint = (
                f"; the one target ({values[0]}, {values[1]}) is [{list(values)}]"
                if (len(values) == 2 and all(isinstance(v, int) for v in values))
                else ""
            )
            raise ValueError(
                f'{name}: each value is a target, "random", "none" or a [column, row] '
                f"pair, got {value!r}{hint}"
            )


def _check_distinct(name: str, values: tuple[Any, ...]) -> None:
    # A repeated value would run the same runs twice and count the copies as independent.
    seen: set[Any] = set()
    for value in values:
        key = _identity(value)
        if key in seen:
            raise ValueError(
                f"{name} must be distinct: {value!r} is listed more than once "
                "(it would run the same runs twice)"
            )
        seen.add(key)


@dataclass(frozen=True)
class RunSpec:
    """One training run of a sweep.

    Attributes:
        run: Its number within the sweep.
        parameters: Model keyword parameters (one value each), ``max_episodes`` included.
        seed: The model's ``rng``.
        model: The model class, ``MODULE:CLASS``.
    """

    run: int
    parameters: Mapping[str, Any]
    seed: int
    model: str = DEFAULT_MODEL

    @property
    def max_steps(self) -> int:
        """A step cap the run never reaches: the model stops itself after ``max_episodes``."""
        steps = episode_steps(load_model(self.model), self.parameters)
        return self.parameters["max_episodes"] * steps + 1
