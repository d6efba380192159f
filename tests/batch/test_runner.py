"""Sweeps into pandas: columns, row counts, Parquet, determinism, validation before any run.

The checks of a sweep's grid are in ``test_sweep.py``, the statistics in ``test_analysis.py``.
"""

import numpy as np
import pandas as pd
import pytest

from mesa_rtd_batch import runner
from mesa_rtd_batch.runner import run_sweep
from mesa_rtd_batch.store import load
from mesa_rtd_batch.sweep import Sweep
from tests.helpers import SMALL_SWEEP


@pytest.fixture(scope="module")
def small_frame():
    return run_sweep(Sweep.create(**SMALL_SWEEP), processes=1, progress=False)


def test_columns_and_one_row_per_run_and_episode(small_frame):
    assert list(small_frame.columns[:5]) == [
        "run",
        "algorithm",
        "n_segments",
        "seed",
        "max_episode_steps",
    ]
    for column in ["Episode", "Steps", "Success", "Deadlock", "MeanRTDError", "FinalDistance"]:
        assert column in small_frame.columns
    assert len(small_frame) == 2 * 2 * 2 * 4
    assert small_frame.groupby("run").size().tolist() == [4] * 8
    assert (small_frame.groupby("run").Episode.apply(list) == pd.Series([[1, 2, 3, 4]] * 8)).all()
    assert small_frame.Success.dtype == bool
    assert (small_frame.Steps <= 150).all()
    # run numbers follow the grid: algorithm, n_segments, then seed fastest
    first = small_frame.drop_duplicates("run")
    assert first[["algorithm", "n_segments", "seed"]].values.tolist() == [
        ["rtd-q", 3, 0],
        ["rtd-q", 3, 1],
        ["rtd-q", 4, 0],
        ["rtd-q", 4, 1],
        ["jal", 3, 0],
        ["jal", 3, 1],
        ["jal", 4, 0],
        ["jal", 4, 1],
    ]


def test_parquet_round_trip(small_frame, tmp_path):
    stored = run_sweep(Sweep.create(**SMALL_SWEEP), out=tmp_path, progress=False)
    pd.testing.assert_frame_equal(stored, small_frame, check_exact=True)
    frame, meta = load(tmp_path)
    pd.testing.assert_frame_equal(frame, small_frame, check_exact=True)
    assert meta["rows"] == len(small_frame)
    assert meta["sweep"]["algorithms"] == ["rtd-q", "jal"]
    csv = pd.read_csv(tmp_path / "results.csv")
    assert len(csv) == len(small_frame)
    assert len(list((tmp_path / "runs").glob("run-*.arrow"))) == 8
    assert not list(tmp_path.rglob(".*.tmp"))  # atomic writes leave no temporaries


def test_same_seeds_same_table_whatever_the_processes(small_frame):
    parallel = run_sweep(Sweep.create(**SMALL_SWEEP), processes=2, progress=False)
    pd.testing.assert_frame_equal(parallel, small_frame, check_exact=True)
    other_seeds = run_sweep(Sweep.create(**{**SMALL_SWEEP, "seeds": [5, 6]}), progress=False)
    assert not np.array_equal(other_seeds.Steps.to_numpy(), small_frame.Steps.to_numpy())


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"algorithms": ["rtd-q", "td-lambda"]}, "unknown algorithm 'td-lambda'"),
        ({"algorithms": []}, "algorithms needs at least one value"),
        ({"n_segments": [1]}, "n_segments"),
        ({"seeds": 0}, "seeds"),
        ({"seeds": [1, 1]}, "distinct"),
        ({"episodes": 0}, "episodes"),
        ({"parameters": {"alpha": []}}, "alpha"),
        ({"parameters": {"alpha": [0.1, 2.0]}}, "alpha"),
        ({"parameters": {"speed": [1]}}, "unknown model parameter 'speed'"),
        ({"parameters": {"rng": [1]}}, "set by the sweep"),
        ({"algorithms": ["jal", "rtd-q", "jal"]}, "algorithms must be distinct: 'jal'"),
        ({"n_segments": [3, 4, 3]}, "n_segments must be distinct: 3"),
        ({"parameters": {"alpha": [0.1, 0.2, 0.1]}}, "alpha must be distinct: 0.1"),
        ({"parameters": {"target": [(1, 8), [1, 8]]}}, "target must be distinct"),
        ({"parameters": {"max_influence_distance": [None, 1, None]}}, "distinct: None"),
        ({"parameters": 5}, "parameters must be a table"),
        ({"parameters": [("alpha", [0.1])]}, "parameters must be a table"),
        ({"parameters": {"alpha": {"low": 0.1}}}, "alpha must be a list of values"),
        ({"algorithms": [["rtd-q"]]}, r"unknown algorithm \['rtd-q'\]"),
        ({"seeds": 10**15}, r"seeds must be an integer in \[1, 1000000\]"),
        ({"n_segments": range(2, 2000)}, "n_segments has 1,998 values; at most 1,000"),
    ],
)
def test_bad_sweeps_are_refused_before_any_run(monkeypatch, change, match):
    def no_run(*args, **kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr(runner, "execute_run", no_run)
    with pytest.raises((ValueError, TypeError), match=match):
        run_sweep(Sweep.create(**{**SMALL_SWEEP, **change}), progress=False)


def test_the_compiled_engine_gives_the_same_table(small_frame):
    compiled = run_sweep(Sweep.create(**SMALL_SWEEP), engine="compiled", progress=False)
    pd.testing.assert_frame_equal(compiled, small_frame, check_exact=True)


def test_the_compiled_engine_refuses_what_it_lacks_before_any_run(monkeypatch):
    from mesa_rtd_models.mjr import Segment

    class Mine(Segment):
        pass

    def no_run(*args, **kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr(runner, "execute_run", no_run)
    sweep = Sweep.create(**{**SMALL_SWEEP, "parameters": {"segment_class": [Segment, Mine]}})
    with pytest.raises(ValueError, match=r"segment_class=.*use the Mesa model"):
        run_sweep(sweep, engine="compiled", progress=False)
    with pytest.raises(ValueError, match=r"engine must be one of 'mesa', 'compiled'"):
        run_sweep(Sweep.create(**SMALL_SWEEP), engine="gpu", progress=False)


@pytest.mark.parametrize("engine", ["mesa", "compiled"])
def test_a_stored_run_file_is_its_rows_exactly(engine, tmp_path):
    import pyarrow.ipc as ipc

    sweep = Sweep.create(**SMALL_SWEEP)
    run_sweep(sweep, engine=engine, out=tmp_path / "out", progress=False)
    for spec in sweep.iter_runs():
        _, rows = runner.execute_run(spec, engine=engine)
        stored = tmp_path / "out" / "runs" / f"run-{spec.run:06d}.arrow"
        with ipc.open_file(stored) as file:  # an Arrow IPC file, as pyarrow reads one
            back = file.read_all().to_pandas()
        pd.testing.assert_frame_equal(back, rows, check_exact=True)
