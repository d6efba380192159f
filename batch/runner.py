"""Running sweeps: each run through ``mesa.batch_run``, the runs spread by an executor.

Holds :func:`run_sweep` and :func:`execute_run`. ``mesa.batch_run`` is called in exactly one
place, :func:`execute_run`, for one run at a time, so that Mesa 4's replacement can take its
place and so that every finished run can be stored at once, whichever executor
(:mod:`mesa_rtd_batch.executors`: local processes, Dask, Ray) ran it.
"""

from __future__ import annotations

import importlib
import itertools
import json
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import mesa
import pandas as pd
import pyarrow as pa
from tqdm.auto import tqdm
from tqdm.std import TqdmExperimentalWarning
from tqdm.std import tqdm as console_tqdm

from mesa_rtd.validation import check_choice, check_int
from mesa_rtd_batch.executors import Executor, LocalProcesses, WorkerLostError
from mesa_rtd_batch.protocol import DEFAULT_MODEL, load_model
from mesa_rtd_batch.store import OutputError, SweepFolder, encode_run
from mesa_rtd_batch.sweep import RunSpec, Sweep, load_plugins

#: Engines a sweep can run on: the Mesa model itself, or the compiled engine that gives the same
#: rows (the arm's models/mjr/engine.py; the built-in algorithms only). A model lists the
#: engines it runs on (``engines`` of :class:`~mesa_rtd_batch.protocol.SweepModel`).
ENGINES = ("mesa", "compiled")
#: The install line of the compiled engine's dependency (numba, a main dependency: this is for
#: an environment built without it).
INSTALL_COMPILED = "pip install 'mesa-rtd[compiled]'"
COMPILED_MISSING = f"--engine compiled needs numba, which is not installed: {INSTALL_COMPILED}"
#: Off a terminal, a progress line at most this often (seconds), and one at the end.
LOG_EVERY = 15.0


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by Ctrl-C (or a signal raised as one); what it stored is kept.

    Attributes:
        stored: Runs stored in ``out`` (0 when the sweep had no ``out``, or stored nothing and
            left no folder behind).
        total: Runs of the sweep.
        out: The sweep's folder, or ``None``.
    """

    def __init__(self, stored: int, total: int, out: Path | None) -> None:
        super().__init__(f"interrupted; {stored} of {total} runs stored")
        self.stored = stored
        self.total = total
        self.out = out


def execute_run(
    spec: RunSpec, engine: str = "mesa", plugins: Sequence[str] = ()
) -> tuple[int, pd.DataFrame]:
    """One run's rows (one per episode), tidy: run columns, swept parameters, reporters.

    Args:
        spec: The run.
        engine: ``"mesa"`` runs the sweep's model (``spec.model``) through ``mesa.batch_run``;
            ``"compiled"`` runs the arm's numba engine, which gives the same rows bit for bit.
        plugins: The sweep's plugin modules (:attr:`Sweep.plugins`), imported first: a worker
            process (spawned, or on a cluster) does not inherit what the parent registered.
    """
    identity, episodes = _run_parts(spec, engine, plugins)
    return spec.run, _frame(identity, episodes)


def _run_parts(
    spec: RunSpec, engine: str, plugins: Sequence[str]
) -> tuple[dict[str, Any], pd.DataFrame]:
    """One run's identity (run, algorithm, size, seed, swept parameters) and its episodes' rows."""
    load_plugins(plugins)
    model = load_model(spec.model)
    size = model.sweep_size
    if engine == "compiled":
        engine_module = importlib.import_module(model.compiled_engine)
        episodes = engine_module.run_compiled(spec.seed, **spec.parameters).episodes
    else:
        rows = mesa.batch_run(
            model,
            # Each value in a list of its own: batch_run sweeps a list, and would split a
            # target pair (12, 12) into two runs of target=12.
            parameters={name: [value] for name, value in spec.parameters.items()},
            rng=[spec.seed],
            number_processes=1,
            data_collection_period=1,
            max_steps=spec.max_steps,
            display_progress=False,
        )
        episodes = pd.DataFrame(rows)[list(model.episode_reporters)]
    episodes = episodes.reset_index(drop=True)
    swept = [name for name in spec.parameters if name not in ("algorithm", size, "max_episodes")]
    identity = {
        "run": spec.run,
        "algorithm": spec.parameters["algorithm"],
        size: spec.parameters[size],
        "seed": spec.seed,
        **{name: _column_value(spec.parameters[name]) for name in swept},
    }
    if spec.model == DEFAULT_MODEL:
        # Only where a column is not bool already (the compiled engine's are).
        flags = {name: bool for name in ("Success", "Deadlock") if episodes[name].dtype != bool}
        episodes = episodes.astype(flags) if flags else episodes
    return identity, episodes


def _frame(identity: dict[str, Any], episodes: pd.DataFrame) -> pd.DataFrame:
    """The rows: each identity value repeated, then the episodes' columns."""
    frame = pd.DataFrame({name: [value] * len(episodes) for name, value in identity.items()})
    return pd.concat([frame, episodes], axis=1)


def _stored_run(
    spec: RunSpec, engine: str = "mesa", plugins: Sequence[str] = ()
) -> tuple[int, bytes | pd.DataFrame]:
    """:func:`execute_run`, with its rows encoded as the file the sweep's folder stores.

    Encoding in the worker leaves the sweep's own process only the file to write: there, one
    encoding per run held the lock that the pool's threads need to hand out runs and take in
    results, and the workers waited (164% of 2 cores busy on the task variants). Should the
    encoding fail, the rows are returned as a frame, and storing them names the run's file
    and the reason.
    """
    identity, episodes = _run_parts(spec, engine, plugins)
    try:
        return spec.run, encode_run(identity, episodes)
    except (TypeError, ValueError, pa.ArrowException):
        return spec.run, _frame(identity, episodes)


def _column_value(value: Any) -> Any:
    """A parameter's value as the rows' column holds it: a pair as its JSON text.

    A target (12, 12) is the text ``[12, 12]``, as sweep.json writes it, so that the report
    groups and compares the rows by value (Parquet would give back an unhashable array).
    """
    return json.dumps(list(value)) if isinstance(value, list | tuple) else value


def check_engine(sweep: Sweep, engine: str) -> None:
    """Refuse, before any run, an engine that cannot run every combination of ``sweep``.

    Raises:
        ValueError: Naming the engine, or the parameter the compiled engine lacks.
    """
    check_choice("engine", engine, ENGINES)
    engines = tuple(getattr(sweep.model_class, "engines", ("mesa",)))
    if engine not in engines:
        raise ValueError(
            f"--engine {engine}: the model {sweep.model} runs on {', '.join(engines)} only"
        )
    if engine == "compiled":
        if not compiled_engine_installed():
            raise ValueError(COMPILED_MISSING)
        check_supported = importlib.import_module(sweep.model_class.compiled_engine).check_supported
        # The combinations validation builds (every one while the grid is small, every value
        # and every algorithm × n_segments pair beyond), not all of a million.
        for combination in sweep.checked_combinations():
            check_supported(**combination)


def compiled_engine_installed() -> bool:
    """Whether numba, which the compiled engine needs, can be imported."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def choose_engine(sweep: Sweep) -> tuple[str, str]:
    """The compiled engine if it runs every combination of ``sweep``, else the Mesa model.

    The two give the same rows (bit for bit, by contract), so this only chooses the faster.

    Returns:
        The engine's name and why the Mesa model was taken ("" for the compiled engine).
    """
    if "compiled" not in tuple(getattr(sweep.model_class, "engines", ("mesa",))):
        return "mesa", f"the model {sweep.model} has no compiled engine"
    if not compiled_engine_installed():
        return "mesa", f"the compiled engine needs numba ({INSTALL_COMPILED})"
    try:
        check_engine(sweep, "compiled")
    except ValueError as error:
        return "mesa", f"the compiled engine does not run {error}"
    return "compiled", ""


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
    announce: Callable[[int, Executor], None] | None = None,
    csv: bool = True,
) -> pd.DataFrame:
    """Run a sweep and return one row per run × episode.

    Everything is checked before the output folder is made: the grid, the engine, the
    executor's cluster (an unreachable scheduler is refused at once). The executor then starts
    no more workers than there are runs to do.

    Args:
        sweep: The grid.
        processes: Worker processes (results do not depend on it).
        progress: Show a progress bar; when stderr is not a terminal (a log, a pipe), print
            one line at the end instead of a bar.
        out: Store every finished run in this folder as it finishes (see
            :mod:`mesa_rtd_batch.store`), and the final tables at the end.
        resume: With ``out``: run only the runs the folder does not hold yet.
        overwrite: With ``out``: replace what a sweep wrote into the folder.
        executor: Where the runs execute (see :mod:`mesa_rtd_batch.executors`); default:
            ``processes`` local processes.
        engine: ``"mesa"`` or ``"compiled"`` (same rows; the compiled engine runs the built-in
            algorithms only, and refuses anything else before any run starts).
        announce: Called once all is checked and before the first run, with the number of
            runs to do and the executor that will run them (its workers capped).
        csv: With ``out``: also write ``results.csv`` beside ``results.parquet`` (if false,
            a ``results.csv`` of an earlier session is removed, so the two never disagree).

    Returns:
        Columns ``run, algorithm, n_segments, seed``, the swept parameters, then the model's
        episode reporters (``Episode, Steps, Success, Deadlock, MeanRTDError, …``), sorted by
        run and episode. ``run`` numbers the runs in :meth:`Sweep.runs` order.

    Raises:
        ValueError: For an invalid grid, engine or executor, before any run.
        OutputError: If ``out`` cannot be written; runs stored before are kept (resumable).
    """
    sweep.validate()
    check_engine(sweep, engine)
    run = partial(execute_run, engine=engine, plugins=sweep.plugins)
    if executor is None:
        executor = LocalProcesses(check_int("processes", processes, low=1))
    if hasattr(executor, "check"):
        executor.check()
    if out is None:
        executor = _capped(executor, sweep.n_runs)
        if announce is not None:
            announce(sweep.n_runs, executor)
        specs = sweep.iter_runs()
        results = executor.map_unordered(
            run, _algorithms_first(specs) if engine == "compiled" else specs
        )
        try:
            return _combine([frame for _, frame in _progress(results, sweep.n_runs, progress)])
        except KeyboardInterrupt as error:
            _stop(results)
            raise SweepInterrupted(0, sweep.n_runs, None) from error
    start = time.perf_counter()
    results = iter(())
    with SweepFolder(out, sweep, resume=resume, overwrite=overwrite) as folder:
        try:
            done = folder.done()
            todo = sweep.n_runs - len(done)
            executor = _capped(executor, todo)
            if announce is not None:
                announce(todo, executor)
            if progress and done:
                print(f"mesa-rtd: {len(done)} of {sweep.n_runs} runs already done; running {todo}")
            specs = (spec for spec in sweep.iter_runs() if spec.run not in done)
            if engine == "compiled":
                specs = _algorithms_first(specs)
            stored = partial(_stored_run, engine=engine, plugins=sweep.plugins)
            results = executor.map_unordered(stored, specs)
            for number, rows in _progress(results, todo, progress):
                if isinstance(rows, bytes):
                    folder.write_run_file(number, rows)
                else:
                    folder.write_run(number, rows)
            frame = folder.read_runs()
            folder.finish(
                frame,
                seconds=time.perf_counter() - start,
                ran=todo,
                ran_on=f"{engine} engine, {executor!r}",
                csv=csv,
            )
        except (OutputError, WorkerLostError) as error:
            _stop(results)
            stored = len(folder.done()) if folder.runs_dir.is_dir() else 0
            folder.abandon()  # nothing stored: leave no sweep.json of a sweep that never ran
            if stored:
                then = " once it can be written" if isinstance(error, OutputError) else ""
                raise type(error)(
                    f"{error}; {stored} of {sweep.n_runs} runs are stored in {out}: finish them "
                    f"with --resume{then}"
                ) from error
            raise
        except KeyboardInterrupt as error:
            _stop(results)  # stops the workers (a pool is terminated, not left to finish)
            folder.abandon()
            stored = len(folder.done()) if folder.runs_dir.is_dir() else 0
            raise SweepInterrupted(stored, sweep.n_runs, out) from error
        except BaseException:
            _stop(results)
            folder.abandon()
            raise
    return frame


#: Runs :func:`_algorithms_first` looks ahead at most, for the first run of each algorithm.
LOOK_AHEAD = 10_000


def _algorithms_first(specs: Iterable[RunSpec]) -> Iterator[RunSpec]:
    """The runs, the first of each algorithm (within :data:`LOOK_AHEAD`) before the others.

    Each worker compiles the engine's kernel that its run needs, unless numba's disk cache has
    it (a fresh install has nothing). Handed runs of different algorithms first, most of which
    take different kernels, the workers compile different kernels side by side instead of each
    the same one. The rows are stored by run number, so the order they are run in changes
    nothing else.
    """
    specs = iter(specs)
    ahead = list(itertools.islice(specs, LOOK_AHEAD))
    seen: set[str] = set()
    first = []
    for spec in ahead:
        if spec.parameters["algorithm"] not in seen:
            seen.add(spec.parameters["algorithm"])
            first.append(spec)
    yield from first
    chosen = {spec.run for spec in first}
    yield from (spec for spec in ahead if spec.run not in chosen)
    yield from specs


def _stop(results: Iterable) -> None:
    """Close an executor's result stream, which stops its workers (a pool is terminated)."""
    close = getattr(results, "close", None)
    if close is not None:
        close()


def _capped(executor: Executor, runs: int) -> Executor:
    capped = getattr(executor, "capped", None)
    return executor if capped is None else capped(runs)


def _bar_wanted() -> bool:
    """Whether a live bar helps: on a terminal, or in a notebook (where it is a widget)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TqdmExperimentalWarning)
        from tqdm.autonotebook import tqdm as chosen
    if chosen is not console_tqdm:
        return True
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed stderr
        return False


def _progress(results: Iterable, total: int, show: bool) -> Iterable:
    if not show:
        return results
    if _bar_wanted():
        return tqdm(results, total=total, unit="run")
    return _log_lines(results, total)


def _log_lines(
    results: Iterable, total: int, clock: Callable[[], float] = time.perf_counter
) -> Iterator:
    """The results, with a line on stderr every :data:`LOG_EVERY` seconds and one at the end.

    A log (a file, a pipe, CI) gets no bar redrawn per run, but a long sweep still shows that
    it moves.
    """
    start = last = clock()
    count = 0
    for item in results:
        count += 1
        yield item
        now = clock()
        if now - last >= LOG_EVERY and count < total:
            last = now
            line = f"mesa-rtd: {count}/{total} runs done, {now - start:.0f} s"
            print(line, file=sys.stderr, flush=True)
    if total:
        seconds = clock() - start
        line = f"mesa-rtd: {count}/{total} runs done in {seconds:.1f} s"
        print(line, file=sys.stderr, flush=True)


def _combine(frames: list[pd.DataFrame]) -> pd.DataFrame:
    frame = pd.concat(frames, ignore_index=True)
    return frame.sort_values(["run", "Episode"], kind="stable").reset_index(drop=True)


def timed_sweep(sweep: Sweep, **kwargs) -> tuple[pd.DataFrame, float]:
    """:func:`run_sweep` and its wall time in seconds."""
    start = time.perf_counter()
    frame = run_sweep(sweep, **kwargs)
    return frame, time.perf_counter() - start
