"""Resumable sweeps: killed with SIGKILL midway, resumed, equal to an uninterrupted sweep."""

import json
import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from mesa_rtd_batch.store import SweepFolder
from mesa_rtd_batch.sweep import Sweep
from tests.helpers import REPO_ROOT

GRID = [
    "--algorithms", "rtd-q", "rtd-sarsa-lambda",
    "--segments", "3", "4",
    "--seeds", "4",
    "--episodes", "15",
    "--processes", "1",
    "--quiet",
]  # fmt: skip
RUNS = 2 * 2 * 4


def cli(*args):
    return [sys.executable, "-m", "mesa_rtd_batch.cli", *args]


def stored(out):
    return len(list((out / "runs").glob("run-*.arrow")))


def test_sigkill_then_resume_equals_an_uninterrupted_sweep(tmp_path, reference_sweep):
    out = tmp_path / "killed"
    process = subprocess.Popen(
        cli("sweep", *GRID, "--out", str(out)), cwd=REPO_ROOT, start_new_session=True
    )
    deadline = time.monotonic() + 120
    while (out / "runs").is_dir() is False or stored(out) < 3:
        assert process.poll() is None, "the sweep ended before it could be killed"
        assert time.monotonic() < deadline, "the sweep stored no runs in time"
        time.sleep(0.02)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    done = stored(out)
    assert 3 <= done < RUNS, "the kill came too late to test anything: make the sweep longer"
    assert not (out / "results.parquet").exists()

    resumed = subprocess.run(
        cli("sweep", "--resume", "--out", str(out), "--quiet"), cwd=REPO_ROOT, capture_output=True
    )
    assert resumed.returncode == 0, resumed.stderr.decode()
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["runs_in_last_session"] == RUNS - done  # only the missing runs ran

    a = pd.read_parquet(out / "results.parquet")
    b = pd.read_parquet(reference_sweep(*GRID) / "results.parquet")
    assert len(a) == RUNS * 15
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_two_sweeps_on_one_folder_at_once_are_refused(tmp_path):
    sweep = Sweep.create(algorithms=["rtd-q"], n_segments=[3], seeds=1, episodes=2)
    with (
        SweepFolder(tmp_path / "out", sweep),
        pytest.raises(ValueError, match="another sweep is writing to this folder"),
    ):
        SweepFolder(tmp_path / "out", sweep, resume=True)
    # once the first is done the folder is free again
    SweepFolder(tmp_path / "out", sweep, resume=True).close()


def test_resume_checks_that_the_folder_holds_the_same_sweep(tmp_path):
    sweep = Sweep.create(algorithms=["rtd-q"], n_segments=[3], seeds=1, episodes=2)
    SweepFolder(tmp_path / "out", sweep).close()
    other = Sweep.create(algorithms=["jal"], n_segments=[3], seeds=1, episodes=2)
    with pytest.raises(ValueError, match="holds another sweep"):
        SweepFolder(tmp_path / "out", other, resume=True)
    with pytest.raises(ValueError, match="holds no sweep to resume"):
        SweepFolder(tmp_path / "empty", sweep, resume=True)
