"""Sweeps into pandas: columns, row counts, Parquet, determinism, validation before any run."""

import numpy as np
import pandas as pd
import pytest

from batch import analysis, runner
from batch.runner import run_sweep
from batch.store import load
from batch.sweep import Sweep

SMALL = {
    "algorithms": ["rtd-q", "jal"],
    "n_segments": [3, 4],
    "seeds": 2,
    "episodes": 4,
    "parameters": {"max_episode_steps": [150]},
}


@pytest.fixture(scope="module")
def small_frame():
    return run_sweep(Sweep.create(**SMALL), processes=1, progress=False)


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
    stored = run_sweep(Sweep.create(**SMALL), out=tmp_path, progress=False)
    pd.testing.assert_frame_equal(stored, small_frame, check_exact=True)
    frame, meta = load(tmp_path)
    pd.testing.assert_frame_equal(frame, small_frame, check_exact=True)
    assert meta["rows"] == len(small_frame)
    assert meta["sweep"]["algorithms"] == ["rtd-q", "jal"]
    csv = pd.read_csv(tmp_path / "results.csv")
    assert len(csv) == len(small_frame)
    assert len(list((tmp_path / "runs").glob("run-*.parquet"))) == 8
    assert not list(tmp_path.rglob(".*.tmp"))  # atomic writes leave no temporaries


def test_same_seeds_same_table_whatever_the_processes(small_frame):
    parallel = run_sweep(Sweep.create(**SMALL), processes=2, progress=False)
    pd.testing.assert_frame_equal(parallel, small_frame, check_exact=True)
    other_seeds = run_sweep(Sweep.create(**{**SMALL, "seeds": [5, 6]}), progress=False)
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
        run_sweep(Sweep.create(**{**SMALL, **change}), progress=False)


def test_convergence_episode_by_hand():
    success = np.array([0, 0, 1, 1, 1, 1, 1], dtype=bool)
    steps = np.array([1000, 1000, 90, 80, 70, 60, 50])
    # windows of 3: [0,0,1] no; [0,1,1] no; [1,1,1] with mean steps 80 <= 100 → from episode 3
    assert analysis.convergence_episode(success, steps, 1000, window=3) == 3
    # a 10% step limit of 70 steps: windows start at 3 (mean 80), 4 (70) → episode 4
    assert analysis.convergence_episode(success, steps, 700, window=3) == 4
    assert analysis.convergence_episode(success, steps, 100, window=3) is None
    assert analysis.convergence_episode(success[:2], steps[:2], 1000, window=3) is None


def test_intervals_by_hand():
    # Wilson 95% for 5 of 10: centre (0.5 + z²/20)/(1 + z²/10) = 0.5, half-width ≈ 0.2765
    share, low, high = analysis.wilson(5, 10)
    assert share == 0.5
    assert low == pytest.approx(0.2366, abs=1e-4)
    assert high == pytest.approx(0.7634, abs=1e-4)
    # t interval of [1, 2, 3]: mean 2, sd 1, t(0.975, 2) = 4.3027 → ± 2.4841
    mean, low, high = analysis.mean_ci([1.0, 2.0, 3.0])
    assert (mean, low, high) == pytest.approx((2.0, -0.4841, 4.4841), abs=1e-4)
    assert analysis.mean_ci([1.0, 2.0, 3.0], 0.0, 4.0)[1:] == pytest.approx((0.0, 4.0))


def _runs(algorithm, n, convergence, converged, **extra):
    return {
        "algorithm": algorithm,
        "n_segments": n,
        "convergence_episode": convergence,
        "converged": converged,
        "deadlocked": False,
        "deadlock_rate": 0.0,
        "straightness": 1.5,
        "root_rotation": 100.0,
        "root_rotation_per_step": 2.0,
        "first_rtd_error": 0.5,
        "final_rtd_error": 0.25,
        **extra,
    }


def test_claim_a_verdicts_follow_the_numbers():
    fast = [_runs("rtd-q", 5, 10 + i, True) for i in range(6)]
    slow = [_runs("jal", 5, 201, False) for _ in range(6)]
    claim = analysis.claim_faster_than_jal(pd.DataFrame(fast + slow))
    assert claim.verdict == "reproduced"
    assert "- rtd-q: 0.500 [0.500, 0.500] → 0.250 [0.250, 0.250] (falls)" in claim.evidence
    same = [_runs("rtd-q", 5, 201, False) for _ in range(6)]
    assert analysis.claim_faster_than_jal(pd.DataFrame(same + slow)).verdict == "not reproduced"
    assert analysis.claim_faster_than_jal(pd.DataFrame(fast)).verdict == "not tested"


def test_claim_c_needs_both_small_and_large_arms():
    small = [_runs("rtd-q", 5, 10, True) for _ in range(20)]
    large = [_runs("rtd-q", 11, 201, i < 5, deadlocked=False) for i in range(20)]
    assert analysis.claim_convergence_drops(pd.DataFrame(small + large)).verdict == "reproduced"
    assert analysis.claim_convergence_drops(pd.DataFrame(small)).verdict == "not tested"
    even = [_runs("rtd-q", 11, 10, True) for _ in range(20)]
    assert analysis.claim_convergence_drops(pd.DataFrame(small + even)).verdict == "not reproduced"


def test_the_compiled_engine_gives_the_same_table(small_frame):
    compiled = run_sweep(Sweep.create(**SMALL), engine="compiled", progress=False)
    pd.testing.assert_frame_equal(compiled, small_frame, check_exact=True)


def test_the_compiled_engine_refuses_what_it_lacks_before_any_run(monkeypatch):
    from models.mjr import Segment

    class Mine(Segment):
        pass

    def no_run(*args, **kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr(runner, "execute_run", no_run)
    sweep = Sweep.create(**{**SMALL, "parameters": {"segment_class": [Segment, Mine]}})
    with pytest.raises(ValueError, match=r"segment_class=.*use the Mesa model"):
        run_sweep(sweep, engine="compiled", progress=False)
    with pytest.raises(ValueError, match=r"engine must be one of 'mesa', 'compiled'"):
        run_sweep(Sweep.create(**SMALL), engine="gpu", progress=False)


@pytest.mark.parametrize(
    ("deadlocked", "runs", "verdict"),
    [
        (5, 100, "reproduced"),  # 5% [2.2%, 11.2%]
        (0, 800, "not reproduced"),  # none, and 5% is excluded
        (50, 100, "not reproduced"),  # far more than 5%
        (1, 400, "partly"),  # deadlocks happen, clearly rarer than 5%
        (0, 10, "inconclusive"),  # none, but too few runs to exclude 5%
    ],
)
def test_claim_b_verdicts(deadlocked, runs, verdict):
    rows = [_runs("rtd-q", 5, 10, i >= deadlocked, deadlocked=i < deadlocked) for i in range(runs)]
    assert analysis.claim_deadlock_share(pd.DataFrame(rows)).verdict == verdict


def test_claim_d_compares_root_rotation_per_step():
    def runs(algorithm, straightness, per_step, per_episode):
        return [
            _runs(algorithm, 5, 10, True, straightness=straightness + i / 100,
                  root_rotation_per_step=per_step + i / 100, root_rotation=per_episode)
            for i in range(8)
        ]  # fmt: skip

    q = runs("rtd-q", 1.2, 1.0, 900.0)
    lam = runs("rtd-sarsa-lambda", 3.0, 2.0, 100.0)
    # the λ variant turns its root less per episode (it is faster) but more per step
    assert analysis.claim_lambda_behaviour(pd.DataFrame(q + lam)).verdict == "reproduced"
    swapped = [{**row, "algorithm": "rtd-q"} for row in lam] + [
        {**row, "algorithm": "rtd-sarsa-lambda"} for row in q
    ]
    assert analysis.claim_lambda_behaviour(pd.DataFrame(swapped)).verdict == "not reproduced"


def test_swept_parameters_are_grouped_apart_and_keep_claims_out():
    rows = [
        _runs("rtd-q", 5, 10, True, alpha=a, seed=s, success_rate=1.0, final_steps=20.0)
        for a in (0.05, 0.1)
        for s in range(3)
    ]
    runs = pd.DataFrame(rows)
    table = analysis.summary(runs)
    assert table[["alpha", "runs"]].values.tolist() == [[0.05, 3], [0.1, 3]]
    assert {claim.verdict for claim in analysis.claims(runs)} == {"not tested"}


def test_true_and_one_are_different_values_but_one_and_one_point_zero_the_same():
    with pytest.raises(ValueError, match="distinct"):
        Sweep.create(**{**SMALL, "parameters": {"alpha": [1, 1.0]}})
    sweep = Sweep.create(**{**SMALL, "parameters": {"max_influence_distance": [1, None]}})
    assert sweep.parameters["max_influence_distance"] == (1, None)


def million(**parameters):
    return {
        "algorithms": ["rtd-q", "jal", "rtd-sarsa-lambda", "independent-q"],
        "n_segments": [3, 4, 5, 6, 7],
        "seeds": 5,
        "episodes": 10,
        "parameters": {
            "alpha": [round(0.01 * i, 2) for i in range(1, 101)],
            "gamma": [round(0.1 * i, 1) for i in range(1, 11)],
            "epsilon": [round(0.05 * i, 2) for i in range(1, 11)],
            **parameters,
        },
    }


def test_a_million_runs_are_checked_in_a_moment(monkeypatch):
    import time

    def no_run(*args, **kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr(runner, "execute_run", no_run)
    start = time.perf_counter()
    sweep = Sweep.create(**million())
    assert sweep.n_runs == 1_000_000
    runner.check_engine(sweep, "compiled")
    assert time.perf_counter() - start < 2.5  # over a minute before (a model per combination)
    first = next(sweep.iter_runs())
    assert (first.run, first.seed, first.parameters["alpha"]) == (0, 0, 0.01)
    # every value is still checked by the model: the last value of the last parameter too
    bad = million(epsilon=[round(0.05 * i, 2) for i in range(1, 10)] + [1.5])
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"epsilon must be in \[0, 1\], got 1.5"):
        Sweep.create(**bad)
    assert time.perf_counter() - start < 2.5


def test_a_grid_over_a_million_runs_is_refused_naming_its_sizes():
    import time

    start = time.perf_counter()
    with pytest.raises(ValueError) as info:
        Sweep.create(**{**million(), "seeds": 10})
    assert time.perf_counter() - start < 1
    assert str(info.value) == (
        "the grid has 2,000,000 runs (4 algorithms × 5 segment counts × 10 seeds × 100 values "
        "of alpha × 10 values of gamma × 10 values of epsilon), more than 1,000,000: split it "
        "into several sweeps"
    )


def test_a_value_invalid_only_with_another_n_segments_is_refused_in_a_large_grid():
    # target (1, 8) is within the 9-segment arm's reach, not the 3-segment arm's
    from batch.sweep import CHECK_BUDGET

    grid = {
        "algorithms": ["rtd-q"],
        "n_segments": [9, 3],
        "seeds": 1,
        "episodes": 1,
        "parameters": {"target": [None, (1, 8)], "alpha": [i / 1000 for i in range(1, 301)]},
    }
    assert CHECK_BUDGET < 2 * 2 * 300  # not every combination is built
    with pytest.raises(ValueError, match=r"beyond the arm's reach.*n_segments=3, target=\(1, 8\)"):
        Sweep.create(**grid)


def test_a_small_grid_checks_every_combination():
    # each value is fine beside the other's first value; only (3, 10) on a 10-cell grid is not
    grid = {
        **SMALL,
        "n_segments": [4],
        "parameters": {"grid_size": [20, 10], "target": [(3, 9), (3, 10)]},
    }
    with pytest.raises(ValueError, match=r"target \(3, 10\) is outside the grid.*grid_size=10"):
        Sweep.create(**grid)
