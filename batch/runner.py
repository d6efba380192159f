"""Running sweeps: each run through ``mesa.batch_run``, the runs spread by an executor.

Holds :func:`run_sweep` and :func:`execute_run`. ``mesa.batch_run`` is called in exactly one
place, :func:`execute_run`, for one run at a time, so that Mesa 4's replacement can take its
place and so that every finished run can be stored at once, whichever executor
(:mod:`batch.executors`: local processes, Dask, Ray) ran it.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from functools import partial
from pathlib import Path

import mesa
import pandas as pd
from tqdm.auto import tqdm

from batch.executors import Executor, LocalProcesses
from batch.store import SweepFolder
from batch.sweep import RunSpec, Sweep
from mesa_rtd._validation import check_choice, check_int
from models.mjr import MultiJointRobot
from models.mjr.episodes import EPISODE_COLUMNS

#: Engines a sweep can run on: the Mesa model itself, or the compiled engine that gives the same
#: rows (models/mjr/engine.py; the built-in algorithms only).
ENGINES = ("mesa", "compiled")


def execute_run(spec: RunSpec, engine: str = "mesa") -> tuple[int, pd.DataFrame]:
    """One run's rows (one per episode), tidy: run columns, swept parameters, reporters.

    Args:
        spec: The run.
        engine: ``"mesa"`` runs ``MultiJointRobot`` through ``mesa.batch_run``; ``"compiled"``
            runs the numba engine, which gives the same rows bit for bit.
    """
    if engine == "compiled":
        from models.mjr.engine import run_compiled

        episodes = run_compiled(spec.seed, **spec.parameters).episodes
    else:
        rows = mesa.batch_run(
            MultiJointRobot,
            parameters=dict(spec.parameters),
            rng=[spec.seed],
            number_processes=1,
            data_collection_period=1,
            max_steps=spec.max_steps,
            display_progress=False,
        )
        episodes = pd.DataFrame(rows)[list(EPISODE_COLUMNS)]
    swept = [
        name for name in spec.parameters if name not in ("algorithm", "n_segments", "max_episodes")
    ]
    identity = {
        "run": spec.run,
        "algorithm": spec.parameters["algorithm"],
        "n_segments": spec.parameters["n_segments"],
        "seed": spec.seed,
        **{name: spec.parameters[name] for name in swept},
    }
    frame = pd.DataFrame({name: [value] * len(episodes) for name, value in identity.items()})
    frame = pd.concat([frame, episodes.reset_index(drop=True)], axis=1)
    return spec.run, frame.astype({"Success": bool, "Deadlock": bool})


def check_engine(sweep: Sweep, engine: str) -> None:
    """Refuse, before any run, an engine that cannot run every combination of ``sweep``.

    Raises:
        ValueError: Naming the engine, or the parameter the compiled engine lacks.
    """
    check_choice("engine", engine, ENGINES)
    if engine == "compiled":
        from models.mjr.engine import check_supported

        for combination in sweep.combinations():
            check_supported(**combination)


def run_sweep(
    sweep: Sweep,
    *,
    processes: int = 1,
    progress: bool = True,
    out: Path | None = None,
    resume: bool = False,
    overwrite: bool = False,
    executor: Executor | None = None,
    engine: str = "mesa",
) -> pd.DataFrame:
    """Run a sweep and return one row per run × episode.

    Args:
        sweep: The grid.
        processes: Worker processes (results do not depend on it).
        progress: Show a progress bar.
        out: Store every finished run in this folder as it finishes (see :mod:`batch.store`),
            and the final tables at the end.
        resume: With ``out``: run only the runs the folder does not hold yet.
        overwrite: With ``out``: replace what the folder holds.
        executor: Where the runs execute (see :mod:`batch.executors`); default: ``processes``
            local processes.
        engine: ``"mesa"`` or ``"compiled"`` (same rows; the compiled engine runs the built-in
            algorithms only, and refuses anything else before any run starts).

    Returns:
        Columns ``run, algorithm, n_segments, seed``, the swept parameters, then the model's
        episode reporters (``Episode, Steps, Success, Deadlock, MeanRTDError, …``), sorted by
        run and episode. ``run`` numbers the runs in :meth:`Sweep.runs` order.
    """
    sweep.validate()
    check_engine(sweep, engine)
    run = partial(execute_run, engine=engine)
    if executor is None:
        executor = LocalProcesses(check_int("processes", processes, low=1))
    specs = sweep.runs()
    if out is None:
        results = executor.map_unordered(run, specs)
        return _combine([frame for _, frame in _progress(results, len(specs), progress)])
    start = time.perf_counter()
    with SweepFolder(out, sweep, resume=resume, overwrite=overwrite) as folder:
        done = folder.done()
        todo = [spec for spec in specs if spec.run not in done]
        if progress and done:
            print(f"mesa-rtd: {len(done)} of {len(specs)} runs already done; running {len(todo)}")
        for number, frame in _progress(executor.map_unordered(run, todo), len(todo), progress):
            folder.write_run(number, frame)
        frame = folder.read_runs()
        folder.finish(
            frame,
            seconds=time.perf_counter() - start,
            ran=len(todo),
            ran_on=f"{engine} engine, {executor!r}",
        )
    return frame


def _progress(results: Iterable, total: int, show: bool) -> Iterable:
    return tqdm(results, total=total, disable=not show, unit="run")


def _combine(frames: list[pd.DataFrame]) -> pd.DataFrame:
    frame = pd.concat(frames, ignore_index=True)
    return frame.sort_values(["run", "Episode"], kind="stable").reset_index(drop=True)


def timed_sweep(sweep: Sweep, **kwargs) -> tuple[pd.DataFrame, float]:
    """:func:`run_sweep` and its wall time in seconds."""
    start = time.perf_counter()
    frame = run_sweep(sweep, **kwargs)
    return frame, time.perf_counter() - start
