"""The comparison's figures, drawn with matplotlib and written as PNG and SVG.

Figures are built with matplotlib's object API (no pyplot), so drawing them never changes the
caller's backend, in a notebook or a worker process. Holds :func:`write_figures` (that is,
:func:`make_figures` then :func:`save_figures`) and one function per figure, each returning
its ``Figure``: :func:`rtd_error_per_episode` (the paper's Fig. 8),
:func:`success_and_convergence`, :func:`deadlock_rate` and :func:`behaviour`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy import stats

from batch.analysis import mean_ci, swept_parameters, wilson

_STYLE = {"jal": {"color": "black", "linestyle": "--"}}
#: Episodes in the running mean of the RTD-error curves.
SMOOTHING = 5
#: Natural range of each per-run measure, to clip intervals to.
_RANGES = {
    "success_rate": (0.0, 1.0),
    "deadlock_rate": (0.0, 1.0),
    "convergence_episode": (1.0, np.inf),
    "straightness": (1.0, np.inf),
    "root_rotation_per_step": (0.0, np.inf),
}


def with_variants(frame: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with a ``variant`` column: the algorithm, plus any swept parameter's value."""
    frame = frame.copy()
    frame["variant"] = frame["algorithm"].astype(str)
    for name in swept_parameters(runs):
        # None comes back from Parquet as NaN, which astype(str) keeps missing (pandas 3), and
        # a missing variant would drop out of every groupby: spell it as the sweep's value.
        shown = frame[name].map(lambda value: "None" if pd.isna(value) else str(value))
        frame["variant"] += " " + name + "=" + shown.astype(str)
    return frame


def _style(algorithm: str) -> dict:
    return _STYLE.get(algorithm, {})


def _save(figure: Figure, out: Path, name: str) -> list[Path]:
    paths = [out / f"{name}.png", out / f"{name}.svg"]
    for path in paths:
        figure.savefig(path, dpi=120, bbox_inches="tight")
    return paths


def rtd_error_per_episode(frame: pd.DataFrame) -> Figure:
    """Mean |RTD error| per episode, mean and 95% CI over seeds, one panel per n_segments."""
    frame = frame if "variant" in frame else with_variants(frame, frame)
    sizes = sorted(frame["n_segments"].unique())
    columns = min(3, len(sizes))
    rows = -(-len(sizes) // columns)
    figure = Figure(figsize=(5 * columns, 3.6 * rows), layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False, sharex=True)
    for ax, n in zip(axes.flat, sizes, strict=False):
        for algorithm, group in frame[frame["n_segments"] == n].groupby("variant"):
            table = group.pivot_table(index="Episode", columns="run", values="MeanRTDError")
            # Each seed's curve is smoothed over SMOOTHING episodes before the mean over seeds.
            table = table.rolling(SMOOTHING, min_periods=1).mean()
            mean = table.mean(axis=1)
            seeds = table.count(axis=1)
            sem = table.std(axis=1, ddof=1) / np.sqrt(seeds)
            half = stats.t.ppf(0.975, np.maximum(seeds - 1, 1)) * sem.fillna(0)
            line = ax.plot(mean.index, mean, label=algorithm, linewidth=1.2, **_style(algorithm))
            lower = np.maximum(mean - half, 0.0)
            ax.fill_between(mean.index, lower, mean + half, alpha=0.15, color=line[0].get_color())
        ax.set_title(f"{n} segments")
        ax.set_xlabel("episode")
        ax.set_ylabel("mean |RTD error|")
    for ax in list(axes.flat)[len(sizes) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    figure.suptitle(
        "Average RTD error per agent per episode (cf. the paper's Fig. 8): mean over seeds of "
        f"{SMOOTHING}-episode running means, 95% CI"
    )
    return figure


def _by_size(runs: pd.DataFrame, column: str, share: bool = False) -> dict[str, pd.DataFrame]:
    curves = {}
    for algorithm, group in runs.groupby("variant"):
        rows = []
        for n, cell in group.groupby("n_segments"):
            if share:
                estimate = wilson(int(cell[column].sum()), len(cell))
            else:
                estimate = mean_ci(cell[column], *_RANGES.get(column, (-np.inf, np.inf)))
            rows.append((n, *estimate))
        curves[algorithm] = pd.DataFrame(rows, columns=["n", "mean", "low", "high"])
    return curves


def _errorbar_panel(ax, curves: dict[str, pd.DataFrame], ylabel: str) -> None:
    # Dodge the algorithms sideways a little so that equal values do not hide each other.
    offsets = np.linspace(-0.15, 0.15, len(curves)) if len(curves) > 1 else [0.0]
    for offset, (algorithm, curve) in zip(offsets, curves.items(), strict=True):
        ax.errorbar(
            curve["n"] + offset,
            curve["mean"],
            # The intervals contain their estimates (batch.analysis); the clip is a second guard,
            # since one negative error bar makes matplotlib refuse the whole figure.
            yerr=[
                np.clip(curve["mean"] - curve["low"], 0.0, None),
                np.clip(curve["high"] - curve["mean"], 0.0, None),
            ],
            label=algorithm,
            marker="o",
            markersize=3,
            capsize=2,
            **_style(algorithm),
        )
    ax.set_xlabel("n_segments")
    ax.set_ylabel(ylabel)


def _panels(
    runs: pd.DataFrame, panels: list[tuple[str, bool, str]], title: str, width: float
) -> Figure:
    """One error-bar panel per ``(measure, is_a_share_of_runs, y label)``, against n_segments."""
    runs = runs if "variant" in runs else with_variants(runs, runs)
    figure = Figure(figsize=(width, 4), layout="constrained")
    axes = figure.subplots(1, len(panels))
    for ax, (column, share, label) in zip(axes, panels, strict=True):
        _errorbar_panel(ax, _by_size(runs, column, share=share), label)
    axes[0].legend(fontsize=7)
    figure.suptitle(title)
    return figure


def success_and_convergence(runs: pd.DataFrame) -> Figure:
    """Success rate, share of runs converged and episodes to convergence against n_segments."""
    panels = [
        ("success_rate", False, "success rate (final window)"),
        ("converged", True, "share of runs converged"),
        ("convergence_episode", False, "episodes to convergence (censored)"),
    ]
    title = "Success and convergence against the number of segments (95% CI)"
    return _panels(runs, panels, title, 16)


def deadlock_rate(runs: pd.DataFrame) -> Figure:
    """Share of deadlocked episodes and of deadlocked runs against n_segments."""
    panels = [
        ("deadlock_rate", False, "share of episodes deadlocked"),
        ("deadlocked", True, "share of runs deadlocked"),
    ]
    title = "Learning deadlocks against the number of segments (95% CI)"
    return _panels(runs, panels, title, 11)


def behaviour(runs: pd.DataFrame) -> Figure:
    """Tip-path straightness and root rotation per successful episode, Q-learning vs λ variants."""
    panels = [
        ("straightness", False, "path length / straight distance"),
        ("root_rotation_per_step", False, "root rotation per step (°)"),
    ]
    title = "Behaviour in successful final-window episodes (95% CI)"
    return _panels(runs[runs["algorithm"].str.startswith("rtd-")], panels, title, 11)


def make_figures(frame: pd.DataFrame, runs: pd.DataFrame) -> dict[str, Figure]:
    """Every figure of a sweep, by file name (without suffix), drawn but not written."""
    frame, runs = with_variants(frame, runs), with_variants(runs, runs)  # variants of the sweep
    return {
        "fig8_rtd_error": rtd_error_per_episode(frame),
        "success_convergence": success_and_convergence(runs),
        "deadlock": deadlock_rate(runs),
        "behaviour": behaviour(runs),
    }


def save_figures(figures: dict[str, Figure], out: Path) -> list[Path]:
    """Write ``figures`` (from :func:`make_figures`) into ``out``; returns the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return [path for name, figure in figures.items() for path in _save(figure, out, name)]


def write_figures(frame: pd.DataFrame, runs: pd.DataFrame, out: Path) -> list[Path]:
    """Every figure into ``out``; returns the files written."""
    return save_figures(make_figures(frame, runs), out)
