"""The long-arms study: modular influence traces against flat RTD on long arms.

Holds the table, the verdict and the figure of ``batch/long_arms.toml`` ("Beyond the paper" in
REPRODUCTION.md), computed from :func:`per_run <mesa_rtd_batch.analysis.per_run>`'s one row per run:

* :func:`table` — per learner (an algorithm, and for the modular ones its ``module_size`` and
  ``module_decay``) and n: runs converged (Wilson 95%), episodes to convergence (censored at
  episodes + 1: mean with a 95% t-interval, and the median), final-window success (t-interval).
* :func:`verdict` — the study's goal, per TD rule: at n ≥ 15 a modular learner converges at
  least as often as the flat learner of the same rule does at n = 7 (its share at least that
  share, and above 0), in fewer episodes than the flat learner at the same n (one-sided
  Mann–Whitney U on the censored episodes, p < 0.05 after multiplying by the number of modular
  configurations tried at that n: picking the best of many favours it).
* :func:`markdown` and :func:`figure` — both, for the report.

The convergence criterion is :mod:`mesa_rtd_batch.analysis`'s (20 episodes from e on: ≥ 95% success
and on average ≤ 10% of the episode length in steps); the random floor meets it in no run.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy import stats

from mesa_rtd_batch import palette
from mesa_rtd_batch.analysis import format_estimate, mean_ci, wilson
from mesa_rtd_models.mjr import ALGORITHMS

#: The flat learner each modular one is measured against (the same TD rule).
FLAT = {"rtd-modular-q": "rtd-q", "rtd-modular-sarsa-lambda": "rtd-sarsa-lambda"}
#: The size the flat reference is taken at (the paper: convergence drops past 7–10 segments).
REFERENCE_SEGMENTS = 7
#: The goal holds at n of at least this.
LONG = 15
#: The significance level.
LEVEL = 0.05


def _modular(algorithm: str) -> bool:
    spec = ALGORITHMS.get(algorithm)
    return spec is not None and spec.wiring.modular


def applies(runs: pd.DataFrame) -> bool:
    """Whether the sweep holds a modular learner and the flat learner of its rule."""
    present = set(runs["algorithm"])
    return any(_modular(name) and FLAT.get(name) in present for name in present)


def _shown(value: object) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "default"
    return f"{int(value)}" if float(value).is_integer() else f"{value:g}"


def with_learner(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with a ``learner`` column: the algorithm, and a modular one's size and decay."""
    runs = runs.copy()
    labels = runs["algorithm"].astype(str)
    modular = runs["algorithm"].map(_modular)
    for column, name in (("module_size", "size"), ("module_decay", "decay")):
        if column in runs:
            labels = labels.where(~modular, labels + f" {name}=" + runs[column].map(_shown))
    runs["learner"] = labels
    return runs


def _episodes_cell(group: pd.DataFrame) -> str:
    episodes = group["convergence_episode"].astype(float)
    censored = float(group["episodes"].max() + 1)  # a run that never converged counts this
    estimate = mean_ci(episodes, 1.0, censored)
    return f"{format_estimate(estimate, 0)} (median {episodes.median():.0f})"


def table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per learner and n_segments: convergence, episodes to it and final-window success."""
    rows = []
    for (learner, n), group in with_learner(runs).groupby(["learner", "n_segments"], sort=True):
        converged = int(group["converged"].sum())
        rows.append(
            {
                "learner": learner,
                "n_segments": n,
                "runs": len(group),
                "converged": f"{converged}/{len(group)} "
                + format_estimate(wilson(converged, len(group))),
                "episodes to convergence (censored)": _episodes_cell(group),
                "final-window success": format_estimate(mean_ci(group["success_rate"], 0.0, 1.0)),
            }
        )
    return pd.DataFrame(rows)


def _less(a: pd.Series, b: pd.Series) -> float:
    """One-sided Mann–Whitney p for "a tends to be smaller than b" (1 when all are equal)."""
    if a.empty or b.empty:
        return math.nan
    if a.nunique() == 1 and b.nunique() == 1 and a.iloc[0] == b.iloc[0]:
        return 1.0
    return float(stats.mannwhitneyu(a, b, alternative="less").pvalue)


def verdict(runs: pd.DataFrame) -> pd.DataFrame:
    """The study's goal per modular configuration and n ≥ :data:`LONG`.

    Returns:
        One row per modular learner and n: its converged share, the flat learner's share at
        n = :data:`REFERENCE_SEGMENTS` and at the same n, the Bonferroni-adjusted p that it needs
        fewer episodes than the flat learner at the same n, and ``goal`` (both parts hold: its
        share at least the reference share and above 0, its mean censored episodes lower at
        p < 0.05).
    """
    runs = with_learner(runs)
    rows = []
    for algorithm, flat in FLAT.items():
        mine = runs[runs["algorithm"] == algorithm]
        theirs = runs[runs["algorithm"] == flat]
        reference = theirs[theirs["n_segments"] == REFERENCE_SEGMENTS]
        if mine.empty or reference.empty:
            continue
        reference_share = float(reference["converged"].mean())
        for n, at_n in mine[mine["n_segments"] >= LONG].groupby("n_segments", sort=True):
            flat_n = theirs[theirs["n_segments"] == n]
            tried = at_n["learner"].nunique()
            for learner, group in at_n.groupby("learner", sort=True):
                share = wilson(int(group["converged"].sum()), len(group))
                p = min(1.0, _less(group["convergence_episode"], flat_n["convergence_episode"]))
                p = min(1.0, p * tried) if not math.isnan(p) else p
                often = share[0] >= reference_share and share[0] > 0
                faster = p < LEVEL and (
                    group["convergence_episode"].mean() < flat_n["convergence_episode"].mean()
                )
                rows.append(
                    {
                        "learner": learner,
                        "n_segments": n,
                        "converged": format_estimate(share),
                        f"flat at n={REFERENCE_SEGMENTS}": f"{reference_share:.2f}",
                        "flat at this n": f"{float(flat_n['converged'].mean()):.2f}"
                        if len(flat_n)
                        else "–",
                        "mean episodes": f"{group['convergence_episode'].mean():.0f}",
                        "flat's": f"{flat_n['convergence_episode'].mean():.0f}"
                        if len(flat_n)
                        else "–",
                        "p (fewer episodes)": p,
                        "goal": bool(often and faster),
                    }
                )
    return pd.DataFrame(rows)


def against_no_messages(runs: pd.DataFrame) -> pd.DataFrame:
    """Per n ≥ :data:`LONG`: the best modular learner that sends module messages vs none.

    The best (highest converged share, fewer mean censored episodes breaking ties) of the
    ``rtd-modular-q`` configurations with ``module_decay`` > 0 against ``independent-q`` at the
    same n: do the module messages help, beside learners that exchange nothing? One-sided
    Mann–Whitney U on the censored episodes, p × the configurations it was picked from.
    """
    runs = with_learner(runs)
    decay = runs["module_decay"] if "module_decay" in runs else pd.Series(math.nan, runs.index)
    # None (no module_decay given) is influence_decay, which is above 0 at every default.
    # Against independent-q, the modular learners of its rule (Q-learning).
    messages = runs[(runs["algorithm"] == "rtd-modular-q") & ~(decay == 0.0)]
    alone = runs[runs["algorithm"] == "independent-q"]
    rows = []
    for n, at_n in messages[messages["n_segments"] >= LONG].groupby("n_segments", sort=True):
        theirs = alone[alone["n_segments"] == n]
        if theirs.empty:
            continue
        scores = [
            (group["converged"].mean(), -group["convergence_episode"].mean(), learner)
            for learner, group in at_n.groupby("learner", sort=True)
        ]
        best = max(scores)[2]
        mine = at_n[at_n["learner"] == best]
        p = min(
            1.0, _less(mine["convergence_episode"], theirs["convergence_episode"]) * len(scores)
        )
        rows.append(
            {
                "n_segments": n,
                "best modular with module messages": best,
                "its converged": format_estimate(_share(mine)),
                "its episodes": _episodes_cell(mine),
                "independent-q converged": format_estimate(_share(theirs)),
                "independent-q episodes": _episodes_cell(theirs),
                "p (modular fewer episodes)": f"{p:.2g}",
                "messages help": bool(
                    p < LEVEL
                    and mine["convergence_episode"].mean() < theirs["convergence_episode"].mean()
                ),
            }
        )
    return pd.DataFrame(rows)


def _summary(goal: pd.DataFrame) -> list[str]:
    if goal.empty:  # no modular run at n ≥ LONG, or no flat reference at n = 7
        return [
            f"- The goal cannot be judged here: it needs modular runs at n ≥ {LONG} and the flat "
            f"learner of their rule at n = {REFERENCE_SEGMENTS}."
        ]
    lines = []
    for algorithm in FLAT:
        mine = goal[goal["learner"].str.startswith(algorithm + " ")]
        if mine.empty:
            continue
        met = mine[mine["goal"]]
        sizes = sorted(set(mine["n_segments"]))
        held = sorted(set(met["n_segments"]))
        lines.append(
            f"- **{algorithm}** against {FLAT[algorithm]}: the goal holds at n = "
            f"{', '.join(map(str, held)) if held else 'none'} of {', '.join(map(str, sizes))}"
            + (
                f" — for {len(met)} of {len(mine)} (configuration, n) pairs: "
                + "; ".join(f"n={r.n_segments} {r.learner}" for r in met.itertuples())
                if len(met)
                else f" — no configuration of the {mine['learner'].nunique()} tried meets it."
            )
        )
    return lines


#: How the section is read.
METHOD = (
    'The task is the variant of the "Task variants" section in which flat RTD\'s convergence '
    "falls most with n (sparse reward, straight start, cells of half a segment, 200-step "
    "episodes). A learner is an algorithm and, for the modular ones, `size` (acting segments "
    "per module from the root, the last module possibly shorter) and `decay` (`module_decay`: "
    "a module message from module distance D weighs decay^D; 0 makes the modules independent "
    "learners of each other, so `size=1 decay=0` is `independent-q` exactly). Convergence is "
    "mesa_rtd_batch.analysis's criterion; shares of runs with Wilson 95% intervals, episodes to "
    "convergence censored at episodes + 1 with 95% t-intervals, final-window success with "
    "t-intervals. The goal"
    f": at n ≥ {LONG} a modular learner converges at least as often as the flat "
    f"learner of its rule at n = {REFERENCE_SEGMENTS} (its share at least that share, and "
    "above 0) and in fewer episodes than the flat learner at the same n "
    "(one-sided Mann–Whitney U on the censored episodes, p × the configurations tried at that n "
    "< 0.05). `random` is the floor, `independent-q` the learner without any message."
)


#: The study's long tables, each written beside the report under this name (heading: file).
TABLE_FILES = {
    "The goal, per modular configuration": "long_arms_goal.csv",
    "Every learner across n": "long_arms_learners.csv",
}


def _goal_shown(runs: pd.DataFrame) -> pd.DataFrame:
    shown = verdict(runs).copy()
    if not shown.empty:
        shown["p (fewer episodes)"] = shown["p (fewer episodes)"].map(lambda p: f"{p:.2g}")
    return shown


def tables(runs: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The study's long tables by file name (:data:`TABLE_FILES`), as the report writes them."""
    goal, learners = TABLE_FILES.values()
    return {goal: _goal_shown(runs), learners: table(runs)}


def stored_tables(
    runs: pd.DataFrame, table_of: Callable[[pd.DataFrame], str]
) -> list[tuple[str, str, pd.DataFrame, str]]:
    """``(heading, file name, table, its markdown)`` of each long table, from ``runs``."""
    frames = tables(runs)
    return [
        (heading, name, frames[name], table_of(frames[name]))
        for heading, name in TABLE_FILES.items()
        if not frames[name].empty
    ]


def linked(name: str, link: Callable[[str], str]) -> str:
    """What stands for a long table in REPRODUCTION.md: a link to its file."""
    return f"A row per configuration and n, with its intervals: {link(name)}."


def markdown(
    runs: pd.DataFrame,
    table_of: Callable[[pd.DataFrame], str],
    link: Callable[[str], str] | None = None,
) -> str:
    """The study as markdown: the verdict, then the goal's rows and the full table.

    With ``link`` (the report writes :func:`tables` beside it), the two long tables are links
    to their files instead.
    """
    goal = verdict(runs)
    shown = _goal_shown(runs)
    goal_file, learners_file = TABLE_FILES.values()
    return "\n".join(
        [
            METHOD,
            "",
            "### Verdict",
            "",
            *_summary(goal),
            "",
            "### Do the module messages help? Against no messages at all",
            "",
            "The goal can be met by modules that exchange nothing (`decay=0`; with `size=1` "
            "that is `independent-q`). The best configuration that does send module messages "
            "against `independent-q` at the same n:",
            "",
            table_of(against_no_messages(runs))
            if not against_no_messages(runs).empty
            else "(no independent-q runs at these sizes)",
            "",
            "### The goal, per modular configuration",
            "",
            "(no modular runs at n ≥ 15)"
            if shown.empty
            else table_of(shown)
            if link is None
            else linked(goal_file, link),
            "",
            "### Every learner across n",
            "",
            table_of(table(runs)) if link is None else linked(learners_file, link),
        ]
    )


def _share(group: pd.DataFrame) -> tuple[float, float, float]:
    return wilson(int(group["converged"].sum()), len(group))


def figure(runs: pd.DataFrame) -> Figure:
    """Convergence across n (flat learners, every modular configuration) and the size sweep.

    The first panel: share of runs converged against n for the flat learners, ``random`` and
    ``independent-q`` (Wilson 95% bars), and every modular configuration as a point. The others,
    one per n ≥ :data:`LONG`: share converged against ``module_size``, one line per rule and
    ``module_decay``, beside the flat learner at that n and at n = :data:`REFERENCE_SEGMENTS`.
    """
    runs = with_learner(runs)
    modular = runs[runs["algorithm"].map(_modular)]
    long = sorted(n for n in modular["n_segments"].unique() if n >= LONG)
    fig = Figure(figsize=(4.2 * (1 + len(long)), 3.8), layout="constrained")
    axes = fig.subplots(1, 1 + len(long), squeeze=False)[0]
    ax = axes[0]
    for name in ("random", "independent-q", *FLAT.values()):
        mine = runs[runs["algorithm"] == name]
        if mine.empty:
            continue
        points = [(n, *_share(g)) for n, g in mine.groupby("n_segments", sort=True)]
        n, share, low, high = map(np.array, zip(*points, strict=True))
        ax.errorbar(
            n, share, yerr=[share - low, high - share], capsize=2, label=name,
            **palette.style(name),
        )  # fmt: skip
    for algorithm, marker in zip(FLAT, ("^", "s"), strict=True):
        mine = modular[modular["algorithm"] == algorithm]
        shares = mine.groupby(["learner", "n_segments"])["converged"].mean().reset_index()
        if not shares.empty:
            ax.scatter(
                shares["n_segments"], shares["converged"], marker=marker, alpha=0.4,
                label=f"{algorithm} (every size, decay)", color=palette.colour(algorithm),
            )  # fmt: skip
    ax.set(xlabel="n_segments", ylabel="share of runs converged", ylim=(-0.03, 1.03))
    ax.set_title("Flat learners across n; modular configurations", fontsize=9)
    ax.legend(fontsize=6)
    for ax, n in zip(axes[1:], long, strict=True):
        at_n = modular[modular["n_segments"] == n]
        # Each rule in its palette colour, each decay its own marker and dashes.
        labels = sorted(
            {
                f"{a} module_decay={_shown(d)}"
                for a, d in zip(at_n["algorithm"], at_n["module_decay"], strict=True)
            }
        )
        for (algorithm, decay), group in at_n.groupby(
            ["algorithm", at_n["module_decay"].map(_shown)], sort=True
        ):
            points = [(size, *_share(g)) for size, g in group.groupby("module_size", sort=True)]
            size, share, low, high = map(np.array, zip(*points, strict=True))
            ax.errorbar(
                size, share, yerr=[share - low, high - share], capsize=2,
                label=f"{algorithm} decay={decay}",
                **palette.style(f"{algorithm} module_decay={decay}", labels),
            )  # fmt: skip
        for flat, style in ((n, "--"), (REFERENCE_SEGMENTS, ":")):
            for name in FLAT.values():
                mine = runs[(runs["algorithm"] == name) & (runs["n_segments"] == flat)]
                if len(mine):
                    ax.axhline(
                        mine["converged"].mean(), linestyle=style, color=palette.colour(name),
                        linewidth=1,
                        label=f"{name} at n={flat}",
                    )  # fmt: skip
        ax.set(xlabel="module_size", ylim=(-0.03, 1.03), title=f"n = {n}")
        ax.legend(fontsize=6)
    fig.suptitle("Modular influence traces on long arms (Wilson 95%)", fontsize=10)
    return fig


__all__ = [
    "against_no_messages",
    "applies",
    "figure",
    "markdown",
    "table",
    "verdict",
    "with_learner",
]
