"""Per-run measures, summary tables with intervals, and the verdicts on the paper's claims.

Intervals contain their estimates, swept parameters with None stay apart, and each claim's
verdict follows the numbers by hand. The figures are tested in ``test_figures.py``.
"""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mesa_rtd_batch import analysis, figures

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


def run_row(algorithm, n, *, converged, seed=0, convergence_episode=None, **extra):
    """One row of ``analysis.per_run``'s table; ``extra`` sets or adds columns."""
    if convergence_episode is None:
        convergence_episode = 1 if converged else 31
    return {
        "algorithm": algorithm,
        "n_segments": n,
        "seed": seed,
        "success_rate": 1.0,
        "final_steps": 12.0,
        "convergence_episode": convergence_episode,
        "converged": converged,
        "deadlocked": False,
        "deadlock_rate": 0.0,
        "straightness": 1.0,
        "root_rotation": 30.0,
        "root_rotation_per_step": 2.0,
        "first_rtd_error": 0.5,
        "final_rtd_error": 0.25,
        "first_rtd_error_total": 20.0,
        "final_rtd_error_total": 5.0,
        **extra,
    }


def test_intervals_in_the_claims_and_the_table_contain_their_estimates():
    runs = pd.DataFrame([run_row("rtd-q", 5, seed=seed, converged=True) for seed in range(10)])
    table = analysis.summary(runs)
    assert table["converged"].tolist() == ["1.00 [0.72, 1.00]"]
    assert table["success rate"].tolist() == ["1.00 [1.00, 1.00]"]
    assert "share 0.000 [0.000, 0.278]" in analysis.claim_deadlock_share(runs).evidence


@pytest.mark.parametrize("none", [None, np.nan], ids=["None", "NaN (from Parquet)"])
def test_a_parameter_swept_over_none_is_not_pooled(none):
    rows = [
        run_row("rtd-q", 3, seed=seed, converged=True, max_influence_distance=value)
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
    # Two learners, not one: the default (None) unnamed, 1 named (pandas' 1.0 read as 1)
    assert variants.tolist() == ["rtd-q"] * 2 + ["rtd-q max_influence_distance=1"] * 2


def test_guard_steps_are_totalled_only_when_recorded(easy_episodes):
    frame = easy_episodes(seeds=2, algorithms=("rtd-q",))
    assert "guard steps (total)" not in analysis.summary(analysis.per_run(frame)).columns
    frame["GuardSteps"] = 3
    runs = analysis.per_run(frame)
    assert runs["guard_steps"].tolist() == [3 * 30] * 4  # 2 seeds × 2 arm sizes
    assert analysis.swept_parameters(runs) == []
    assert analysis.summary(runs)["guard steps (total)"].tolist() == [180, 180]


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


def test_claim_a_verdicts_follow_the_numbers():
    fast = [run_row("rtd-q", 5, converged=True, convergence_episode=10 + i) for i in range(6)]
    slow = [run_row("jal", 5, converged=False, convergence_episode=201) for _ in range(6)]
    claim = analysis.claim_faster_than_jal(pd.DataFrame(fast + slow))
    assert claim.verdict == "reproduced"
    assert (
        "- rtd-q: total 20.00 [20.00, 20.00] → 5.00 [5.00, 5.00] (falls); "
        "per step 0.500 [0.500, 0.500] → 0.250 [0.250, 0.250] (falls)"
    ) in claim.evidence
    # Neither converging says nothing about speed: uninformative, not "no difference".
    never = [run_row("rtd-q", 5, converged=False, convergence_episode=201) for _ in range(6)]
    claim = analysis.claim_faster_than_jal(pd.DataFrame(never + slow))
    assert claim.verdict == "not tested"
    assert "neither converges (uninformative)" in claim.evidence
    jal = [run_row("jal", 5, converged=True, convergence_episode=10 + i) for i in range(6)]
    claim = analysis.claim_faster_than_jal(pd.DataFrame(fast + jal))
    assert claim.verdict == "not reproduced"
    assert "Kaplan–Meier median episodes to convergence 12 [10, 15]" in claim.evidence
    assert analysis.claim_faster_than_jal(pd.DataFrame(fast)).verdict == "not tested"


def test_claim_a_without_either_median_has_no_ratio_and_does_not_hold():
    # 4 of 12 RTD runs converge, no JAL run does: the log-rank test separates them (one-sided
    # p < 0.05), but neither Kaplan–Meier median is reached, so "much faster" cannot be read.
    some = [run_row("rtd-q", 5, converged=True, convergence_episode=20 + i) for i in range(4)]
    some += [run_row("rtd-q", 5, converged=False, convergence_episode=201) for _ in range(8)]
    slow = [run_row("jal", 5, converged=False, convergence_episode=201) for _ in range(12)]
    claim = analysis.claim_faster_than_jal(pd.DataFrame(some + slow))
    assert "ratio undefined (neither median reached)" in claim.evidence
    assert "nan" not in claim.evidence.split("The paper judges")[0]
    p = float(claim.evidence.split("log-rank p=")[1].split()[0].rstrip(";"))
    assert p < 0.05 and "✔" not in claim.evidence
    assert claim.verdict == "not reproduced"


def test_claim_c_needs_both_small_and_large_arms():
    small = [run_row("rtd-q", 5, converged=True, convergence_episode=10) for _ in range(20)]
    large = [
        run_row("rtd-q", 11, converged=i < 5, convergence_episode=201, deadlocked=False)
        for i in range(20)
    ]
    assert analysis.claim_convergence_drops(pd.DataFrame(small + large)).verdict == "reproduced"
    assert analysis.claim_convergence_drops(pd.DataFrame(small)).verdict == "not tested"
    even = [run_row("rtd-q", 11, converged=True, convergence_episode=10) for _ in range(20)]
    assert analysis.claim_convergence_drops(pd.DataFrame(small + even)).verdict == "not reproduced"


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
    rows = [
        run_row(
            "rtd-q", 5, converged=i >= deadlocked, convergence_episode=10, deadlocked=i < deadlocked
        )
        for i in range(runs)
    ]
    assert analysis.claim_deadlock_share(pd.DataFrame(rows)).verdict == verdict


def test_claim_d_compares_root_rotation_per_step():
    def runs(algorithm, straightness, per_step, per_episode):
        return [
            run_row(algorithm, 5, converged=True, convergence_episode=10,
                    straightness=straightness + i / 100,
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
        run_row(
            "rtd-q",
            5,
            converged=True,
            convergence_episode=10,
            alpha=a,
            seed=s,
            success_rate=1.0,
            final_steps=20.0,
        )
        for a in (0.05, 0.1)
        for s in range(3)
    ]
    runs = pd.DataFrame(rows)
    table = analysis.summary(runs)
    assert table[["alpha", "runs"]].values.tolist() == [[0.05, 3], [0.1, 3]]
    assert {claim.verdict for claim in analysis.claims(runs)} == {"not tested"}


@pytest.mark.parametrize(("algorithm", "k"), [("rtd-q", 1), ("local-joint", 3)])
def test_the_total_rtd_error_per_episode_by_hand(algorithm, k):
    # Two episodes: 0.5 per step over 4 steps (total 2) and 0.25 over 2 (total 0.5); a
    # local-joint arm of 4 segments hears 1/3 of the reward, so its errors count 3 times.
    frame = pd.DataFrame(
        {
            "run": [0, 0],
            "algorithm": [algorithm] * 2,
            "n_segments": [4, 4],
            "seed": [0, 0],
            "Episode": [1, 2],
            "Steps": [4, 2],
            "Success": [False, True],
            "Deadlock": [False, False],
            "MeanRTDError": [0.5, 0.25],
            "PathLength": [1.0, 1.0],
            "StraightDistance": [1.0, 1.0],
            "RootRotation": [0.0, 0.0],
        }
    )
    row = analysis.per_run(frame).iloc[0]
    assert row["first_rtd_error_total"] == (2.0 + 0.5) / 2 * k
    assert row["final_rtd_error_total"] == (2.0 + 0.5) / 2 * k
    assert row["first_rtd_error"] == (0.5 + 0.25) / 2


@pytest.mark.parametrize(
    "values",
    [
        [0.1, 0.2, 0.7],
        [0.1, math.nan, 0.2, math.nan, 1e-17, 3.3],
        [math.nan, math.nan],
        [True, False, True],
        [3, 5, 8],
        list(np.random.default_rng(1).random(1000) * 1e6) + [math.nan] * 7,
    ],
)
def test_a_run_mean_is_the_pandas_mean_bit_for_bit(values):
    array = np.array(values)
    expected = pd.Series(array).mean()
    got = analysis._mean(array)
    assert (math.isnan(got) and math.isnan(expected)) or got == expected


def test_per_run_does_not_depend_on_the_rows_order():
    rng = np.random.default_rng(4)
    rows = []
    for run in range(3):
        for episode in range(1, 61):
            success = bool(rng.random() < 0.5 + 0.1 * run)
            rows.append(
                {
                    "run": run, "algorithm": "rtd-q", "n_segments": 3, "seed": run,
                    "Episode": episode, "Steps": int(rng.integers(5, 200)),
                    "Success": success, "Deadlock": not success and rng.random() < 0.3,
                    "MeanRTDError": math.nan if episode % 7 == 0 else float(rng.random()),
                    "PathLength": float(rng.random() * 3), "RootRotation": float(rng.random()),
                    "StraightDistance": float(rng.integers(0, 3)),
                }
            )  # fmt: skip
    frame = pd.DataFrame(rows)
    ordered = analysis.per_run(frame)
    shuffled = analysis.per_run(frame.sample(frac=1.0, random_state=5))
    pd.testing.assert_frame_equal(ordered, shuffled, check_exact=True)
    # By hand for run 1: the final window's success and the first ten episodes' error.
    one = frame[frame["run"] == 1]
    assert ordered.loc[1, "success_rate"] == one["Success"].tail(50).mean()
    assert ordered.loc[1, "first_rtd_error"] == one["MeanRTDError"].head(10).mean()
    won = one.tail(50)[one.tail(50)["Success"]]
    straight = won["PathLength"] / won["StraightDistance"].where(won["StraightDistance"] > 0)
    assert ordered.loc[1, "straightness"] == straight.mean()
