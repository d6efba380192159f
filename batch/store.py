"""A sweep's output folder: one durable file per finished run, a lock, the final tables.

Holds :class:`SweepFolder` and :func:`load`. Layout of a folder::

    sweep.json          the sweep's definition (written first) and, at the end, its figures
    runs/run-000042.parquet   one file per finished run, written atomically as it finishes
    results.parquet     all rows, one per run × episode (written at the end)
    results.csv         the same as CSV

The folder itself is locked (flock) while a sweep writes into it.

Every file is written under a temporary name and renamed into place, so a sweep killed at any
moment leaves only whole files; ``resume`` then runs just the runs without one.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mesa
import pandas as pd

from batch.sweep import Sweep
from mesa_rtd import __version__

RESULT_FILES = ("results.parquet", "results.csv")


def atomic_write(path: Path, write: Callable[[str], None]) -> None:
    """Write ``path`` through ``write(temporary_name)``, then rename it into place."""
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(handle)
    try:
        write(temporary)
        with open(temporary, "rb+") as stream:
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _write_json(path: Path, document: dict[str, Any]) -> None:
    atomic_write(path, lambda p: Path(p).write_text(json.dumps(document, indent=2)))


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
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"--out {self.out} is a file, not a folder")
        if resume and overwrite:
            raise ValueError("--resume and --overwrite exclude each other")
        self.out.mkdir(parents=True, exist_ok=True)
        # Lock the folder itself (no lock file to leave behind), then look at what it holds: a
        # sweep that finishes between the look and the lock cannot slip in.
        self._lock = os.open(self.out, os.O_RDONLY)
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._lock)
            raise ValueError(
                f"--out {self.out}: another sweep is writing to this folder right now"
            ) from None
        try:
            self._check(resume=resume, overwrite=overwrite)
        except BaseException:
            self.close()
            raise
        if overwrite:
            for name in (*RESULT_FILES, "sweep.json"):
                (self.out / name).unlink(missing_ok=True)
            shutil.rmtree(self.runs_dir, ignore_errors=True)
        for stale in [*self.out.glob(".*.tmp"), *self.runs_dir.glob(".*.tmp")]:
            stale.unlink()  # a killed sweep's half-written file
        if not (self.out / "sweep.json").exists():
            _write_json(self.out / "sweep.json", self._meta())
        self.runs_dir.mkdir(exist_ok=True)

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
                    ", ".join(previous.get("algorithms", [])) if isinstance(previous, dict) else "?"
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

    def run_path(self, run: int) -> Path:
        """File of one run's rows."""
        return self.runs_dir / f"run-{run:06d}.parquet"

    def done(self) -> set[int]:
        """Numbers of the runs already stored."""
        return {int(p.stem.split("-")[1]) for p in self.runs_dir.glob("run-*.parquet")}

    def write_run(self, run: int, rows: pd.DataFrame) -> None:
        """Store one finished run durably."""
        atomic_write(self.run_path(run), lambda p: rows.to_parquet(p, index=False))

    def read_runs(self) -> pd.DataFrame:
        """All stored runs' rows, sorted by run and episode."""
        frames = [pd.read_parquet(self.run_path(run)) for run in sorted(self.done())]
        frame = pd.concat(frames, ignore_index=True)
        return frame.sort_values(["run", "Episode"], kind="stable").reset_index(drop=True)

    def finish(self, frame: pd.DataFrame, *, seconds: float, ran: int, ran_on: str = "") -> None:
        """Write the final tables, and the sweep's figures into ``sweep.json``.

        Args:
            frame: All rows.
            seconds: Wall time of this session (added to earlier sessions' on a resume).
            ran: Runs this session executed.
            ran_on: Engine and executor of this session, for the record.
        """
        atomic_write(self.out / "results.parquet", lambda p: frame.to_parquet(p, index=False))
        atomic_write(self.out / "results.csv", lambda p: frame.to_csv(p, index=False))
        previous = json.loads((self.out / "sweep.json").read_text())
        seconds += previous.get("wall_seconds", 0.0)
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
