"""Intervals that contain their estimates, swept parameters with None, figures of easy sweeps."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.collections import LineCollection

from batch import analysis, figures

Z = 1.959963984540054


def wilson_by_hand(k, n):
    """The Wilson score interval straight from its formula, for comparison."""
    p = k / n
    centre = (p + Z**2 / (2 * n)) / (1 + Z**2 / n)
    half = Z * math.sqrt(p * (1 - p) / n + Z**2 / (4 * n**2)) / (1 + Z**2 / n)
    return centre - half, centre + half


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        # p = 0.1: centre (0.1 + 0.19207)/1.38415 = 0.21101, half-width 0.19314
        (1, 10, 0.0179, 0.4042),
        # mirrored: the interval is not symmetric about p, unlike at p = 0.5
        (9, 10, 0.5958, 0.9821),
        (3, 20, 0.0524, 0.3604),
    ],
)
def test_wilson_at_asymmetric_shares(k, n, low, high):
    share, got_low, got_high = analysis.wilson(k, n)
    assert share == k / n
    assert (got_low, got_high) == pytest.approx((low, high), abs=1e-4)
    assert (got_low, got_high) == pytest.approx(wilson_by_hand(k, n), abs=1e-12)
    assert high - share != pytest.approx(share - low, abs=1e-3)  # asymmetric indeed


def test_wilson_at_none_and_all():
    # the formula gives 0.9999999999999999 and 5.6e-17 here: bounds on the wrong side of p
    assert analysis.wilson(10, 10) == (1.0, pytest.approx(0.7225, abs=1e-4), 1.0)
    assert analysis.wilson(10, 10)[2] == 1.0
    assert analysis.wilson(0, 3)[1] == 0.0
    assert analysis.wilson(0, 3) == (0.0, 0.0, pytest.approx(0.5615, abs=1e-4))
    for n in range(1, 200):
        assert analysis.wilson(0, n)[:2] == (0.0, 0.0)
        assert analysis.wilson(n, n)[0::2] == (1.0, 1.0)
    assert all(math.isnan(x) for x in analysis.wilson(0, 0))


def test_wilson_refuses_more_successes_than_trials():
    with pytest.raises(ValueError, match="successes must be within"):
        analysis.wilson(4, 3)
    with pytest.raises(ValueError, match="successes must be within"):
        analysis.wilson(-1, 3)


@settings(max_examples=500, deadline=None)
@given(st.integers(1, 10**4).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_contains_its_share(pair):
    k, n = pair
    share, low, high = analysis.wilson(k, n)
    assert 0.0 <= low <= share <= high <= 1.0
    assert (low == 0.0) == (k == 0)
    assert (high == 1.0) == (k == n)


@pytest.mark.parametrize("value", [0.1, 0.7, 1 / 3, 1e-300, 123.456, 0.0])
def test_t_interval_of_a_constant_sample(value):
    for size in (2, 3, 7, 50):
        mean, low, high = analysis.mean_ci([value] * size)
        assert low <= mean <= high
        assert (low, high) == pytest.approx((value, value), abs=1e-12)


def test_t_interval_contains_a_mean_outside_the_clipping_range():
    # A straightness of 1 - 1e-16 (a straight path, rounded) against the range [1, inf): the
    # old clip put the lower bound at 1, above the mean.
    mean, low, high = analysis.mean_ci([1 - 1e-16] * 3, 1.0)
    assert low <= mean <= high
    mean, low, high = analysis.mean_ci([0.9999999999, 0.9999999998], 1.0)
    assert low <= mean <= high
    mean, low, high = analysis.mean_ci([1.0 + 1e-15] * 4, 0.0, 1.0)
    assert low <= mean <= high


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=30),
    st.floats(-1e6, 1e6),
    st.floats(-1e6, 1e6),
)
def test_t_interval_contains_its_mean(values, a, b):
    for low_limit, high_limit in ((-math.inf, math.inf), (min(a, b), max(a, b))):
        mean, low, high = analysis.mean_ci(values, low_limit, high_limit)
        assert low <= mean <= high


def test_intervals_in_the_claims_and_the_table_contain_their_estimates():
    runs = pd.DataFrame([_run("rtd-q", 5, seed, converged=True) for seed in range(10)])
    table = analysis.summary(runs)
    assert table["converged"].tolist() == ["1.00 [0.72, 1.00]"]
    assert table["success rate"].tolist() == ["1.00 [1.00, 1.00]"]
    assert "share 0.000 [0.000, 0.278]" in analysis.claim_deadlock_share(runs).evidence


def _run(algorithm, n, seed, *, converged, **extra):
    return {
        "algorithm": algorithm,
        "n_segments": n,
        "seed": seed,
        "success_rate": 1.0,
        "final_steps": 12.0,
        "convergence_episode": 1 if converged else 31,
        "converged": converged,
        "deadlocked": False,
        "deadlock_rate": 0.0,
        "straightness": 1.0,
        "root_rotation": 30.0,
        "root_rotation_per_step": 2.0,
        "first_rtd_error": 0.5,
        "final_rtd_error": 0.25,
        **extra,
    }


@pytest.mark.parametrize("none", [None, np.nan], ids=["None", "NaN (from Parquet)"])
def test_a_parameter_swept_over_none_is_not_pooled(none):
    rows = [
        _run("rtd-q", 3, seed, converged=True, max_influence_distance=value)
        for value in (none, 1)
        for seed in range(2)
    ]
    runs = pd.DataFrame(rows)
    assert analysis.swept_parameters(runs) == ["max_influence_distance"]
    table = analysis.summary(runs)
    assert table["runs"].tolist() == [2, 2]
    assert table["max_influence_distance"].iloc[0] == 1
    assert pd.isna(table["max_influence_distance"].iloc[1])
    assert {c.verdict for c in analysis.claims(runs)} == {"not tested"}
    variants = figures.with_variants(runs, runs)["variant"]
    # pandas holds [None, 1] as floats, so 1 reads 1.0; what matters is two variants, not one
    assert (
        variants.tolist()
        == ["rtd-q max_influence_distance=None"] * 2 + ["rtd-q max_influence_distance=1.0"] * 2
    )


def test_guard_steps_are_totalled_only_when_recorded():
    frame = _episodes(seeds=2, algorithms=("rtd-q",))
    assert "guard steps (total)" not in analysis.summary(analysis.per_run(frame)).columns
    frame["GuardSteps"] = 3
    runs = analysis.per_run(frame)
    assert runs["guard_steps"].tolist() == [3 * 30] * 4  # 2 seeds × 2 arm sizes
    assert analysis.swept_parameters(runs) == []
    assert analysis.summary(runs)["guard steps (total)"].tolist() == [180, 180]


def _episodes(seeds=10, algorithms=("rtd-q", "rtd-sarsa-lambda", "jal"), episodes=30):
    """A sweep's rows in which every run succeeds in every episode, in a straight line."""
    rows = []
    run = 0
    for algorithm in algorithms:
        for n in (3, 4):
            for seed in range(seeds):
                for episode in range(1, episodes + 1):
                    rows.append(
                        {
                            "run": run,
                            "algorithm": algorithm,
                            "n_segments": n,
                            "seed": seed,
                            "Episode": episode,
                            "Steps": 5,
                            "Success": True,
                            "Deadlock": False,
                            "MeanRTDError": 0.5 / episode,
                            "FinalDistance": 0.0,
                            # straight to the target, up to rounding on either side of 1
                            "PathLength": 0.3 * 3 if seed % 2 else 0.9,
                            "StraightDistance": 0.9,
                            "RootRotation": 10.0,
                        }
                    )
                run += 1
    return pd.DataFrame(rows)


def test_figures_of_a_sweep_in_which_every_run_converged():
    frame = _episodes()
    runs = analysis.per_run(frame)
    assert runs["converged"].all() and not runs["deadlocked"].any()
    assert (runs["straightness"] < 1).any()  # a rounding error below the measure's range
    variants = figures.with_variants(runs, runs)
    # each raised "'yerr' must not contain negative values"
    drawn = [
        figures.success_and_convergence(variants),
        figures.deadlock_rate(variants),
        figures.behaviour(variants),
        figures.rtd_error_per_episode(frame),
    ]
    bars = [
        segment
        for figure in drawn
        for ax in figure.axes
        for collection in ax.collections
        if isinstance(collection, LineCollection)
        for segment in collection.get_segments()
    ]
    # 2 arm sizes × (3 algorithms × 5 panels + the 2 RTD variants × 2 behaviour panels)
    assert len(bars) == 2 * (3 * 5 + 2 * 2)
    for (_, low), (_, high) in bars:  # each error bar goes from its low end up to its high end
        assert low <= high
    assert set(figures.make_figures(frame, runs)) == {
        "fig8_rtd_error",
        "success_convergence",
        "deadlock",
        "behaviour",
    }
