"""The comparison's figures, drawn with matplotlib and written as PNG and SVG.

Figures are built with matplotlib's object API (no pyplot), so drawing them never changes the
caller's backend, in a notebook or a worker process. Holds :func:`write_figures` (that is,
:func:`make_figures` then :func:`save_figures`) and one function per figure, each returning
its ``Figure``: :func:`rtd_error_per_episode` (the paper's Fig. 8),
:func:`success_and_convergence`, :func:`deadlock_rate`, :func:`behaviour` and, where the sweep
holds the task-variant study, :func:`matched_controls` (each coordinating learner's difference
from its matched control, with intervals) and :func:`convergence_curves` (Kaplan–Meier curves of
the share of runs converged). A split-reward learner's RTD errors are rescaled by
:func:`~mesa_rtd_batch.analysis.reward_split`'s k. Every figure gives a learner the same colour
(:func:`colours`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib import rc_context
from matplotlib.figure import Figure
from scipy import stats

from mesa_rtd.wirings import find_algorithm
from mesa_rtd_batch import palette, variants
from mesa_rtd_batch.analysis import (
    km_curve,
    km_median,
    mean_ci,
    reward_split,
    swept_parameters,
    wilson,
)

#: The learners of the sweep being drawn (set by :func:`make_figures`), so that a learner's
#: marker, numbered among its algorithm's variants, is the same in every figure of the sweep.
_LEARNERS: list[str] = []


def colours(learners: list[str]) -> dict[str, tuple]:
    """Each learner's colour: its algorithm's, from the one palette (:mod:`mesa_rtd_batch.palette`).

    The same learner has the same colour in every figure of every study.
    """
    return {name: palette.colour(name) for name in learners}


#: Episodes in the running mean of the RTD-error curves.
SMOOTHING = 5
#: The most learners a panel draws interval bands for (more, and the bands hide each other).
MAX_BANDS = 4
#: Natural range of each per-run measure, to clip intervals to.
_RANGES = {
    "success_rate": (0.0, 1.0),
    "deadlock_rate": (0.0, 1.0),
    "convergence_episode": (1.0, np.inf),
    "straightness": (1.0, np.inf),
    "root_rotation_per_step": (0.0, np.inf),
}


def with_variants(frame: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with ``variant`` (the learner) and ``task`` columns.

    A learner is the algorithm and its non-default learner parameters
    (:data:`mesa_rtd_batch.variants.LEARNER_PARAMETERS`: ``rtd-q max_influence_distance=1``); a task
    is the value of every other swept parameter (``""`` when there is one task). Figures draw a
    row of panels per task, so their legends name learners only.
    """
    if "run" in frame and frame["run"].duplicated().any():
        # Rows per episode: a run's parameters, so its labels, are those of its first row. Each
        # run is labelled once (31,200 runs, not 9.36 million rows, in the task variants).
        codes, _ = pd.factorize(frame["run"])
        labelled = with_variants(frame.iloc[np.unique(codes, return_index=True)[1]], runs)
        # A shallow copy (copy-on-write: the caller's frame keeps its columns), and the labels
        # taken by code as they are stored: copying 9.36 million rows, and converting their
        # labels into strings one by one, took 6 s of the report.
        frame = frame.copy(deep=False)
        for name in ("variant", "task"):
            labels = labelled[name].array
            frame[name] = pd.Series(labels.take(codes), frame.index)
        return frame
    frame = frame.copy()
    frame["variant"] = frame["algorithm"].astype(str)
    tasks = []
    for name in swept_parameters(runs):
        # None comes back from Parquet as NaN, which astype(str) keeps missing (pandas 3), and
        # a missing variant would drop out of every groupby: spell it as the sweep's value.
        shown = _map_distinct(
            frame[name], lambda value: "None" if pd.isna(value) else variants.shown_value(value)
        )
        if name in variants.LEARNER_PARAMETERS:
            other = ~_map_distinct(frame[name], lambda v, name=name: variants.is_default(name, v))
            frame.loc[other, "variant"] += " " + name + "=" + shown[other]
        else:
            tasks.append(name + "=" + shown)
    frame["task"] = ""
    for part in tasks:
        frame["task"] = frame["task"].where(frame["task"] == "", frame["task"] + ", ") + part
    return frame


def _map_distinct(column: pd.Series, function: Callable[[Any], Any]) -> pd.Series:
    """``column.map(function)``, calling ``function`` once per distinct value.

    A sweep's rows repeat each parameter value over millions of episodes (9.36 million rows of
    the task variants, where mapping them one by one took half a minute of the report).
    """
    codes, distinct = pd.factorize(column, use_na_sentinel=False)
    mapped = pd.Series(distinct).map(function)
    return pd.Series(mapped.to_numpy()[codes], index=column.index, dtype=mapped.dtype)


def _tasks(frame: pd.DataFrame) -> list[str]:
    # An empty frame (a sweep without RTD runs, for the behaviour figure) still gets a row.
    return sorted(frame["task"].unique()) if "task" in frame and len(frame) else [""]


def _style(learner: str, marker: bool = True) -> dict:
    """The learner's colour, line style and (unless ``marker`` is false) marker."""
    shown = palette.style(str(learner), _LEARNERS or None)
    if not marker:
        shown.pop("marker")
    return shown


def _save(figure: Figure, out: Path, name: str) -> list[Path]:
    paths = [out / f"{name}.png", out / f"{name}.svg"]
    # The same figure, the same bytes: a fixed salt for the SVG's element ids and no date in its
    # metadata, so that regenerating a study changes only the figures whose data changed.
    with rc_context({"svg.hashsalt": "mesa-rtd"}):
        for path in paths:
            metadata = {"Date": None} if path.suffix == ".svg" else None
            figure.savefig(path, dpi=120, bbox_inches="tight", metadata=metadata)
    return paths


def _learns(algorithm: str) -> bool:
    spec = find_algorithm(algorithm)
    return spec is None or spec.wiring.learns


def _max_influence_distance(group: pd.DataFrame) -> int | None:
    # Constant within a variant: either swept (and part of the variant's name) or fixed.
    if "max_influence_distance" not in group:
        return None
    value = group["max_influence_distance"].iloc[0]
    return None if pd.isna(value) else int(value)


def _mean_ci_curve(ax, table: pd.DataFrame, label: str, style: dict, band: bool = True) -> None:
    """Mean over seeds (columns) of each seed's running mean, with its 95% t interval.

    ``band=False`` draws the mean alone (a panel of many learners, whose bands would hide
    one another).
    """
    # Each seed's curve is smoothed over SMOOTHING episodes before the mean over seeds.
    table = table.rolling(SMOOTHING, min_periods=1).mean()
    mean = table.mean(axis=1)
    seeds = table.count(axis=1)
    sem = table.std(axis=1, ddof=1) / np.sqrt(seeds)
    half = stats.t.ppf(0.975, np.maximum(seeds - 1, 1)) * sem.fillna(0)
    line = ax.plot(mean.index, mean, label=label, linewidth=1.2, **style)
    if not band:
        return
    lower = np.maximum(mean - half, 0.0)
    # The bands as pixels in an SVG: as vectors, a sweep of many learners and tasks made a
    # figure of 9 MB.
    ax.fill_between(
        mean.index, lower, mean + half, alpha=0.15, color=line[0].get_color(), rasterized=True
    )


def rtd_error_per_episode(frame: pd.DataFrame) -> Figure:
    """|RTD error| per agent against the episode (the paper's Fig. 8), two panels per n_segments.

    ``MeanRTDError`` is, per episode, the sum over its steps of the mean |RTD error| over the
    learning agents (each agent's weighted mean over the messages it learned from), divided by
    ``Steps`` (:class:`mesa_rtd_models.mjr.episodes.EpisodeStats`). So ``MeanRTDError × Steps`` is
    the episode's total |RTD error| of the average agent: the mean over learners of each learner's
    sum over the episode's steps, the paper's "average RTD error for one agent per episode".

    For each n_segments, the left panel plots that total and the right one the per-step mean
    ``MeanRTDError``; each curve is the mean over seeds of each seed's running mean over
    :data:`SMOOTHING` episodes, with a 95% t interval. Where the reward is split among k
    learners (:func:`reward_split`: ``local-joint``, k = n_segments − 1), each learner's values,
    and so its errors, are 1/k of those of a learner that hears the whole reward, so its errors
    are multiplied by k in both panels to put it in the same units as the others; its legend
    entry says ``×k`` and the panel's title gives k. Algorithms that do not learn (``random``,
    whose error is NaN) are left out, and so are rows without an error.

    Args:
        frame: A sweep's rows, one per run and episode (``run``, ``algorithm``, ``n_segments``,
            ``Episode``, ``Steps``, ``MeanRTDError``; a ``variant`` column is added if missing).

    Returns:
        The figure: for the i-th arm size, ``axes[2i]`` holds the totals and ``axes[2i + 1]`` the
        per-step means, each titled ``"<n> segments: total …"`` / ``"<n> segments: mean …"``.
    """
    frame = frame if "variant" in frame else with_variants(frame, frame)
    sizes = sorted(frame["n_segments"].unique())
    tasks = _tasks(frame)
    # With several tasks, each task's smallest and largest arm (a panel pair each).
    shown = sizes if len(tasks) == 1 else sorted({sizes[0], sizes[-1]})
    cells = [(task, n) for task in tasks for n in shown]
    pairs = min(2, len(cells))  # (total, per step) pairs side by side in a row
    rows = -(-len(cells) // pairs)
    figure = Figure(figsize=(4.4 * 2 * pairs, 3.4 * rows), layout="constrained")
    axes = figure.subplots(rows, 2 * pairs, squeeze=False, sharex=True)
    # Only the columns drawn: taking every column of millions of rows cost seconds.
    used = ["run", "Episode", "algorithm", "n_segments", "variant", "Steps", "MeanRTDError"]
    used += [name for name in ("task", "max_influence_distance") if name in frame]
    frame = frame[used]
    learning = frame[_map_distinct(frame["algorithm"], lambda name: _learns(str(name)))]
    learning = learning[learning["MeanRTDError"].notna()]
    banded = True
    for index, (task, n) in enumerate(cells):
        total_ax, step_ax = axes.flat[2 * index], axes.flat[2 * index + 1]
        splits = set()
        cell = learning[learning["n_segments"] == n]
        if "task" in cell:
            cell = cell[cell["task"] == task]
        # Bands only where they can be told apart: over MAX_BANDS learners they cover each other.
        band = cell["variant"].nunique() <= MAX_BANDS
        banded = banded and band
        for variant, group in cell.groupby("variant"):
            algorithm = str(group["algorithm"].iloc[0])
            k = reward_split(algorithm, int(n), _max_influence_distance(group))
            label = f"{variant} ×k" if k != 1 else str(variant)
            if k != 1:
                splits.add(k)
            error = group["MeanRTDError"] * k
            table = group.assign(total=error * group["Steps"], step=error).pivot_table(
                index="Episode", columns="run", values=["total", "step"]
            )
            style = _style(str(variant), marker=False)
            _mean_ci_curve(total_ax, table["total"], label, style, band)
            _mean_ci_curve(step_ax, table["step"], label, style, band)
        scaled = f" (split reward: ×k, k = {', '.join(map(str, sorted(splits)))})" if splits else ""
        # The task on a line of its own: beside the size, two panels' titles ran into each other.
        where = f"{task},\n" if task else ""
        total_ax.set_title(f"{where}{n} segments: total per episode{scaled}", fontsize=8)
        step_ax.set_title(f"{where}{n} segments: mean per step{scaled}", fontsize=8)
        total_ax.set_ylabel("Σ over steps of |RTD error| per agent")
        step_ax.set_ylabel("mean |RTD error| per agent and step")
        for ax in (total_ax, step_ax):
            ax.set_xlabel("episode")
    for ax in list(axes.flat)[2 * len(cells) :]:
        ax.set_visible(False)
    handles, labels = _legend_entries(axes.flat)
    if handles and (len(tasks) > 1 or len(cells) > 1):  # one legend for every panel, beside them
        figure.legend(handles, labels, loc="outside right upper", fontsize=8)
    elif handles:  # nothing learned: no legend, no warning
        axes.flat[0].legend(fontsize=8)
    intervals = "95% CI bands" if banded else f"95% CI bands where ≤ {MAX_BANDS} learners"
    figure.suptitle(
        "Average RTD error for one agent per episode (cf. the paper's Fig. 8): total over the "
        "episode (left) and mean per step (right)\nmean over seeds of "
        f"{SMOOTHING}-episode running means, {intervals}; split-reward learners ×k"
    )
    return figure


def _by_size(runs: pd.DataFrame, column: str, kind: str = "mean") -> dict[str, pd.DataFrame]:
    """Per learner, ``(n, estimate, low, high)`` of ``column`` at each n_segments.

    ``kind`` is ``"mean"`` (t interval over seeds), ``"share"`` (of runs, Wilson) or ``"km"``
    (Kaplan–Meier median of ``column`` as episodes to convergence, censored where the run did not
    converge; infinite where not reached).
    """
    curves = {}
    for algorithm, group in runs.groupby("variant"):
        rows = []
        for n, cell in group.groupby("n_segments"):
            if kind == "share":
                estimate = wilson(int(cell[column].sum()), len(cell))
            elif kind == "km":
                estimate = km_median(cell[column].to_numpy(), cell["converged"].to_numpy())
            else:
                estimate = mean_ci(cell[column], *_RANGES.get(column, (-np.inf, np.inf)))
            rows.append((n, *estimate))
        curves[algorithm] = pd.DataFrame(rows, columns=["n", "mean", "low", "high"])
    return curves


def _legend_entries(axes) -> tuple[list, list[str]]:
    """Every learner drawn in any of ``axes``, once, in the order first drawn.

    A learner may be missing from the first panel (a task without it), so the legend is read
    from all of them.
    """
    handles, labels = [], []
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    return handles, labels


def _all_zero(curves: dict[str, pd.DataFrame]) -> bool:
    return all(
        bool((curve[["mean", "high"]].fillna(0.0) == 0.0).all().all()) for curve in curves.values()
    )


def _errorbar_panel(
    ax, curves: dict[str, pd.DataFrame], ylabel: str, bars: bool = True, top: float | None = None
) -> None:
    """One line per learner against n_segments, with its interval as error bars (``bars``).

    ``top`` (a Kaplan–Meier panel): infinite values (a median or a bound never reached) are
    drawn at ``top``, the median as an open marker, so that "not reached" is seen, not dropped.
    """
    # Dodge the algorithms sideways a little so that equal values do not hide each other.
    offsets = np.linspace(-0.15, 0.15, len(curves)) if len(curves) > 1 else [0.0] * len(curves)
    for offset, (algorithm, curve) in zip(offsets, curves.items(), strict=True):
        style = {**_style(algorithm), "markersize": 3.5}
        unreached = None
        if top is not None:
            # A median not reached breaks the line (NaN) and is marked on the top line; an
            # upper bound not reached runs to it.
            unreached = curve["mean"] == np.inf
            curve = curve.assign(
                mean=curve["mean"].where(~unreached), high=curve["high"].replace([np.inf], top)
            )
        if not bars:
            ax.plot(curve["n"], curve["mean"], label=algorithm, **style)
            continue
        ax.errorbar(
            curve["n"] + offset,
            curve["mean"],
            # The intervals contain their estimates (mesa_rtd_batch.analysis); the clip is a second
            # guard, since one negative error bar makes matplotlib refuse the whole figure.
            yerr=[
                np.clip(curve["mean"] - curve["low"], 0.0, None),
                np.clip(curve["high"] - curve["mean"], 0.0, None),
            ],
            label=algorithm,
            capsize=2,
            **style,
        )
        if unreached is not None and unreached.any():
            ax.plot(
                curve.loc[unreached, "n"] + offset, np.full(int(unreached.sum()), top),
                linestyle="none", marker=style["marker"], markersize=6, fillstyle="none",
                color=style["color"],
            )  # fmt: skip
    if top is not None:
        ax.axhline(top, color="grey", linewidth=0.6, linestyle=":")
        ax.set_ylim(0.0, top * 1.04)
    ax.set_xlabel("n_segments")
    ax.set_ylabel(ylabel)
    ax.xaxis.get_major_locator().set_params(integer=True)


def _none_panel(ax, label: str, text: str) -> None:
    """A panel that says ``text`` instead of curves at zero everywhere."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_ylabel(label)


#: The most learners a legend inside a panel holds; more, and it goes beside the panels.
_LEGEND_INSIDE = 8
#: Kinds of panel (:func:`_by_size`): a mean over seeds with bars, a share of runs without bars
#: (the Wilson bars of 20 runs hide the curves; the tables give them), a Kaplan–Meier median.
_KINDS = ("mean", "share", "km")


def _ceiling_note(ax, curves: dict[str, pd.DataFrame]) -> None:
    """Name the learners at the ceiling (≥ 0.99) at every n: their lines lie on each other."""
    at_top = [name for name, curve in curves.items() if len(curve) and curve["mean"].min() >= 0.99]
    if len(at_top) > 1:
        # Named where they fit; counted where they would cover the panel (the tables name them).
        names = "\n".join(at_top) if len(at_top) <= 4 else f"{len(at_top)} learners"
        ax.text(
            0.02, 0.02, "≥ 0.99 at every n:\n" + names, transform=ax.transAxes,
            fontsize=7, va="bottom", ha="left", bbox={"facecolor": "white", "alpha": 0.8},
        )  # fmt: skip


def _panels(
    runs: pd.DataFrame, panels: list[tuple[str, str, str]], title: str, width: float,
    none: str | None = None,
) -> Figure:  # fmt: skip
    """One panel per ``(measure, kind, y label)`` (``kind`` in :data:`_KINDS`), against n.

    A row of panels per task (:func:`with_variants`), each titled with its task. With ``none``,
    a panel whose every value is 0 says ``none`` instead of drawing lines on the axis.
    """
    runs = runs if "variant" in runs else with_variants(runs, runs)
    if runs["variant"].nunique() > MAX_LINES:
        return _heatmap_panels(runs, panels, title, none)
    tasks = _tasks(runs)
    figure = Figure(figsize=(width, 3.6 * len(tasks)), layout="constrained")
    axes = figure.subplots(len(tasks), len(panels), squeeze=False)
    top = float(runs["convergence_episode"].max()) if "convergence_episode" in runs else None
    for row, task in zip(axes, tasks, strict=True):
        mine = runs[runs["task"] == task] if "task" in runs else runs
        for ax, (column, kind, label) in zip(row, panels, strict=True):
            curves = _by_size(mine, column, kind)
            if none is not None and _all_zero(curves):
                _none_panel(ax, label, none)
            else:
                _errorbar_panel(
                    ax, curves, label, bars=kind != "share", top=top if kind == "km" else None
                )
                if column == "success_rate":
                    _ceiling_note(ax, curves)
            if task:
                ax.set_title(task, fontsize=9)
    handles, labels = _legend_entries(axes.flat)
    if handles:
        # One legend for every row, beside the panels; inside the first only where it fits.
        if len(tasks) > 1 or len(handles) > _LEGEND_INSIDE:
            figure.legend(handles, labels, loc="outside right upper", fontsize=8)
        else:
            axes[0, 0].legend(fontsize=8)
    figure.suptitle(title)
    return figure


#: The most learners a figure of :func:`_panels` draws as lines; with more it draws a heatmap
#: per panel, learner × n_segments, each cell its value: 25 lines (the task variants) lay on
#: each other and no legend could tell them apart.
MAX_LINES = 12


def _heatmap_panels(
    runs: pd.DataFrame, panels: list[tuple[str, str, str]], title: str, none: str | None
) -> Figure:
    """:func:`_panels` for many learners: one heatmap per task and measure, learners as rows.

    Each cell holds its estimate (a Kaplan–Meier median never reached reads "—", on grey); a
    learner a task does not run is left blank. Learners are named in their colour.
    """
    tasks = _tasks(runs)
    learners = sorted(map(str, runs["variant"].unique()))
    sizes = sorted(runs["n_segments"].unique())
    # A panel at least as wide as its title (3 in), for a sweep of one or two sizes too.
    width = 4.6 + len(panels) * (max(0.36 * len(sizes), 3.0) + 0.5)
    figure = Figure(
        figsize=(width, len(tasks) * (0.2 * len(learners) + 1.0) + 0.5), layout="constrained"
    )
    axes = figure.subplots(len(tasks), len(panels), squeeze=False)
    top = float(runs["convergence_episode"].max()) if "convergence_episode" in runs else None
    for row, task in zip(axes, tasks, strict=True):
        mine = runs[runs["task"] == task] if "task" in runs else runs
        for first, (ax, (column, kind, label)) in enumerate(zip(row, panels, strict=True)):
            curves = _by_size(mine, column, kind)
            values = np.full((len(learners), len(sizes)), np.nan)
            for i, learner in enumerate(learners):
                if learner in curves:
                    curve = curves[learner]
                    for n, estimate in zip(curve["n"], curve["mean"], strict=True):
                        values[i, sizes.index(n)] = estimate
            if none is not None and _all_zero(curves):
                _none_panel(ax, label, none)
            else:
                _heatmap(ax, values, column, kind, top)
                ax.set_xticks(range(len(sizes)), [str(n) for n in sizes], fontsize=7)
                ax.set_xlabel("n_segments", fontsize=8)
                ax.set_yticks(range(len(learners)), learners if first == 0 else [], fontsize=7)
                for tick, learner in zip(ax.get_yticklabels(), learners, strict=False):
                    tick.set_color(palette.colour(learner))
            # The lines' "top line: not reached" is a cell's "—" here.
            label = label.split("\n")[0] + ("; —: not reached" if kind == "km" else "")
            ax.set_title(f"{task}\n{label}" if task else label, fontsize=8)
    shown = title.replace("\n(95% CI)", "").replace(" (95% CI)", "")
    figure.suptitle(shown + "\n(estimates; their intervals are in the tables)")
    return figure


def _heatmap(ax, values: np.ndarray, column: str, kind: str, top: float | None) -> None:
    """Cells coloured by value (a share or rate on 0…1; else the panel's range), each labelled."""
    finite = values[np.isfinite(values)]
    if _unit(column, kind):
        low, high, colours = 0.0, 1.0, "viridis"
    elif kind == "km":
        # Fewer episodes is better: the fastest cells are the bright ones, as success's are.
        low, high, colours = 0.0, top or (finite.max() if finite.size else 1.0), "viridis_r"
    else:
        low, high = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
        if high <= low:  # one value everywhere: the middle of the scale, not its bottom
            low, high = low - 0.5, high + 0.5
        colours = "viridis"
    ax.set_facecolor("white")
    shown = np.where(np.isinf(values), np.nan, values)
    image = ax.imshow(shown, cmap=colours, vmin=low, vmax=high, aspect="auto")
    unreached = np.isinf(values)
    if unreached.any():
        ax.imshow(np.where(unreached, 1.0, np.nan), cmap="Greys", vmin=0, vmax=4, aspect="auto")
    for (i, j), value in np.ndenumerate(values):
        if np.isnan(value):
            continue
        if np.isinf(value):
            text, dark = "—", False
        else:
            text = _cell_text(value, column, kind)
            dark = image.norm(value) < 0.5 if colours == "viridis" else image.norm(value) > 0.5
        # Out of the layout: a label lies inside its axes, and measuring 4,680 of them for the
        # layout and the tight bounding box took half the time of saving the figure.
        ax.text(j, i, text, ha="center", va="center", fontsize=5.5,
                color="white" if dark else "black", in_layout=False)  # fmt: skip
    ax.tick_params(length=0)


def _unit(column: str, kind: str) -> bool:
    """Whether a measure is a share or rate, drawn on 0…1 whatever values a panel holds."""
    return kind == "share" or _RANGES.get(column) == (0.0, 1.0)


def _cell_text(value: float, column: str, kind: str) -> str:
    """A cell's label, short enough for its cell: ``.98`` for a rate, episodes for a median."""
    if kind == "km":
        return f"{value:.0f}"
    if _unit(column, kind):
        # Rounded down, so that "1" is a rate of exactly 1 and ".99" one just below it.
        shown = f"{math.floor(value * 100) / 100:.2f}".removeprefix("0")
        return shown if 0.0 < value < 1.0 else f"{value:.0f}"
    return f"{value:.3g}"


def success_and_convergence(runs: pd.DataFrame) -> Figure:
    """Success, Kaplan–Meier median episodes to convergence and share converged, against n.

    The median is the speed measure of the verdicts (claim (a), *gets there faster*): it tells
    apart learners that all end at 1.0 (named in the success panel, whose lines lie on each
    other); a median never reached is drawn as an open marker on the panel's top line.
    """
    panels = [
        ("success_rate", "mean", "success rate (final window)"),
        ("convergence_episode", "km", "episodes to convergence (KM median)\ntop line: not reached"),
        ("converged", "share", "share of runs converged (Wilson CIs in the tables)"),
    ]
    title = "Success and speed against the number of segments (95% CI)"
    return _panels(runs, panels, title, 16)


def deadlock_rate(runs: pd.DataFrame) -> Figure:
    """Share of deadlocked episodes and of deadlocked runs against n_segments.

    A panel that would be zero everywhere says "none" instead; the runs' panel is left out when
    no run deadlocked, and the title says so.
    """
    panels = [("deadlock_rate", "mean", "share of episodes deadlocked")]
    # Two lines: the panels are narrow, and one line ran into a legend beside them.
    title = "Learning deadlocks against the number of segments\n(95% CI)"
    if runs["deadlocked"].any():
        panels.append(("deadlocked", "share", "share of runs deadlocked"))
    else:
        title += "; no run deadlocked"
    return _panels(runs, panels, title, 5.5 * len(panels), none="none deadlocked")


def behaviour(runs: pd.DataFrame) -> Figure:
    """Tip-path straightness and root rotation per successful episode, Q-learning vs λ variants."""
    panels = [
        ("straightness", "mean", "path length / straight distance"),
        ("root_rotation_per_step", "mean", "root rotation per step (°)"),
    ]
    title = "Behaviour in successful final-window episodes (95% CI)"
    return _panels(runs[runs["algorithm"].str.startswith("rtd-")], panels, title, 11)


def matched_controls(runs: pd.DataFrame) -> Figure:
    """Each coordinating learner minus its matched control, against n_segments, per task.

    Left: the difference in final-window success; right: in the area under the success curve
    (how fast success came). Mean difference with its 95% Welch interval over seeds; above 0
    the learner with messages is better. The verdicts' tests are in the tables.
    """
    learners = variants.with_learners(runs)
    tasks = sorted(learners["task"].unique())
    figure = Figure(figsize=(12, 3.6 * len(tasks)), layout="constrained")
    axes = figure.subplots(len(tasks), 2, squeeze=False)
    names = set(learners["learner"])
    pairs = sorted(
        {
            (a, b)
            for a, b, m in zip(
                learners["learner"], learners["control"], learners["messages"], strict=True
            )
            if m and b in names
        }
    )
    for row, task in zip(axes, tasks, strict=True):
        mine = learners[learners["task"] == task]
        for ax, column, label in (
            (row[0], "success_rate", "success − control's"),
            (row[1], "success_area", "area under success curve − control's"),
        ):
            for learner, control in pairs:
                points = []
                for n, cell in mine.groupby("n_segments"):
                    a = cell.loc[cell["learner"] == learner, column]
                    b = cell.loc[cell["learner"] == control, column]
                    if len(a) < 2 or len(b) < 2:
                        continue
                    points.append((n, *_difference(a, b)))
                if not points:
                    continue
                data = np.array(points, dtype=float)
                style = {**_style(learner), "markersize": 3.5}
                ax.errorbar(
                    data[:, 0], data[:, 1],
                    yerr=[data[:, 1] - data[:, 2], data[:, 3] - data[:, 1]],
                    capsize=2, label=f"{learner} vs {control}",
                    **style,
                )  # fmt: skip
            ax.axhline(0.0, color="grey", linewidth=0.8)
            ax.xaxis.get_major_locator().set_params(integer=True)
            ax.set_xlabel("n_segments")
            ax.set_ylabel(label)
            ax.set_title(task, fontsize=9)
    handles, labels = _legend_entries(axes.flat)
    if handles:
        figure.legend(handles, labels, loc="outside lower center", fontsize=8, ncols=2)
    figure.suptitle("Messages against none: each coordinating learner minus its matched control")
    return figure


def _difference(a: pd.Series, b: pd.Series) -> tuple[float, float, float]:
    """Mean of ``a`` − mean of ``b`` and its 95% Welch t interval."""
    diff = float(a.mean() - b.mean())
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    se = float(np.sqrt(va + vb))
    if se == 0.0:
        return (diff, diff, diff)
    dof = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    half = float(stats.t.ppf(0.975, dof) * se)
    return (diff, diff - half, diff + half)


def convergence_curves(runs: pd.DataFrame) -> Figure:
    """Kaplan–Meier curves: the share of runs converged by each episode, per learner.

    One panel per task at its smallest and largest n_segments; censored runs (never converged)
    leave the curve below 1 (:func:`mesa_rtd_batch.analysis.km_curve`).
    """
    runs = runs if "variant" in runs else with_variants(runs, runs)
    tasks = _tasks(runs)
    sizes = sorted(runs["n_segments"].unique())
    shown = sorted({sizes[0], sizes[-1]})
    figure = Figure(figsize=(5.5 * len(shown), 3.6 * len(tasks)), layout="constrained")
    axes = figure.subplots(len(tasks), len(shown), squeeze=False, sharey=True)
    for row, task in zip(axes, tasks, strict=True):
        for ax, n in zip(row, shown, strict=True):
            cell = runs[(runs["n_segments"] == n) & (runs["task"] == task)]
            for variant, group in cell.groupby("variant"):
                times, share = km_curve(group["convergence_episode"], group["converged"])
                ax.step(
                    times, share, where="post", label=str(variant),
                    **_style(str(variant), marker=False),
                )  # fmt: skip
            where = f"{task}, " if task else ""
            ax.set_title(f"{where}{n} segments", fontsize=9)
            ax.set_xlabel("episode")
            ax.set_ylim(-0.02, 1.02)
        row[0].set_ylabel("share of runs converged (Kaplan–Meier)")
    handles, labels = _legend_entries(axes.flat)
    if handles:
        figure.legend(handles, labels, loc="outside right upper", fontsize=8)
    figure.suptitle("Kaplan–Meier: share of runs converged (never: censored)", x=0.35)
    return figure


def make_figures(frame: pd.DataFrame, runs: pd.DataFrame) -> dict[str, Figure]:
    """Every figure of a sweep, by file name (without suffix), drawn but not written."""
    per_run = per_run_figures(runs)  # sets the sweep's learners (_LEARNERS) first
    return {"fig8_rtd_error": rtd_error_per_episode(with_variants(frame, runs)), **per_run}


#: The figures :func:`redraw` cannot make: they need every episode's row, not each run's.
EPISODE_FIGURES = ("fig8_rtd_error",)


def per_run_figures(runs: pd.DataFrame) -> dict[str, Figure]:
    """The figures of :func:`make_figures` that one row per run suffices for, by file name."""
    plain = runs
    runs = with_variants(runs, runs)
    _LEARNERS[:] = sorted(map(str, runs["variant"].unique()))
    figures = {
        "success_convergence": success_and_convergence(runs),
        "deadlock": deadlock_rate(runs),
        "behaviour": behaviour(runs),
    }
    if "success_area" in runs and "convergence_episode" in runs:
        figures["convergence_km"] = convergence_curves(runs)
        if variants.applies(plain):
            figures["matched_controls"] = matched_controls(plain)
    return figures


def redraw(study: Path) -> list[Path]:
    """Redraw a study's figures from its stored ``runs.csv``, where its sweep is not at hand.

    Every figure but :data:`EPISODE_FIGURES` (left as they are); those of issue 16's long
    arms too where the study holds them.

    Returns:
        The files written.
    """
    from mesa_rtd_batch import long_arms

    study = Path(study)
    runs = pd.read_csv(study / "runs.csv")
    figures = per_run_figures(runs)
    if long_arms.applies(runs):
        figures["long_arms"] = long_arms.figure(runs)
    return save_figures(figures, study)


def save_figures(figures: dict[str, Figure], out: Path) -> list[Path]:
    """Write ``figures`` (from :func:`make_figures`) into ``out``; returns the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return [path for name, figure in figures.items() for path in _save(figure, out, name)]


def write_figures(frame: pd.DataFrame, runs: pd.DataFrame, out: Path) -> list[Path]:
    """Every figure into ``out``; returns the files written."""
    return save_figures(make_figures(frame, runs), out)
