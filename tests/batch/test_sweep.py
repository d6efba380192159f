"""Sweep definitions: every value checked before any run, within a budget for a million runs."""

import pytest

from mesa_rtd_batch import runner
from mesa_rtd_batch import sweep as sweep_module
from mesa_rtd_batch.runner import check_engine
from mesa_rtd_batch.sweep import CHECK_BUDGET, Sweep
from tests.helpers import SMALL_SWEEP


def test_true_and_one_are_different_values_but_one_and_one_point_zero_the_same():
    with pytest.raises(ValueError, match="distinct"):
        Sweep.create(**{**SMALL_SWEEP, "parameters": {"alpha": [1, 1.0]}})
    sweep = Sweep.create(**{**SMALL_SWEEP, "parameters": {"max_influence_distance": [1, None]}})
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
    def no_run(*args, **kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr(runner, "execute_run", no_run)
    sweep = Sweep.create(**million())
    assert sweep.n_runs == 1_000_000
    runner.check_engine(sweep, "compiled")
    # The work is bounded by the budget, not the grid (a model per combination took over a
    # minute): counted, not timed, so that a busy machine cannot fail it.
    assert len(sweep.checked_combinations()) <= CHECK_BUDGET
    first = next(sweep.iter_runs())
    assert (first.run, first.seed, first.parameters["alpha"]) == (0, 0, 0.01)
    # every value is still checked by the model: the last value of the last parameter too
    bad = million(epsilon=[round(0.05 * i, 2) for i in range(1, 10)] + [1.5])
    with pytest.raises(ValueError, match=r"epsilon must be in \[0, 1\], got 1.5"):
        Sweep.create(**bad)


def test_a_grid_over_a_million_runs_is_refused_naming_its_sizes(monkeypatch):
    def no_check(*args, **kwargs):
        raise AssertionError("a combination was built before the size was refused")

    monkeypatch.setattr(sweep_module, "_checked", no_check)
    with pytest.raises(ValueError) as info:
        Sweep.create(**{**million(), "seeds": 10})
    assert str(info.value) == (
        "the grid has 2,000,000 runs (4 algorithms × 5 segment counts × 10 seeds × 100 values "
        "of alpha × 10 values of gamma × 10 values of epsilon), more than 1,000,000: split it "
        "into several sweeps"
    )


def test_a_value_invalid_only_with_another_n_segments_is_refused_in_a_large_grid():
    # target (1, 8) is within the 9-segment arm's reach, not the 3-segment arm's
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
        **SMALL_SWEEP,
        "n_segments": [4],
        "parameters": {"grid_size": [20, 10], "target": [(3, 9), (3, 10)]},
    }
    with pytest.raises(ValueError, match=r"target \(3, 10\) is outside the grid.*grid_size=10"):
        Sweep.create(**grid)


def test_parameters_refused_together_are_checked_together_in_a_large_grid():
    from mesa_rtd_models.mjr import DifferenceRewardSegment, Segment

    grid = {
        "algorithms": ["rtd-q"],
        "n_segments": [3],
        "seeds": 1,
        "episodes": 1,
        "parameters": {
            "segment_class": [Segment, DifferenceRewardSegment],
            "bootstrap": ["post-step", "next-decision"],
            "epsilon": [i / 1000 for i in range(1, 301)],
        },
    }
    assert CHECK_BUDGET < 2 * 2 * 300  # not every combination is built
    sweep = Sweep.create(**grid)  # the Mesa model runs every combination
    checked = sweep.checked_combinations()
    assert any(
        c["segment_class"] is DifferenceRewardSegment and c["bootstrap"] == "next-decision"
        for c in checked
    )
    with pytest.raises(ValueError, match=r"^segment_class=.*bootstrap='next-decision'"):
        check_engine(sweep, "compiled")  # the engine does not, and says so before any run
