"""Defects a hostile tester found in ``mesa-rtd``, each refused in one line before any work.

Stored runs that are not the run their name gives, config files that are empty, nested too
deeply or start with a byte-order mark, names that are not UTF-8, Ctrl-C and SIGTERM during a
sweep, and ``report`` on tampered data or into places it cannot write.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mesa_rtd_batch import report as report_module
from mesa_rtd_batch.cli import main
from mesa_rtd_batch.runner import run_sweep
from mesa_rtd_batch.store import SweepFolder
from mesa_rtd_batch.sweep import Sweep
from tests.helpers import REPO_ROOT

SWEEP = Sweep.create(algorithms=["rtd-q", "jal"], n_segments=[3, 4], seeds=2, episodes=3)


def rows(spec, episodes=3):
    """A stored run's rows as a sweep writes them (made up reporters, of the arm's columns)."""
    return pd.DataFrame(
        {
            "run": spec.run,
            "algorithm": spec.parameters["algorithm"],
            "n_segments": spec.parameters["n_segments"],
            "seed": spec.seed,
            "Episode": range(1, episodes + 1),
            "Steps": 5,
            "Success": True,
            "Deadlock": False,
            **dict.fromkeys(["MeanRTDError", "FinalDistance", "PathLength"], 0.5),
            **dict.fromkeys(["StraightDistance", "RootRotation"], 0.5),
            "GuardSteps": 0,
        }
    )


@pytest.fixture
def killed(tmp_path):
    """A folder of SWEEP that stored runs 0…5 of 8, then died."""
    out = tmp_path / "out"
    with SweepFolder(out, SWEEP) as folder:
        for spec in SWEEP.runs()[:6]:
            folder.write_run(spec.run, rows(spec))
    return out


class Refuses:
    """An executor that fails the test if any run is started."""

    def map_unordered(self, function, items):
        raise AssertionError("a run started before the stored runs were checked")


def resume(out):
    return run_sweep(SWEEP, out=out, resume=True, progress=False, executor=Refuses())


def test_sweep_spec_by_number_is_the_run_of_that_number():
    sweep = Sweep.create(
        algorithms=["rtd-q", "jal"],
        n_segments=[3, 4, 5],
        seeds=[0, 7],
        episodes=2,
        parameters={"alpha": [0.1, 0.2], "gamma": [0.5, 0.6, 0.7]},
    )
    assert [sweep.spec(spec.run) for spec in sweep.iter_runs()] == sweep.runs()
    with pytest.raises(ValueError, match="run 72 is outside this sweep's 72 runs"):
        sweep.spec(72)


@pytest.mark.parametrize(
    ("tamper", "needle"),
    [
        # the tester's repro: a run copied under another run's number
        (lambda runs: shutil.copy(runs / "run-000000.arrow", runs / "run-000007.arrow"),
         "run-000007.arrow: it holds run = 0 where run 7 of this sweep has 7"),
        # a stray file beyond the grid
        (lambda runs: shutil.copy(runs / "run-000000.arrow", runs / "run-000099.arrow"),
         "run-000099.arrow: run 99 is outside this sweep's 8 runs (0…7); delete it and resume"),
        # the right number, the wrong seed (as if from a sweep with other seeds)
        (lambda runs: rows(SWEEP.spec(1)).assign(seed=5, run=0).to_feather(
            runs / "run-000000.arrow"), "it holds seed = 5 where run 0 of this sweep has 0"),
        (lambda runs: rows(SWEEP.spec(4)).assign(algorithm="rtd-q").to_feather(
            runs / "run-000004.arrow"),
         "it holds algorithm = 'rtd-q' where run 4 of this sweep has 'jal'"),
        (lambda runs: rows(SWEEP.spec(2), episodes=2).to_feather(runs / "run-000002.arrow"),
         "it holds 2 rows, not episodes 1…3"),
        (lambda runs: rows(SWEEP.spec(2)).drop(columns="seed").to_feather(
            runs / "run-000002.arrow"), "this stored run lacks the columns seed"),
        # a reporter renamed, dropped or of another type (a damaged file that still reads):
        # pooled, it gave a column of NaN, an extra column, or made Steps float in every run
        (lambda runs: rows(SWEEP.spec(2)).rename(columns={"PathLength": "PathLengthX"}).to_feather(
            runs / "run-000002.arrow"), "this stored run lacks the columns PathLength"),
        (lambda runs: rows(SWEEP.spec(2)).assign(Odd=1).to_feather(runs / "run-000002.arrow"),
         "it holds columns no run of this sweep has (Odd)"),
        (lambda runs: rows(SWEEP.spec(2)).astype({"Steps": float}).to_feather(
            runs / "run-000002.arrow"),
         "its column Steps is double where the other stored runs' is int64"),
        # damaged: refused before the missing runs are computed, not after
        (lambda runs: (runs / "run-000003.arrow").write_bytes(b"garbage"),
         "run-000003.arrow: cannot read this stored run"),
    ],
)  # fmt: skip
def test_resume_refuses_a_stored_run_that_is_not_the_run_of_its_number(killed, tamper, needle):
    tamper(killed / "runs")
    before = sorted(p.name for p in (killed / "runs").iterdir())
    with pytest.raises(ValueError, match="delete it and resume") as info:
        resume(killed)
    assert needle in str(info.value)
    assert "\n" not in str(info.value)
    assert sorted(p.name for p in (killed / "runs").iterdir()) == before
    assert not (killed / "results.parquet").exists()


def test_a_run_stored_twice_is_refused_before_any_run(killed):
    rows(SWEEP.spec(2)).to_parquet(killed / "runs" / "run-000002.parquet", index=False)
    with pytest.raises(ValueError, match="delete one and resume") as info:
        resume(killed)
    assert "run 2 is stored twice (run-000002.arrow and run-000002.parquet)" in str(info.value)


def test_a_run_stored_as_parquet_by_an_earlier_version_is_resumed(tmp_path):
    sweep = Sweep.create(algorithms=["rtd-q"], n_segments=[3], seeds=2, episodes=3)
    whole = run_sweep(sweep, out=tmp_path / "whole", progress=False)
    out = tmp_path / "out"
    run_sweep(sweep, out=out, progress=False)
    runs = out / "runs"
    for path in runs.iterdir():  # as mesa-rtd stored its runs before the Arrow files
        pd.read_feather(path).to_parquet(path.with_suffix(".parquet"), index=False)
        path.unlink()
    (runs / "run-000001.parquet").unlink()
    (out / "results.parquet").unlink()
    resumed = run_sweep(sweep, out=out, resume=True, progress=False)
    pd.testing.assert_frame_equal(resumed, whole, check_exact=True)
    assert sorted(p.name for p in runs.iterdir()) == ["run-000000.parquet", "run-000001.arrow"]


def test_resume_accepts_parameter_columns_that_match(tmp_path):
    sweep = Sweep.create(
        algorithms=["rtd-q"],
        n_segments=[3],
        seeds=1,
        episodes=2,
        parameters={"max_influence_distance": [None, 1]},
    )
    out = tmp_path / "out"
    with SweepFolder(out, sweep) as folder:
        for spec in sweep.runs():
            extra = spec.parameters["max_influence_distance"]
            folder.write_run(spec.run, rows(spec, 2).assign(max_influence_distance=extra))
    SweepFolder(out, sweep, resume=True).close()  # None and 1 both match
    folder = out / "runs" / "run-000001.arrow"
    rows(sweep.spec(1), 2).assign(max_influence_distance=2).to_feather(folder)
    with pytest.raises(ValueError, match="holds max_influence_distance = 2 where run 1"):
        SweepFolder(out, sweep, resume=True)


@pytest.fixture
def refused(tmp_path, capsys):
    def check(argv, *needles):
        out = tmp_path / "o"
        code = main([*argv, "--out", str(out), "--quiet"])
        _, err = capsys.readouterr()
        assert code == 2, err
        assert err.count("\n") == 1 and err.startswith("mesa-rtd: error: "), err
        for needle in needles:
            assert needle in err, err
        assert not out.exists()

    return check


def test_a_config_nested_too_deeply_is_refused(tmp_path, refused):
    config = tmp_path / "deep.toml"
    config.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")  # a RecursionError in tomllib
    refused(["sweep", "--config", str(config)], str(config), "not valid TOML (nested too deeply)")


@pytest.mark.parametrize("text", ["", "\n  \n", "# only a comment\n"])
def test_an_empty_config_is_refused_not_the_default_sweep(tmp_path, refused, text):
    config = tmp_path / "empty.toml"
    config.write_text(text)
    refused(["sweep", "--config", str(config)], f"--config {config}", "leave --config out")


def test_dev_null_as_config_is_refused(refused):
    # A device, not a file: refused before it is opened (a pipe would hang the read).
    refused(["sweep", "--config", os.devnull], f"--config {os.devnull} is not a regular file")


def test_a_config_with_a_byte_order_mark_is_read(tmp_path, capsys):
    config = tmp_path / "bom.toml"
    config.write_bytes(b"\xef\xbb\xbf" + b'algorithms = ["magic-q"]\n')
    code = main(["sweep", "--config", str(config), "--out", str(tmp_path / "o"), "--quiet"])
    # read past the mark: the refusal is about the algorithm, not the file's first byte
    assert code == 2
    assert "unknown algorithm 'magic-q'" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["sweep", "--out", "/tmp/bad\udcff\udcfename"], "--out /tmp/bad\\xff\\xfename"),
        (["report", "bad\udcffdata"], "DATA bad\\xffdata"),
        (["report", "x", "--reproduction", "R\udcff.md"], "--reproduction R\\xff.md"),
    ],
)
def test_a_name_that_is_not_utf8_is_refused_up_front(argv, flag, capsys, monkeypatch, tmp_path):
    # how such a name reaches Python from the command line: as lone surrogates
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"mesa-rtd: error: {flag}: the name is not valid UTF-8\n"
    assert not list(tmp_path.iterdir())


# Runs of a few tenths of a second on the Mesa model (compiled ones take milliseconds): the
# signal comes while runs are still going, not after the last.
#: Enough runs that the sweep is still going when a test stops it, or kills a worker, after the
#: first is stored.
LONG = ["--algorithms", "rtd-q", "--segments", "3", "4", "--seeds", "10", "--episodes", "300"]
LONG += ["--engine", "mesa", "--quiet"]


def cli(*args):
    return [sys.executable, "-m", "mesa_rtd_batch.cli", *args]


#: ``mesa-rtd`` started as a terminal starts it, Ctrl-C not ignored: a process that starts with
#: SIGINT ignored keeps ignoring it (Python then installs no handler), and the suite's worker
#: that runs these tests was once seen to have it ignored (a sweep stopped by Ctrl-C finished).
_AS_FROM_A_TERMINAL = (
    "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "sys.argv[0] = 'mesa-rtd'; runpy.run_module('mesa_rtd_batch.cli', run_name='__main__')"
)


def _stop_after_the_first_run(args, out, stop, timeout):
    """Run ``mesa-rtd sweep *args`` until it stores a run, ``stop(pid)``; (exit code, stderr)."""
    command = [sys.executable, "-c", _AS_FROM_A_TERMINAL, "sweep", *args]
    process = subprocess.Popen(
        [*command, "--processes", "2", "--out", str(out)],
        cwd=REPO_ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 180
        while not list(out.glob("runs/run-*.arrow")):
            assert process.poll() is None, process.communicate()[1].decode()
            assert time.monotonic() < deadline, "no run was stored in time"
            time.sleep(0.02)
        stop(process.pid)
        _, err = process.communicate(timeout=timeout)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    return process.returncode, err.decode()


def _resumed_equals(out, reference):
    resumed = subprocess.run(cli("sweep", "--resume", "--out", str(out), "--quiet"),
                             cwd=REPO_ROOT, capture_output=True, text=True)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    pd.testing.assert_frame_equal(
        pd.read_parquet(out / "results.parquet"),
        pd.read_parquet(reference / "results.parquet"),
        check_exact=True,
    )


@pytest.mark.parametrize(("sent", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_sweep_says_one_line_and_resumes(tmp_path, sent, code, reference_sweep):
    out = tmp_path / "stopped"
    # As a terminal's Ctrl-C reaches every process of the job; a pool whose worker died hung.
    # LONG: with 8 short runs, a loaded machine once let the last finish before the signal.
    returncode, err = _stop_after_the_first_run(
        LONG, out, lambda pid: os.killpg(pid, sent), timeout=60
    )
    assert returncode == code, err
    assert len(err.splitlines()) <= 2, err
    assert "Traceback" not in err and "leaked" not in err
    stored = len(list(out.glob("runs/run-*.arrow")))
    if stored < 20:  # the signal came before the last run: resumable, says so
        assert f"interrupted; {stored} of 20 runs stored; finish with --resume --out {out}" in err
    # the same sweep uninterrupted, built once for these tests
    _resumed_equals(out, reference_sweep(*LONG))


def _pool_workers(pid):
    """The pool's worker processes among ``pid``'s children (not its resource tracker)."""
    children = (Path("/proc") / str(pid) / "task" / str(pid) / "children").read_text().split()
    return [int(c) for c in children if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()]


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads children from /proc")
def test_a_killed_worker_fails_the_sweep_in_one_line_and_it_resumes(tmp_path, reference_sweep):
    out = tmp_path / "broken"
    # killed as by the kernel's OOM killer; multiprocessing.Pool waited for it forever
    returncode, err = _stop_after_the_first_run(
        LONG, out, lambda pid: os.kill(_pool_workers(pid)[0], signal.SIGKILL), timeout=120
    )
    stored = len(list(out.glob("runs/run-*.arrow")))
    assert returncode == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "a worker process ended abruptly" in err
    assert f"{stored} of 20 runs are stored in {out}: finish them with --resume" in err
    _resumed_equals(out, reference_sweep(*LONG))


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "out"
    sweep = Sweep.create(algorithms=["rtd-q"], n_segments=[3], seeds=2, episodes=3,
                         parameters={"max_episode_steps": [100]})  # fmt: skip
    run_sweep(sweep, out=out, progress=False, engine="compiled")
    return out


@pytest.fixture
def data(finished, tmp_path):
    return shutil.copytree(finished, tmp_path / "data")


def report(argv, capsys):
    code = main(["report", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def tamper(folder, change):
    frame = pd.read_parquet(folder / "results.parquet")
    change(frame)
    frame.to_parquet(folder / "results.parquet", index=False)


def set_rows(column, value, where=slice(0, 2)):
    def change(frame):
        if frame[column].dtype.kind in "iu" and not float(value).is_integer():
            frame[column] = frame[column].astype(float)
        frame.loc[where, column] = value

    return change


def nullable_success(frame):
    frame["Success"] = frame["Success"].astype("boolean")
    frame.loc[0, "Success"] = pd.NA


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (set_rows("Steps", -5), "column Steps must hold whole numbers ≥ 0, got -5"),
        (set_rows("Episode", 1.5, 1), "column Episode must hold whole numbers ≥ 1, got 1.5"),
        (set_rows("MeanRTDError", np.nan), "column MeanRTDError has missing values"),
        (set_rows("PathLength", np.nan), "column PathLength has missing values"),
        (set_rows("MeanRTDError", np.inf), "column MeanRTDError holds infinite values"),
        (set_rows("FinalDistance", -np.inf), "column FinalDistance holds infinite values"),
        (set_rows("Episode", 1, 1), "run 0 has episode 1 more than once (columns run, Episode)"),
        (nullable_success, "column Success has missing values"),
    ],
)
def test_report_refuses_tampered_values(data, tmp_path, capsys, change, needle):
    tamper(data, change)
    out = tmp_path / "report"
    code, _, err = report([data, "--out", out], capsys)
    assert code == 2, err
    assert err == f"mesa-rtd: error: {data / 'results.parquet'}: {needle}\n" or (
        err.count("\n") == 1 and needle in err
    ), err  # one line, no RuntimeWarning before it
    assert not out.exists()


def test_report_names_a_data_file_as_data_not_out(tmp_path, capsys):
    (tmp_path / "afile").write_text("")
    code, _, err = report([tmp_path / "afile"], capsys)
    assert code == 2
    assert err == f"mesa-rtd: error: DATA {tmp_path / 'afile'} is a file, not a sweep folder\n"


def test_report_run_count_mismatch_is_coherent(data, capsys):
    import json

    meta = json.loads((data / "sweep.json").read_text())
    meta["runs"] = 36
    (data / "sweep.json").write_text(json.dumps(meta))
    code, _, err = report([data], capsys)
    assert code == 2
    assert f"{data / 'sweep.json'}: runs is 36, but its sweep's grid has 2 runs" in err


def test_report_refuses_a_device_as_reproduction(data, tmp_path, capsys):
    # written under a temporary name and renamed over, it would replace /dev/full by a file
    code, _, err = report([data, "--out", tmp_path / "o", "--reproduction", "/dev/full"], capsys)
    assert code == 2
    assert err == "mesa-rtd: error: --reproduction /dev/full is not a regular file; name a file\n"
    assert os.path.exists("/dev/full") and not os.path.isfile("/dev/full")
    assert not (tmp_path / "o").exists()


def test_a_failed_report_leaves_no_half_written_files(data, tmp_path, capsys, monkeypatch):
    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")

    # the figures and tables are written; then REPRODUCTION.md cannot be
    monkeypatch.setattr(report_module.tempfile, "mkstemp", full_disk)
    out = tmp_path / "o"
    before = sorted(p.name for p in data.iterdir())
    code, _, err = report([data, "--out", out, "--reproduction", tmp_path / "R.md"], capsys)
    assert code == 2
    assert err == (
        f"mesa-rtd: error: --reproduction {tmp_path / 'R.md'}: cannot write it "
        "(No space left on device)\n"
    )
    assert not out.exists()  # made by the report, removed with what it staged there
    assert not (tmp_path / "R.md").exists()
    assert sorted(p.name for p in data.iterdir()) == before
    # into the data folder itself: nothing new there either
    code, _, _ = report([data, "--reproduction", tmp_path / "R.md"], capsys)
    assert code == 2
    assert sorted(p.name for p in data.iterdir()) == before
