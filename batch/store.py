"""A sweep's output folder: one durable file per finished run, a lock, the final tables.

Holds :class:`SweepFolder` and :func:`load`. Layout of a folder::

    sweep.json          the sweep's definition (written first) and, at the end, its figures
    runs/run-000042.arrow     one file per finished run (Arrow IPC), written atomically
    results.parquet     all rows, one per run × episode (written at the end)
    results.csv         the same as CSV (unless ``--no-csv``)

The folder itself is locked (flock) while a sweep writes into it. A run's file is Arrow IPC,
uncompressed: a worker encodes it in under a millisecond and the sweep reads 31,200 of them back
in 8 s, where Parquet took a minute (its cost per file); it is about 2.5 times as large, and
``results.parquet`` is the compact copy. Run files stored as Parquet by an earlier mesa-rtd are
read as well, so such a sweep can still be resumed.

Every file is written under a temporary name and renamed into place, so a sweep killed at any
moment leaves only whole files; ``resume`` then runs just the runs without one.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import json
import math
import numbers
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mesa
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.ipc as ipc
import pyarrow.parquet as pq

from mesa_rtd import __version__
from mesa_rtd_batch.sweep import Sweep

RESULT_FILES = ("results.parquet", "results.csv")
#: What a sweep writes into ``runs/``, and its temporaries there; ``--overwrite`` deletes
#: nothing else.
RUN_FILE = re.compile(r"run-(\d{6,})\.(?:arrow|parquet)")
RUN_TEMPORARY = re.compile(r"\.run-\d{6,}\.(?:arrow|parquet)\..+\.tmp")


def encode_run(identity: dict[str, Any], episodes: pd.DataFrame) -> bytes:
    """One run's rows as the file a sweep's folder stores: ``identity``'s values, then the rows.

    The same rows as ``pd.concat`` of the identity columns (each value repeated) and
    ``episodes`` give, built as Arrow columns directly: a pandas frame per run and its
    conversion took 5 ms of a worker's 40 on the task variants, this well under one.

    Args:
        identity: The run's columns that hold one value (run, algorithm, parameters, …).
        episodes: Its rows, one per episode.

    Raises:
        TypeError, ValueError: If a value has no Arrow column (an ``ArrowException``).
    """
    first = np.zeros(len(episodes), dtype=np.int64)
    columns = {name: pa.array([value]).take(first) for name, value in identity.items()}
    for name in episodes.columns:
        column = episodes[name]
        # Numbers and flags straight from their arrays; anything else as pandas converts it.
        numeric = column.dtype.kind in "biuf"
        columns[name] = pa.array(column.to_numpy()) if numeric else pa.Array.from_pandas(column)
    return _ipc_bytes(pa.table(columns))


def _ipc_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    with ipc.new_file(sink, table.schema) as writer:
        writer.write_table(table)
    return sink.getvalue().to_pybytes()


def _read_run(path: Path) -> pa.Table:
    """A stored run's table, from its Arrow file (or the Parquet file of an earlier mesa-rtd)."""
    if path.suffix == ".parquet":
        return pq.read_table(path)
    # Read whole, then parsed in memory: read through a file, each column's buffers were a
    # read of their own, and 31,200 runs took 17 s instead of 3.
    return ipc.open_file(pa.BufferReader(path.read_bytes())).read_all()


@functools.cache
def _reporters(model: str) -> tuple[str, ...]:
    """The columns a run of ``model`` reports (``Episode`` first), as the protocol declares."""
    from mesa_rtd_batch.protocol import load_model

    reporters = tuple(load_model(model).episode_reporters)
    return reporters if "Episode" in reporters else ("Episode", *reporters)


def _read_by_schema(paths: list[Path]) -> list[pd.DataFrame]:
    """The runs' rows, one frame per schema: the tables of one schema concatenated at once.

    Runs differ in schema (a parameter that is None in one run is a null column there, an
    integer in another), and one table over all of them refuses the cast or, with a unified
    schema, makes the column float instead of the objects ``pd.concat`` makes: so each group of
    one schema is converted at once, and the groups are concatenated as the files were.
    """
    groups: dict[pa.Schema, list[pa.Table]] = {}
    for path in paths:
        table = _read_run(path)
        groups.setdefault(table.schema, []).append(table)
    return [pa.concat_tables(tables).to_pandas() for tables in groups.values()]


class OutputError(OSError):
    """A sweep's output could not be written; the message names the file and the reason."""


def _reason(error: OSError) -> str:
    return error.strerror or " ".join(str(error).split()) or type(error).__name__


def _file_mode() -> int:
    """The mode ``open()`` would give a new file: 0666 less the umask."""
    # The umask can only be read by setting it; 0o077 meanwhile errs on the private side.
    mask = os.umask(0o077)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: Path, write: Callable[[str], None]) -> None:
    """Write ``path`` through ``write(temporary_name)``, then rename it into place.

    The file gets the mode any file the user writes gets (0666 less the umask), not the
    private 0600 of a temporary file.

    Raises:
        OutputError: If the file cannot be written (a read-only folder, a full disk, …); no
            temporary file is left behind.
    """
    path = Path(path)
    try:
        handle, temporary = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"
        )
    except OSError as error:
        raise OutputError(f"cannot write {path} ({_reason(error)})") from error
    os.close(handle)
    try:
        write(temporary)
        os.chmod(temporary, _file_mode())
        with open(temporary, "rb+") as stream:
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException as error:
        with contextlib.suppress(OSError):
            Path(temporary).unlink(missing_ok=True)
        if isinstance(error, OSError) and not isinstance(error, OutputError):
            raise OutputError(f"cannot write {path} ({_reason(error)})") from error
        raise


def _write_json(path: Path, document: dict[str, Any]) -> None:
    atomic_write(path, lambda p: Path(p).write_text(json.dumps(document, indent=2)))


def _refuse_file_above(out: Path) -> None:
    """Refuse an ``out`` that is, or lies below, something other than a folder."""
    for place in (out, *out.parents):
        if place.is_dir():
            return
        if place.exists() or place.is_symlink():
            where = "is" if place == out else f"lies below {place}, which is"
            raise ValueError(f"--out {out} {where} a file, not a folder")


def _make_folders(out: Path) -> list[Path]:
    """Make ``out`` and its missing parents; return those made, outermost first."""
    missing = []
    for place in (out, *out.parents):
        if place.is_dir():
            break
        missing.append(place)
    made: list[Path] = []
    try:
        for place in reversed(missing):
            try:
                place.mkdir()
            except FileExistsError:
                if place.is_dir():
                    continue  # made meanwhile by someone else
                raise
            made.append(place)
    except OSError as error:
        _remove_folders(made)
        where = f"{error.filename}: " if error.filename and str(error.filename) != str(out) else ""
        raise OutputError(f"cannot create --out {out} ({where}{_reason(error)})") from error
    return made


def _remove_folders(folders: list[Path]) -> None:
    for folder in reversed(folders):
        with contextlib.suppress(OSError):
            folder.rmdir()  # only if still empty


class SweepFolder:
    """An output folder a sweep writes into, locked while it does.

    Args:
        out: The folder.
        sweep: The sweep to run into it.
        resume: Continue a sweep killed earlier: the folder must hold the same sweep.
        overwrite: Replace whatever the folder holds.

    Raises:
        ValueError: If the folder holds other data (and neither ``resume`` nor ``overwrite``),
            holds another sweep (``resume``), or another sweep is writing to it now.
    """

    def __init__(
        self, out: Path, sweep: Sweep, *, resume: bool = False, overwrite: bool = False
    ) -> None:
        self.out = Path(out)
        self.sweep = sweep
        self.runs_dir = self.out / "runs"
        self._lock: int | None = None
        if resume and overwrite:
            raise ValueError("--resume and --overwrite exclude each other")
        _refuse_file_above(self.out)
        # What this session made, so that a sweep that fails before storing a run leaves the
        # folder as it found it (see `abandon`).
        self._made = _make_folders(self.out)
        self._wrote_meta = False
        try:
            # Lock the folder itself (no lock file to leave behind), then look at what it
            # holds: a sweep that finishes between the look and the lock cannot slip in.
            self._lock = os.open(self.out, os.O_RDONLY)
            try:
                fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ValueError(
                    f"--out {self.out}: another sweep is writing to this folder right now"
                ) from None
            self._check(resume=resume, overwrite=overwrite)
            if overwrite:
                self._clear()
            self._remove_temporaries()
            # Before any run starts: a stored run that is not the run of its number (copied,
            # renamed, left by another sweep) would be pooled as if it were.
            self._check_stored()
            if not self.runs_dir.is_dir():
                self.runs_dir.mkdir()
                self._made.append(self.runs_dir)
            if not (self.out / "sweep.json").exists():
                _write_json(self.out / "sweep.json", self._meta())
                self._wrote_meta = True
        except OSError as error:
            self.abandon()
            self.close()
            if isinstance(error, OutputError):
                raise
            where = f"{error.filename}: " if error.filename else ""
            message = f"cannot prepare --out {self.out} ({where}{_reason(error)})"
            raise OutputError(message) from error
        except BaseException:
            self.abandon()
            self.close()
            raise

    def _clear(self) -> None:
        """Delete what a sweep wrote here (``--overwrite``), and nothing else."""
        for name in (*RESULT_FILES, "sweep.json"):
            if (self.out / name).is_dir():
                raise ValueError(
                    f"--overwrite: {self.out / name} is a folder, not a sweep's file; "
                    "move it away or choose another --out"
                )
        if self.runs_dir.exists() and not self.runs_dir.is_dir():
            raise ValueError(
                f"--overwrite: {self.runs_dir} is a file, not a sweep's runs folder; "
                "move it away or choose another --out"
            )
        if self.runs_dir.is_dir():
            foreign = sorted(
                p.name
                for p in self.runs_dir.iterdir()
                if not (RUN_FILE.fullmatch(p.name) or RUN_TEMPORARY.fullmatch(p.name))
                or not p.is_file()
            )
            if foreign:
                # Refused before anything is deleted: the folder stays as it was.
                raise ValueError(
                    f"--overwrite: {self.runs_dir} holds files no sweep wrote "
                    f"({', '.join(foreign[:5])}{', …' if len(foreign) > 5 else ''}); "
                    "move them away or choose another --out"
                )
        for name in (*RESULT_FILES, "sweep.json"):
            (self.out / name).unlink(missing_ok=True)
        if self.runs_dir.is_dir():
            for path in self.runs_dir.iterdir():
                path.unlink()

    def _remove_temporaries(self) -> None:
        """Delete the half-written files of a sweep killed here (and only those)."""
        names = [re.escape(name) for name in (*RESULT_FILES, "sweep.json")]
        own = re.compile(rf"\.(?:{'|'.join(names)})\..+\.tmp")
        for path in self.out.iterdir():
            if own.fullmatch(path.name) and path.is_file():
                path.unlink()
        if self.runs_dir.is_dir():
            for path in self.runs_dir.iterdir():
                if RUN_TEMPORARY.fullmatch(path.name) and path.is_file():
                    path.unlink()

    def abandon(self) -> None:
        """Undo this session's start if it stored no run: sweep.json and the folders it made.

        A sweep that failed before its first run (a full disk, …) thus leaves nothing behind;
        once a run is stored the folder is kept, to be finished with ``resume``.
        """
        try:
            if self.runs_dir.is_dir() and any(
                RUN_FILE.fullmatch(p.name) for p in self.runs_dir.iterdir()
            ):
                return
            if self._wrote_meta:
                (self.out / "sweep.json").unlink(missing_ok=True)
                self._wrote_meta = False
        except OSError:
            return
        _remove_folders(self._made)
        self._made = []

    def _check(self, *, resume: bool, overwrite: bool) -> None:
        held = sorted(p.name for p in self.out.iterdir())
        if resume:
            stored = self.out / "sweep.json"
            if not stored.is_file():
                raise ValueError(f"--resume: {self.out} holds no sweep to resume")
            try:
                previous = json.loads(stored.read_text())["sweep"]
            except (OSError, ValueError, KeyError, TypeError) as error:
                raise ValueError(f"--resume: cannot read {stored} ({error})") from None
            if previous != self.sweep.to_dict():
                algorithms = (
                    ", ".join(map(str, previous.get("algorithms", [])))
                    if isinstance(previous, dict)
                    else "?"
                )
                raise ValueError(
                    f"--resume: {self.out} holds another sweep (of {algorithms}); resume it "
                    "without grid options, or choose another --out"
                )
        elif held and not overwrite:
            raise ValueError(
                f"--out {self.out} already holds files ({', '.join(held[:5])}); choose another "
                "folder, pass --resume to finish the sweep there, or --overwrite"
            )

    def _meta(self, **extra: Any) -> dict[str, Any]:
        return {
            "sweep": self.sweep.to_dict(),
            "runs": self.sweep.n_runs,
            "mesa_rtd": __version__,
            "mesa": mesa.__version__,
            **extra,
        }

    def _check_stored(self) -> None:
        """Refuse a stored run file that is not the run its name gives, of this sweep.

        Only the identity columns (and ``Episode``) are compared, so checking a large folder
        costs little beside running it.

        Raises:
            ValueError: Naming the file and what is wrong; it should be deleted and the sweep
                resumed.
        """
        if not self.runs_dir.is_dir():
            return
        # Each reporter column's type, by run: a run whose type is not the others' was damaged
        # (a sweep writes every run's columns alike; only a parameter may be null in one run).
        kinds: dict[str, dict[pa.DataType, list[Path]]] = {}
        for run, paths in sorted(self._stored().items()):
            if len(paths) > 1:
                raise ValueError(
                    f"{self.runs_dir}: run {run} is stored twice ({paths[0].name} and "
                    f"{paths[1].name}); delete one and resume"
                )
            problem = self._stored_problem(run, paths[0], kinds)
            if problem:
                again = " to run it again" if run < self.sweep.n_runs else ""
                raise ValueError(f"{paths[0]}: {problem}; delete it and resume{again}")
        for name, by_type in kinds.items():
            if len(by_type) > 1:
                # The type most runs hold is the sweep's (the lowest-numbered run's on a tie).
                usual = max(by_type, key=lambda kind: len(by_type[kind]))
                odd = next(kind for kind in by_type if kind != usual)
                raise ValueError(
                    f"{by_type[odd][0]}: its column {name} is {odd} where the other stored runs' "
                    f"is {usual}; delete it and resume to run it again"
                )

    def _stored_problem(
        self, run: int, path: Path, kinds: dict[str, dict[pa.DataType, list[Path]]]
    ) -> str:
        """What is wrong with ``path``, the stored file of ``run`` ("" if nothing).

        Records the types of its reporter columns in ``kinds`` (name → type → files).
        """
        sweep = self.sweep
        if run >= sweep.n_runs:
            return f"run {run} is outside this sweep's {sweep.n_runs} runs (0…{sweep.n_runs - 1})"
        spec = sweep.spec(run)
        expected = {
            "run": run,
            "algorithm": spec.parameters["algorithm"],
            sweep.size_name: spec.parameters[sweep.size_name],
            "seed": spec.seed,
            **{name: spec.parameters[name] for name in sweep.parameters},
        }
        try:
            table = _read_run(path)
        except (OSError, ValueError, pa.ArrowException) as error:
            return f"cannot read this stored run ({' '.join(str(error).split())})"
        reporters = _reporters(spec.model)
        columns = table.column_names
        missing = [name for name in (*expected, *reporters) if name not in columns]
        if missing:
            return f"this stored run lacks the columns {', '.join(missing)}"
        known = {"run", "seed", *spec.parameters, *reporters}
        extra = [name for name in columns if name not in known]
        if extra:
            return f"it holds columns no run of this sweep has ({', '.join(extra)})"
        for name in reporters:
            kind = table.schema.field(name).type
            if kind != pa.null():
                kinds.setdefault(name, {}).setdefault(kind, []).append(path)
        for name, value in expected.items():
            held = table.column(name).to_pylist()
            want = _comparable(value)
            odd = [v for v in held if _comparable(v) != want][:1]
            if odd or not held:
                shown = repr(odd[0]) if odd else "nothing"
                return f"it holds {name} = {shown} where run {run} of this sweep has {value!r}"
        episodes = sorted(table.column("Episode").to_pylist(), key=lambda v: (v is None, v))
        if episodes != list(range(1, sweep.episodes + 1)):
            return (
                f"it holds {len(episodes)} rows, not episodes 1…{sweep.episodes} once each as "
                "this sweep runs them"
            )
        return ""

    def run_path(self, run: int) -> Path:
        """File a run's rows are stored in."""
        return self.runs_dir / f"run-{run:06d}.arrow"

    def _stored(self) -> dict[int, list[Path]]:
        """The stored runs' files, by run (more than one: stored twice, in both formats)."""
        stored: dict[int, list[Path]] = {}
        for path in sorted(self.runs_dir.iterdir()):
            match = RUN_FILE.fullmatch(path.name)
            if match:
                stored.setdefault(int(match.group(1)), []).append(path)
        return stored

    def done(self) -> set[int]:
        """Numbers of the runs already stored."""
        return set(self._stored())

    def write_run(self, run: int, rows: pd.DataFrame) -> None:
        """Store one finished run durably.

        Raises:
            OutputError: If it cannot be written, or its rows have no Arrow columns.
        """
        try:
            data = _ipc_bytes(pa.Table.from_pandas(rows, preserve_index=False))
        except (TypeError, ValueError, pa.ArrowException) as error:
            reason = " ".join(str(error).split())
            raise OutputError(f"cannot write {self.run_path(run)} ({reason})") from error
        self.write_run_file(run, data)

    def write_run_file(self, run: int, data: bytes) -> None:
        """Store one finished run durably, already encoded by :func:`encode_run`.

        Raises:
            OutputError: If it cannot be written.
        """
        atomic_write(self.run_path(run), lambda p: Path(p).write_bytes(data))

    def read_runs(self) -> pd.DataFrame:
        """All stored runs' rows, sorted by run and episode.

        Raises:
            ValueError: Naming a stored run file that cannot be read.
        """
        paths = [files[0] for _, files in sorted(self._stored().items())]
        try:
            frames = _read_by_schema(paths)
        except (OSError, ValueError, pa.ArrowException):
            frames = None  # a file that cannot be read: the slow path below names it
        if frames is None:
            frames = []
            for path in paths:
                try:
                    frames.append(_read_run(path).to_pandas())
                except (OSError, ValueError, pa.ArrowException) as error:
                    raise ValueError(
                        f"{path}: cannot read this stored run ({error}); delete it and resume "
                        "to run it again"
                    ) from None
        frame = pd.concat(frames, ignore_index=True)
        # (run, Episode) is unique, so the order does not depend on how the files were read.
        return frame.sort_values(["run", "Episode"], kind="stable").reset_index(drop=True)

    def finish(
        self, frame: pd.DataFrame, *, seconds: float, ran: int, ran_on: str = "", csv: bool = True
    ) -> None:
        """Write the final tables, and the sweep's figures into ``sweep.json``.

        Args:
            frame: All rows.
            seconds: Wall time of this session (added to earlier sessions' on a resume).
            ran: Runs this session executed.
            ran_on: Engine and executor of this session, for the record.
            csv: Also write ``results.csv``; if false, remove one an earlier session wrote.
        """
        atomic_write(self.out / "results.parquet", lambda p: frame.to_parquet(p, index=False))
        if csv:
            atomic_write(self.out / "results.csv", lambda p: frame.to_csv(p, index=False))
        else:
            (self.out / "results.csv").unlink(missing_ok=True)
        try:
            previous = json.loads((self.out / "sweep.json").read_text())
            seconds += float(previous.get("wall_seconds", 0.0))
        except (OSError, ValueError, TypeError, AttributeError):
            pass  # earlier sessions' time is lost with a damaged sweep.json, nothing else
        _write_json(
            self.out / "sweep.json",
            self._meta(
                rows=len(frame),
                wall_seconds=round(seconds, 3),
                runs_in_last_session=ran,
                ran_on=ran_on,
            ),
        )

    def close(self) -> None:
        """Release the lock."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def __enter__(self) -> SweepFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _comparable(value: Any) -> Any:
    """A value as a run spec and a Parquet file both hold it, to compare the two.

    None for None and NaN, floats for numbers (an int next to a None comes back as a float),
    lists for sequences, the value itself otherwise.
    """
    if isinstance(value, bool):
        return ("bool", value)
    if value is None or (isinstance(value, numbers.Real) and math.isnan(value)):
        return None
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, list | tuple):
        return tuple(_comparable(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((str(k), _comparable(v)) for k, v in value.items()))
    return value


def load(folder: Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read a finished sweep: its frame and its ``sweep.json``.

    Raises:
        ValueError: If the folder has no readable results.
    """
    folder = Path(folder)
    data = folder / "results.parquet"
    if not data.is_file():
        raise ValueError(f"{folder} holds no results.parquet: is it the --out of a finished sweep?")
    try:
        frame = pd.read_parquet(data)
        meta = json.loads((folder / "sweep.json").read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"{folder}: cannot read the saved sweep ({error})") from None
    return frame, meta
