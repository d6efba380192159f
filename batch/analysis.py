"""Per-run measures, summary tables with confidence intervals, and tests of the paper's claims.

Holds :func:`per_run`, :func:`summary` and :func:`claims`. The definitions, used the same way
in the tables, the figures and REPRODUCTION.md:

* **final window**: the last ``min(50, episodes)`` episodes of a run.
* **success rate**: share of the final window's episodes that reached the target.
* **converged at episode e**: the first e such that the ``window`` (20) episodes from e on all
  together succeed in ≥ 95% and take on average at most the task's step bound
  (:func:`mesa_rtd_batch.criterion.step_bound`: what a learner acting greedily on a shortest
  path, exploring as ε-greedy does, meets in 19 windows of 20, derived from the fewest steps
  from the start pose); a run with no such e did not converge, and its episodes-to-convergence
  is censored at ``episodes + 1``.
* **area under the success curve**: the share of all a run's episodes that succeeded (the
  success curve's area over the episodes, scaled to [0, 1]): faster learning, larger area.
* **deadlocked run** (the paper's "can't synchronize at all"): a run that did not converge and
  whose final window is at least half deadlocked episodes (timed out with the tip stuck).
* **straightness**: tip path length / straight-line distance from start to end of a successful
  episode (1 is a straight line), and **root rotation**: the root's total turning, both over the
  final window's successful episodes.

Means come with 95% t-intervals over runs (seeds); shares of runs with Wilson intervals. Every
interval contains its estimate (rounding and clipping to a measure's range cannot push a bound
past it), so error bars drawn from them are never negative. Runs are grouped by swept
parameters with None as a value of its own.
"""

from __future__ import annotations

import inspect
import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from mesa_rtd.wirings import find_algorithm
from mesa_rtd_batch import criterion
from mesa_rtd_models.mjr import MultiJointRobot

GROUP = ["algorithm", "n_segments"]
#: The per-run measures :func:`per_run` adds.
_MEASURES = (
    "episodes",
    "success_rate",
    "final_steps",
    "total_steps",
    "converged",
    "convergence_episode",
    "success_area",
    "deadlock_rate",
    "deadlocked",
    "first_rtd_error",
    "final_rtd_error",
    "first_rtd_error_total",
    "final_rtd_error_total",
    "straightness",
    "root_rotation",
    "root_rotation_per_step",
    "guard_steps",
)
CONVERGENCE_SUCCESS = 0.95
CONVERGENCE_STEPS = 0.10


def final_window(episodes: int) -> int:
    """Episodes in the final window of a run of ``episodes`` episodes."""
    return min(50, episodes)


def convergence_episode(
    success: np.ndarray,
    steps: np.ndarray,
    max_episode_steps: int,
    window: int = 20,
    step_bound: float | None = None,
) -> int | None:
    """First episode (1-based) from which ``window`` episodes meet the convergence criterion.

    ``step_bound`` is the most mean steps the window may take (``None``: 10% of
    ``max_episode_steps``, the criterion before issue 24, which the straight 3-segment arm
    cannot meet at 200-step episodes).
    """
    n = len(success)
    if n < window:
        return None
    kernel = np.ones(window)
    success_share = np.convolve(success.astype(float), kernel, "valid") / window
    mean_steps = np.convolve(steps.astype(float), kernel, "valid") / window
    bound = CONVERGENCE_STEPS * max_episode_steps if step_bound is None else step_bound
    ok = (success_share >= CONVERGENCE_SUCCESS) & (mean_steps <= bound)
    hits = np.flatnonzero(ok)
    return int(hits[0]) + 1 if hits.size else None


_MODEL_DEFAULTS = {
    name: parameter.default
    for name, parameter in inspect.signature(MultiJointRobot).parameters.items()
}


def _parameter(first: Mapping[str, Any], name: str) -> Any:
    """A run's value of model parameter ``name`` (its default where the sweep did not set it).

    Args:
        first: The run's first row, column → value.
        name: The parameter.
    """
    if name not in first:
        return _MODEL_DEFAULTS[name]
    value = first[name]
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    return value.item() if isinstance(value, np.generic) else value


def _step_bound(first: Mapping[str, Any], max_episode_steps: int) -> float:
    """The run's task's :func:`~mesa_rtd_batch.criterion.step_bound` (``first``: its first row)."""
    cell_size = _parameter(first, "cell_size")
    grid_size = _parameter(first, "grid_size")
    budget = _parameter(first, "torque_budget")
    target = _parameter(first, "target")
    if isinstance(target, str) and target.startswith("["):
        target = json.loads(target)  # a pair's column holds its JSON text (the runner's)
    cell = None if target is None or target == "random" else tuple(int(v) for v in target)
    return criterion.step_bound(
        int(first["n_segments"]),
        None if cell_size is None else float(cell_size),
        None if cell_size is not None else int(grid_size or 20),
        float(_parameter(first, "epsilon")),
        int(max_episode_steps),
        str(_parameter(first, "initial_pose")),
        None if budget is None else int(budget),
        # Targets drawn per episode, or cycled through a list: the fewest steps vary by episode.
        target == "random" or _parameter(first, "target_cells") is not None,
        cell,
        float(_parameter(first, "segment_length")),
    )


def reward_split(algorithm: str, n_segments: int, max_influence_distance: int | None = None) -> int:
    """How many learners share the environment's reward equally (1 where none is split).

    Read from the algorithm's wiring (:attr:`mesa_rtd.wirings.Wiring.split_reward`),
    not its name, the way :class:`mesa_rtd.InfluenceActivation` splits it: among the
    environment-facing learners, those no learner downstream feeds back to: all ``n_segments − 1``
    segment learners when no feedback travels (``local-joint``: k = n_segments − 1), the one next to
    the terminal when it does, and the one joint learner of a joint wiring. A name that is not a
    built-in algorithm (a notebook's own rule) is taken to get the whole reward.

    Args:
        algorithm: The ``algorithm`` column of a sweep's row.
        n_segments: The arm's segments (its learners are ``n_segments − 1``).
        max_influence_distance: The run's ``max_influence_distance`` (``None``: no limit).

    Returns:
        k ≥ 1: each environment-facing learner hears 1/k of the step's reward.
    """
    spec = find_algorithm(algorithm)
    if spec is None or not spec.wiring.split_reward:
        return 1
    if spec.wiring.joint or spec.influence_distance(max_influence_distance) != 0:
        return 1
    return n_segments - 1


#: The episode reporters :func:`per_run` reads.
_REPORTERS = (
    "Success", "Steps", "Deadlock", "MeanRTDError", "PathLength", "StraightDistance",
    "RootRotation", "GuardSteps",
)  # fmt: skip


def _mean(values: np.ndarray) -> float:
    """``pd.Series(values).mean()``, bit for bit, without building a Series.

    pandas skips NaN by summing the same array with zeros in their place and dividing by how
    many values are not NaN (NaN if none): summing only the others could round otherwise, and a
    run's figures must not depend on which of the two computed them.
    """
    if values.size == 0:
        return math.nan
    if values.dtype.kind == "f":
        missing = np.isnan(values)
        if missing.any():
            count = values.size - int(np.count_nonzero(missing))
            return float(np.where(missing, 0.0, values).sum() / count) if count else math.nan
        return float(values.sum() / values.size)
    return float(values.sum(dtype=np.float64) / values.size)


def per_run(frame: pd.DataFrame, *, max_episode_steps: int = 1000) -> pd.DataFrame:
    """One row per run with the measures defined in this module's docstring.

    Args:
        frame: A sweep's rows (one per run × episode).
        max_episode_steps: Episode length, unless the frame has a ``max_episode_steps`` column.
    """
    rows: list[dict[str, Any]] = []
    parameter_columns = [c for c in frame.columns if c[:1].islower()]
    # One sort and plain arrays, sliced per run: a groupby and pandas operations per run took
    # 88 s of the task variants' report (31,200 runs); the figures are the same, bit for bit.
    frame = frame[frame["run"].notna()]  # as groupby drops a missing run number
    order = np.lexsort((frame["Episode"].to_numpy(), frame["run"].to_numpy()))
    numbers = frame["run"].to_numpy()[order]
    if not numbers.size:
        return pd.DataFrame(rows)
    starts = np.flatnonzero(np.r_[True, numbers[1:] != numbers[:-1]])
    ends = np.r_[starts[1:], numbers.size]
    # Every column's value in each run's first row; whole columns only for the episode
    # reporters measured (a column of text as Python objects costs a second per column).
    firsts = {name: frame[name].iloc[order[starts]].to_numpy() for name in frame.columns}
    measured = [name for name in _REPORTERS if name in frame]
    column = {name: frame[name].to_numpy()[order] for name in measured}
    success_all = column["Success"]
    steps_all = column["Steps"]
    for index, (begin, end) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
        first = {name: values[index] for name, values in firsts.items()}
        episodes = end - begin
        window = final_window(episodes)
        tail = slice(end - window, end)
        head = slice(begin, begin + min(10, episodes))
        success = success_all[begin:end]
        limit = (
            int(first["max_episode_steps"]) if "max_episode_steps" in first else max_episode_steps
        )
        converged_at = convergence_episode(
            success, steps_all[begin:end], limit, step_bound=_step_bound(first, limit)
        )
        won = np.flatnonzero(np.asarray(success_all[tail], dtype=bool)) + (end - window)
        split = reward_split(
            str(first["algorithm"]),
            int(first["n_segments"]),
            first.get("max_influence_distance"),
        )
        error = column["MeanRTDError"]
        total = error[begin:end] * steps_all[begin:end] * split
        row = {c: first[c] for c in parameter_columns}
        final_deadlocks = _mean(column["Deadlock"][tail])
        if len(won):
            distance = column["StraightDistance"][won]
            positive = np.where(distance > 0, distance, np.nan)
            straightness = _mean(column["PathLength"][won] / positive)
            rotation = column["RootRotation"][won]
            root_rotation = _mean(rotation)
            per_step = _mean(rotation / steps_all[won])
        else:
            straightness = root_rotation = per_step = math.nan
        row.update(
            episodes=episodes,
            success_rate=_mean(success_all[tail]),
            final_steps=_mean(steps_all[tail]),
            total_steps=int(steps_all[begin:end].sum()),
            converged=converged_at is not None,
            convergence_episode=converged_at if converged_at is not None else episodes + 1,
            success_area=_mean(success),
            deadlock_rate=_mean(column["Deadlock"][begin:end]),
            deadlocked=converged_at is None and final_deadlocks >= 0.5,
            first_rtd_error=_mean(error[head]),
            final_rtd_error=_mean(error[tail]),
            # The paper's Fig. 8 quantity: an episode's total |RTD error| per agent, in the
            # units of a learner hearing the whole reward (local-joint's is split k ways).
            first_rtd_error_total=_mean(total[: min(10, episodes)]),
            final_rtd_error_total=_mean(total[episodes - window :]),
            straightness=straightness,
            root_rotation=root_rotation,
            # Per step: longer episodes turn the root more, whatever the behaviour.
            root_rotation_per_step=per_step,
        )
        if "GuardSteps" in column:  # recorded by models that count overshoot-guard firings
            row["guard_steps"] = int(column["GuardSteps"][begin:end].sum())
        rows.append(row)
    return pd.DataFrame(rows)


def _containing(estimate: float, low: float, high: float) -> tuple[float, float, float]:
    """``(estimate, low, high)`` widened, if need be, so that ``low <= estimate <= high``.

    Rounding can put a bound a hair on the wrong side of its estimate (Wilson's upper bound
    at n of n is 0.9999999999999999), and clipping to a measure's range can too; an interval
    that misses its own estimate gives negative error bars, which matplotlib refuses.
    """
    if math.isnan(estimate):
        return (estimate, math.nan, math.nan)
    low = estimate if math.isnan(low) else min(low, estimate)
    high = estimate if math.isnan(high) else max(high, estimate)
    return (estimate, low, high)


def mean_ci(
    values: Sequence[float], low: float = -math.inf, high: float = math.inf
) -> tuple[float, float, float]:
    """Mean and 95% t-interval, clipped to the measure's range [low, high].

    The interval collapses to the mean for a single value, and always contains the mean, even
    where the mean falls a rounding error outside [low, high].

    Args:
        values: The sample; NaNs are left out.
        low: Lowest value the measure can take.
        high: Highest value the measure can take.

    Returns:
        ``(mean, lower bound, upper bound)``; all NaN for an empty sample.
    """
    values = np.asarray([v for v in values if not math.isnan(v)], dtype=float)
    if values.size == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(values.mean())
    if values.size == 1:
        return (mean, mean, mean)
    half = float(stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / math.sqrt(values.size))
    return _containing(mean, max(low, mean - half), min(high, mean + half))


def wilson(successes: int, n: int) -> tuple[float, float, float]:
    """Share and 95% Wilson interval of ``successes`` out of ``n``.

    The bounds are exactly 0 with no success and exactly 1 with no failure, and the interval
    always contains the share.

    Args:
        successes: Number of successes, 0 to ``n``.
        n: Number of trials.

    Returns:
        ``(share, lower bound, upper bound)``; all NaN when ``n`` is 0.

    Raises:
        ValueError: If ``successes`` is not within 0…``n``.
    """
    if not 0 <= successes <= n:
        raise ValueError(f"wilson: successes must be within 0…n (n={n}), got {successes}")
    if n == 0:
        return (math.nan, math.nan, math.nan)
    z = 1.959963984540054
    p = successes / n
    center = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # At 0 (or n) successes the formula's bound is 0 (or 1) up to rounding: make it exact.
    low = 0.0 if successes == 0 else max(0.0, center - half)
    high = 1.0 if successes == n else min(1.0, center + half)
    return _containing(p, low, high)


def format_estimate(estimate: tuple[float, float, float], digits: int = 2) -> str:
    """``mean [low, high]`` with ``digits`` decimals, or "–" for NaN."""
    mean, low, high = estimate
    if math.isnan(mean):
        return "–"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


_fmt = format_estimate


def _censored(durations: Sequence[float], converged: Sequence[bool]) -> stats.CensoredData:
    durations = np.asarray(durations, dtype=float)
    converged = np.asarray(converged, dtype=bool)
    return stats.CensoredData(uncensored=durations[converged], right=durations[~converged])


def _median_of(times: np.ndarray, survival: np.ndarray) -> float:
    """The first time the survival function is at or below 1/2 (∞ if it never is)."""
    below = np.flatnonzero(survival <= 0.5)
    return float(times[below[0]]) if below.size else math.inf


def km_median(durations: Sequence[float], converged: Sequence[bool]) -> tuple[float, float, float]:
    """Kaplan–Meier median episodes to convergence and its 95% interval (``scipy.stats.ecdf``).

    Episodes to convergence are a time to an event, censored where a run never converged
    (:func:`per_run` gives those ``episodes + 1``): the Kaplan–Meier estimate uses the censored
    runs as "not yet" instead of as a number. The median is the first episode at which at most
    half the runs are still unconverged, infinite where fewer than half converged; its interval
    is the medians of the 95% pointwise log-log band of the curve (so an upper bound the data
    cannot reach is infinite too).

    Returns:
        ``(median, low, high)``; all NaN for no runs.
    """
    if len(durations) == 0:
        return (math.nan, math.nan, math.nan)
    if not np.asarray(converged, dtype=bool).any():
        return (math.inf, math.inf, math.inf)
    curve = stats.ecdf(_censored(durations, converged)).sf
    times = curve.quantiles
    with warnings.catch_warnings():
        # Undefined where the curve is 1 or 0: handled below, as the band's ends.
        warnings.filterwarnings("ignore", "The confidence interval is undefined", RuntimeWarning)
        band = curve.confidence_interval(0.95, method="log-log")
    median = _median_of(times, curve.probabilities)
    # Where the curve reaches 0 (every run converged) the log-log band is undefined: 0 there.
    ended = curve.probabilities == 0.0
    low = _median_of(times, np.where(ended, 0.0, np.nan_to_num(band.low.probabilities, nan=0.0)))
    high = np.where(ended, 0.0, np.nan_to_num(band.high.probabilities, nan=1.0))
    high = _median_of(times, high)
    return (median, min(low, median), max(high, median))


def km_curve(
    durations: Sequence[float], converged: Sequence[bool]
) -> tuple[np.ndarray, np.ndarray]:
    """The Kaplan–Meier share of runs converged by each event time: ``(times, 1 − S(t))``."""
    if not np.asarray(converged, dtype=bool).any():
        return np.array([1.0, float(np.max(durations))]), np.zeros(2)
    curve = stats.ecdf(_censored(durations, converged)).sf
    return np.concatenate([[0.0], curve.quantiles]), 1.0 - np.concatenate(
        [[1.0], curve.probabilities]
    )


def format_median(estimate: tuple[float, float, float]) -> str:
    """``median [low, high]`` in whole episodes, ∞ where the median is not reached."""

    def shown(value: float) -> str:
        return "∞" if math.isinf(value) else f"{value:.0f}"

    median, low, high = estimate
    if math.isnan(median):
        return "–"
    return f"{shown(median)} [{shown(low)}, {shown(high)}]"


def faster_p(
    mine: Sequence[float], mine_converged: Sequence[bool], theirs: Sequence[float],
    theirs_converged: Sequence[bool],
) -> float:  # fmt: skip
    """One-sided log-rank p-value for "``mine`` converges sooner than ``theirs``".

    ``scipy.stats.logrank`` with the alternative that ``mine`` has more convergence events than
    its share of those at risk; 1 where neither converged at all (nothing to compare).
    """
    if len(mine) == 0 or len(theirs) == 0:
        return math.nan
    if not np.any(mine_converged) and not np.any(theirs_converged):
        return 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        p = float(
            stats.logrank(
                _censored(mine, mine_converged),
                _censored(theirs, theirs_converged),
                alternative="greater",
            ).pvalue
        )
    return 1.0 if math.isnan(p) else p


def swept_parameters(runs: pd.DataFrame) -> list[str]:
    """Model parameters a sweep varied besides algorithm and n_segments.

    Works on a sweep's rows and on :func:`per_run`'s table alike: lower-case columns (the
    reporters are capitalised) that are neither run identity nor a measure, and that take more
    than one value.
    """
    # "messages": who exchanges them, a property of the learner (the study's), not of the task.
    fixed = {*GROUP, "run", "seed", "iteration", "variant", "messages", *_MEASURES}
    # dropna=False: a parameter swept over None and other values (max_influence_distance=none,1)
    # varies too; None comes back from Parquet as NaN in a numeric column.
    return [
        c
        for c in runs.columns
        if c[:1].islower() and c not in fixed and runs[c].nunique(dropna=False) > 1
    ]


#: The summary's column of the median episode of convergence.
CONVERGENCE_MEDIAN = "episodes to convergence (median; none: episodes + 1)"
#: The summary's measures with a 95% interval, and the decimals its Markdown form shows.
INTERVAL_DIGITS = {
    "success rate": 2,
    "converged": 2,
    "final steps/episode": 0,
    "deadlock rate (episodes)": 3,
    "final mean RTD error": 3,
}


def summary_values(runs: pd.DataFrame) -> pd.DataFrame:
    """Per algorithm × n_segments (× swept parameter): headline measures with 95% intervals.

    Numbers only, as ``summary.csv`` holds them: each measure of :data:`INTERVAL_DIGITS` is its
    estimate in a column of its name and the interval's bounds in ``NAME low`` and
    ``NAME high``; :func:`summary` is the same table as text (``0.98 [0.95, 1.00]``).
    """
    keys = [*GROUP, *swept_parameters(runs)]
    rows = []
    for values, group in runs.groupby(keys, sort=True, dropna=False):
        row = {**dict(zip(keys, values, strict=True)), "runs": len(group)}
        estimates = {
            "success rate": mean_ci(group["success_rate"], 0.0, 1.0),
            "converged": wilson(int(group["converged"].sum()), len(group)),
            CONVERGENCE_MEDIAN: float(group["convergence_episode"].median()),
            "final steps/episode": mean_ci(group["final_steps"], 0.0),
            "deadlock rate (episodes)": mean_ci(group["deadlock_rate"], 0.0, 1.0),
            "final mean RTD error": mean_ci(group["final_rtd_error"], 0.0),
        }
        for name, estimate in estimates.items():
            if name in INTERVAL_DIGITS:
                row[name], row[f"{name} low"], row[f"{name} high"] = map(float, estimate)
            else:
                row[name] = estimate
        if "guard_steps" in group:
            row["guard steps (total)"] = int(group["guard_steps"].sum())
        rows.append(row)
    return pd.DataFrame(rows)


def format_summary(values: pd.DataFrame) -> pd.DataFrame:
    """:func:`summary_values` as text: each estimate with its interval in one cell."""
    if values.empty:
        return values.copy()
    bounds = [f"{name} {end}" for name in INTERVAL_DIGITS for end in ("low", "high")]
    table = values.drop(columns=bounds)
    for name, digits in INTERVAL_DIGITS.items():
        estimates = zip(values[name], values[f"{name} low"], values[f"{name} high"], strict=True)
        table[name] = [_fmt(estimate, digits) for estimate in estimates]
    table[CONVERGENCE_MEDIAN] = [f"{median:.0f}" for median in values[CONVERGENCE_MEDIAN]]
    return table


def summary(runs: pd.DataFrame) -> pd.DataFrame:
    """:func:`summary_values` as text, for Markdown: ``mean [low, high]`` in each cell."""
    return format_summary(summary_values(runs))


#: The paper's claims, as REPRODUCTION.md states them.
STATEMENTS = {
    "a": "RTD converges much faster than Joint-RL (JAL).",
    "b": "About 5% of experiments end in a learning deadlock.",
    "c": "With more than 7–10 segments the probability of convergence is much lower.",
    "d": (
        "With eligibility traces (SARSA(λ), Watkins-Q(λ), Peng-Q(λ)) the arm prefers rotating "
        "about the root; with Q-learning it reaches the target in a straight way."
    ),
}


@dataclass
class Claim:
    """One claim of the paper with what was measured and the verdict."""

    key: str
    statement: str
    verdict: str
    evidence: str


RTD_VARIANTS = (
    "rtd-q",
    "rtd-sarsa",
    "rtd-sarsa-lambda",
    "rtd-watkins-q-lambda",
    "rtd-peng-q-lambda",
)
LAMBDA_VARIANTS = ("rtd-sarsa-lambda", "rtd-watkins-q-lambda", "rtd-peng-q-lambda")


def _one_sided_less(a: Sequence[float], b: Sequence[float]) -> float:
    """Mann–Whitney p-value for "a tends to be smaller than b" (1 if either is empty or all tie)."""
    a, b = list(a), list(b)
    if not a or not b:
        return math.nan
    p = float(stats.mannwhitneyu(a, b, alternative="less").pvalue)
    return 1.0 if math.isnan(p) else p


def claim_faster_than_jal(runs: pd.DataFrame) -> Claim:
    """(a) RTD converges much faster than JAL."""
    statement = STATEMENTS["a"]
    rtd = [a for a in RTD_VARIANTS if a in set(runs["algorithm"])]
    if "jal" not in set(runs["algorithm"]) or not rtd:
        return Claim("a", statement, "not tested", "The sweep lacks JAL or every RTD variant.")
    lines, held, tested = [], 0, 0
    for n, group in runs.groupby("n_segments"):
        jal = group[group["algorithm"] == "jal"]
        for algorithm in rtd:
            mine = group[group["algorithm"] == algorithm]
            if mine.empty or jal.empty:
                continue
            if (mine["convergence_episode"] == 1).all() and (jal["convergence_episode"] == 1).all():
                lines.append(f"n={n} {algorithm}: both converge at episode 1 (cannot be faster)")
                continue
            if not mine["converged"].any() and not jal["converged"].any():
                lines.append(f"n={n} {algorithm}: neither converges (uninformative)")
                continue
            tested += 1
            p = faster_p(
                mine["convergence_episode"], mine["converged"], jal["convergence_episode"],
                jal["converged"],
            )  # fmt: skip
            m_mine = km_median(mine["convergence_episode"], mine["converged"])
            m_jal = km_median(jal["convergence_episode"], jal["converged"])
            if math.isinf(m_mine[0]) and math.isinf(m_jal[0]):
                ratio = math.nan  # neither median is reached: there is no ratio to read
            elif math.isinf(m_jal[0]):
                ratio = 0.0
            else:
                ratio = m_mine[0] / m_jal[0]
            much = p < 0.05 and ratio <= 0.5
            held += much
            shown = "undefined (neither median reached)" if math.isnan(ratio) else f"{ratio:.2f}"
            lines.append(
                f"n={n} {algorithm}: Kaplan–Meier median episodes to convergence "
                f"{format_median(m_mine)} ({int(mine['converged'].sum())}/{len(mine)} converged) "
                f"vs JAL {format_median(m_jal)} ({int(jal['converged'].sum())}/{len(jal)}); "
                f"ratio {shown}, one-sided log-rank p={p:.3g}{' ✔' if much else ''}"
            )
    verdict = _verdict(held, tested)
    rule = (
        "Holds for a pair (RTD variant, n) when its Kaplan–Meier median episodes to convergence "
        "is at most half of JAL's (runs that never converged are censored at their end; a "
        "median JAL never reaches counts as infinitely slow) and the one-sided log-rank test "
        "gives p < 0.05. Where neither median is reached (fewer than half the runs of each "
        "converge) the ratio is undefined and the pair does not hold, whatever the log-rank "
        'test says: "much faster" is a claim about the medians. Pairs where neither '
        "converges, or both at episode 1, are uninformative and not counted."
    )
    return Claim(
        "a",
        statement,
        verdict,
        rule + "\n\n" + "\n".join(f"- {x}" for x in lines) + "\n\n" + _rtd_error_trend(runs),
    )


def _rtd_error_trend(runs: pd.DataFrame) -> str:
    """Say whether the paper's Fig. 8 quantity, the mean RTD error, falls with learning."""
    lines = [
        "The paper judges convergence by the average RTD error for one agent per episode (its "
        "Fig. 8): here the episode's total |RTD error| per agent (local-joint's times k, the "
        "learners its reward is split among), first 10 episodes → final window, over all runs of "
        "each algorithm; the mean per step beside it. The total falls as episodes get shorter; "
        "the per-step mean can rise while learning improves, as the arriving step (with its "
        "grand prix) weighs more in a shorter episode.",
        "",
    ]
    for algorithm, group in runs.groupby("algorithm"):
        if group["final_rtd_error"].isna().all():
            continue  # an algorithm that learns nothing (random) measures no RTD error
        parts = []
        for first_column, final_column, digits in (
            ("first_rtd_error_total", "final_rtd_error_total", 2),
            ("first_rtd_error", "final_rtd_error", 3),
        ):
            first = mean_ci(group[first_column], 0.0)
            final = mean_ci(group[final_column], 0.0)
            trend = (
                "falls"
                if final[2] < first[1]
                else "rises"
                if final[1] > first[2]
                else "no clear change"
            )
            parts.append(f"{_fmt(first, digits)} → {_fmt(final, digits)} ({trend})")
        lines.append(f"- {algorithm}: total {parts[0]}; per step {parts[1]}")
    return "\n".join(lines)


def claim_deadlock_share(runs: pd.DataFrame) -> Claim:
    """(b) About 5% of experiments deadlock."""
    statement = STATEMENTS["b"]
    rtd = runs[runs["algorithm"].isin(RTD_VARIANTS)]
    if rtd.empty:
        return Claim("b", statement, "not tested", "The sweep has no RTD run.")
    share = wilson(int(rtd["deadlocked"].sum()), len(rtd))
    episodes = mean_ci(rtd["deadlock_rate"], 0.0, 1.0)
    if share[1] <= 0.05 <= share[2]:
        # Consistent with 5%; with no deadlock at all, too few runs to say more.
        verdict = "reproduced" if share[0] > 0 else "inconclusive"
    elif share[0] > 0 and share[2] < 0.05:
        verdict = "partly"  # deadlocks happen, but clearly rarer than 5%
    else:
        verdict = "not reproduced"  # none at all, or clearly more than 5%
    by_algorithm = [
        f"- {a}: {int(g['deadlocked'].sum())} of {len(g)} runs deadlocked; "
        f"deadlocked episodes {_fmt(mean_ci(g['deadlock_rate'], 0.0, 1.0), 3)}"
        for a, g in rtd.groupby("algorithm")
    ]
    evidence = (
        f"Deadlocked RTD runs: {int(rtd['deadlocked'].sum())} of {len(rtd)}, "
        f"share {_fmt(share, 3)} (Wilson 95%). Share of episodes flagged as deadlocks: "
        f"{_fmt(episodes, 3)}.\n\n" + "\n".join(by_algorithm)
    )
    return Claim("b", statement, verdict, evidence)


def claim_convergence_drops(runs: pd.DataFrame) -> Claim:
    """(c) Beyond 7–10 segments the probability of convergence drops."""
    statement = STATEMENTS["c"]
    rtd = runs[runs["algorithm"].isin(RTD_VARIANTS)]
    small = rtd[rtd["n_segments"] <= 7]
    large = rtd[rtd["n_segments"] >= 10]
    label = "n ≥ 10"
    if large.empty:
        large, label = rtd[rtd["n_segments"] >= 8], "n ≥ 8"
    if small.empty or large.empty:
        return Claim(
            "c", statement, "not tested", "The sweep lacks arms of ≤ 7 or of ≥ 8 segments."
        )
    a = (int(small["converged"].sum()), len(small))
    b = (int(large["converged"].sum()), len(large))
    table = [[a[0], a[1] - a[0]], [b[0], b[1] - b[0]]]
    p = float(stats.fisher_exact(table, alternative="greater").pvalue)
    small_share, large_share = wilson(*a), wilson(*b)
    if large_share[0] < small_share[0] and p < 0.05:
        verdict = "reproduced"
    elif large_share[0] < small_share[0]:
        verdict = "partly"
    else:
        verdict = "not reproduced"
    evidence = (
        f"RTD runs converged: n ≤ 7 {_fmt(small_share)} ({a[0]}/{a[1]}), {label} "
        f"{_fmt(large_share)} ({b[0]}/{b[1]}); one-sided Fisher exact p={p:.3g}."
    )
    per_n = [
        f"- n={n}: {int(g['converged'].sum())}/{len(g)} converged"
        for n, g in rtd.groupby("n_segments")
    ]
    return Claim("c", statement, verdict, evidence + "\n\n" + "\n".join(per_n))


def claim_lambda_behaviour(runs: pd.DataFrame) -> Claim:
    """(d) λ variants rotate about the root; Q-learning goes straight."""
    statement = STATEMENTS["d"]
    present = set(runs["algorithm"])
    lambdas = [a for a in LAMBDA_VARIANTS if a in present]
    if "rtd-q" not in present or not lambdas:
        return Claim("d", statement, "not tested", "The sweep lacks rtd-q or every λ variant.")
    lines, held, half, tested = [], 0, 0, 0
    for n, group in runs.groupby("n_segments"):
        q = group[group["algorithm"] == "rtd-q"]
        for algorithm in lambdas:
            lam = group[group["algorithm"] == algorithm]
            if lam.empty or q.empty:
                continue
            tested += 1
            p_straight = _one_sided_less(q["straightness"].dropna(), lam["straightness"].dropna())
            p_root = _one_sided_less(
                q["root_rotation_per_step"].dropna(), lam["root_rotation_per_step"].dropna()
            )
            ok = p_straight < 0.05 and p_root < 0.05
            held += ok
            half += (p_straight < 0.05) != (p_root < 0.05)
            lines.append(
                f"n={n} {algorithm} vs rtd-q: straightness {lam['straightness'].mean():.2f} vs "
                f"{q['straightness'].mean():.2f} (p={p_straight:.3g}); root rotation per step "
                f"{lam['root_rotation_per_step'].mean():.2f}° vs "
                f"{q['root_rotation_per_step'].mean():.2f}° (p={p_root:.3g})"
                f"{' ✔' if ok else ' (½)' if p_straight < 0.05 or p_root < 0.05 else ''}"
            )
    rule = (
        "Holds for a pair (λ variant, n) when, over successful final-window episodes, its tip "
        "path is less straight and its root turns more per step than rtd-q's (per step, since "
        "longer episodes turn the root more whatever the behaviour), both one-sided "
        "Mann–Whitney p < 0.05; half of it (½) when only one of the two holds."
    )
    verdict = _verdict(held, tested)
    if verdict == "not reproduced" and half:
        verdict = "partly"
    return Claim("d", statement, verdict, rule + "\n\n" + "\n".join(f"- {x}" for x in lines))


def _verdict(held: int, tested: int) -> str:
    if tested == 0:
        return "not tested"
    if held == tested:
        return "reproduced"
    return "partly" if held else "not reproduced"


def claims(runs: pd.DataFrame) -> list[Claim]:
    """The paper's claims (a)–(d), each measured on ``runs``.

    Judged only on sweeps over algorithm × n_segments × seeds: with other parameters varied,
    runs of different settings would be pooled as if they were seeds.
    """
    swept = swept_parameters(runs)
    if swept:
        reason = (
            f"The sweep varies {', '.join(swept)}; the claims are judged on sweeps over "
            "algorithm × n_segments × seeds only."
        )
        return [Claim(key, text, "not tested", reason) for key, text in STATEMENTS.items()]
    return [
        claim_faster_than_jal(runs),
        claim_deadlock_share(runs),
        claim_convergence_drops(runs),
        claim_lambda_behaviour(runs),
    ]
