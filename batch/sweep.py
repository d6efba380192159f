"""Parameter sweeps of the arm into a tidy pandas DataFrame.

Holds :class:`Sweep`, a grid of algorithms × n_segments × seeds × other model parameters,
:func:`run_sweep`, which runs it and returns one row per run × episode, and :func:`save` /
:func:`load` for its Parquet and CSV files.

``mesa.batch_run`` is called in exactly one place, :func:`_execute`, so that another executor
can take its place without touching the rest.
"""

from __future__ import annotations

import inspect
import itertools
import json
import os
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import mesa
import pandas as pd

from mesa_rtd import __version__
from mesa_rtd._validation import check_int
from models.mjr import ALGORITHMS, MultiJointRobot
from models.mjr.model import EPISODE_COLUMNS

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
_RESERVED = {"algorithm", "n_segments", "max_episodes", "rng"}
#: Columns identifying a run, first in the tidy frame.
RUN_COLUMNS = ["run", "algorithm", "n_segments", "seed"]
#: Files a sweep writes into its output folder.
DATA_FILES = ("results.parquet", "results.csv", "sweep.json")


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

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description."""
        description = asdict(self)
        description["parameters"] = {k: list(v) for k, v in self.parameters.items()}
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


def _as_tuple(name: str, values: Any) -> tuple[Any, ...]:
    if isinstance(values, str) or not isinstance(values, Iterable):
        values = [values]
    values = tuple(values)
    if not values:
        raise ValueError(f"{name} needs at least one value")
    return values


def _execute(
    parameters: Mapping[str, Any],
    seeds: Sequence[int],
    *,
    processes: int,
    max_steps: int,
    progress: bool,
) -> list[dict[str, Any]]:
    """Run every combination of ``parameters`` once per seed (the executor seam)."""
    return mesa.batch_run(
        MultiJointRobot,
        parameters=parameters,
        rng=list(seeds),
        number_processes=processes,
        data_collection_period=1,
        max_steps=max_steps,
        display_progress=progress,
    )


def run_sweep(sweep: Sweep, *, processes: int = 1, progress: bool = True) -> pd.DataFrame:
    """Run a sweep and return one row per run × episode.

    Args:
        sweep: The grid.
        processes: Worker processes (results do not depend on it).
        progress: Show a progress bar.

    Returns:
        Columns ``run, algorithm, n_segments, seed``, the swept parameters, then the model's
        episode reporters (``Episode, Steps, Success, Deadlock, MeanRTDError, …``), sorted by
        run and episode. ``run`` numbers the runs in :meth:`Sweep.combinations` order, seed
        fastest.
    """
    sweep.validate()
    processes = check_int("processes", processes, low=1)
    parameters: dict[str, Any] = {
        "algorithm": list(sweep.algorithms),
        "n_segments": list(sweep.n_segments),
        "max_episodes": sweep.episodes,
        **{name: list(values) for name, values in sweep.parameters.items()},
    }
    # The model stops itself after max_episodes; batch_run's step cap must never cut a run short.
    episode_steps = max(sweep.parameters.get("max_episode_steps", (1000,)))
    rows = _execute(
        parameters,
        sweep.seeds,
        processes=processes,
        max_steps=sweep.episodes * episode_steps + 1,
        progress=progress,
    )
    return _tidy(pd.DataFrame(rows), sweep)


def _tidy(frame: pd.DataFrame, sweep: Sweep) -> pd.DataFrame:
    frame = frame.rename(columns={"rng": "seed"})
    swept = list(sweep.parameters)
    # A stable run number: combination order, then seed; independent of batch_run's scheduling.
    order = {
        tuple(combination.values()): index for index, combination in enumerate(sweep.combinations())
    }
    seed_index = {seed: i for i, seed in enumerate(sweep.seeds)}
    keys = zip(*(frame[c] for c in ["algorithm", "n_segments", *swept]), strict=True)
    frame["run"] = [
        order[key] * len(sweep.seeds) + seed_index[seed]
        for key, seed in zip(keys, frame["seed"], strict=True)
    ]
    frame = frame[[*RUN_COLUMNS, *swept, *EPISODE_COLUMNS]]
    frame = frame.sort_values(["run", "Episode"], kind="stable").reset_index(drop=True)
    return frame.astype({"Success": bool, "Deadlock": bool})


def _atomic_write(path: Path, write) -> None:
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(handle)
    try:
        write(temporary)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def check_output_folder(out: Path, *, overwrite: bool = False) -> None:
    """Refuse an output folder that already holds files, unless ``overwrite``.

    Raises:
        ValueError: If ``out`` is a file, or a folder with content and ``overwrite`` is false.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        held = ", ".join(sorted(p.name for p in out.iterdir())[:5])
        raise ValueError(
            f"--out {out} already holds files ({held}); choose another folder or pass --overwrite"
        )


def save(frame: pd.DataFrame, out: Path, sweep: Sweep, *, seconds: float) -> None:
    """Write ``results.parquet``, ``results.csv`` and ``sweep.json`` into ``out`` atomically."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(out / "results.parquet", lambda p: frame.to_parquet(p, index=False))
    _atomic_write(out / "results.csv", lambda p: frame.to_csv(p, index=False))
    meta = {
        "sweep": sweep.to_dict(),
        "runs": sweep.n_runs,
        "rows": len(frame),
        "wall_seconds": round(seconds, 3),
        "mesa_rtd": __version__,
        "mesa": mesa.__version__,
    }
    _atomic_write(out / "sweep.json", lambda p: Path(p).write_text(json.dumps(meta, indent=2)))


def load(folder: Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read a saved sweep: its frame and its ``sweep.json`` description.

    Raises:
        ValueError: If the folder has no readable results.
    """
    folder = Path(folder)
    data = folder / "results.parquet"
    if not data.is_file():
        raise ValueError(f"{folder} holds no results.parquet: is it the --out of a sweep?")
    try:
        frame = pd.read_parquet(data)
        meta = json.loads((folder / "sweep.json").read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"{folder}: cannot read the saved sweep ({error})") from None
    return frame, meta


def timed_sweep(
    sweep: Sweep, *, processes: int = 1, progress: bool = True
) -> tuple[pd.DataFrame, float]:
    """:func:`run_sweep` and its wall time in seconds."""
    start = time.perf_counter()
    frame = run_sweep(sweep, processes=processes, progress=progress)
    return frame, time.perf_counter() - start
