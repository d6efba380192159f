"""The task-variant study: whether coordination matters, and whether RTD beats its own rule.

Holds the tables of the task-variants study (``batch/variants.toml``), rebuilt for issue 24,
computed from :func:`per_run <mesa_rtd_batch.analysis.per_run>`'s one row per run:

* :func:`comparisons` — per task variant and arm size, every learner that exchanges messages
  (``MultiJointRobot.exchanges_messages``, read from the wiring: RTD whose feedback travels,
  JAL) against its *matched control*
  (:func:`control_of`: the same rule, bootstrap, state and schedules without messages), on two
  questions side by side: does it **end better** (final-window success, one-sided
  Mann–Whitney U) and does it **get there faster** (episodes to convergence, censored:
  Kaplan–Meier medians and the one-sided log-rank test, ``scipy.stats``), with the area under
  the success curve beside them and the ``random`` floor in every row.
* :func:`coordination` — per cell, the verdicts over every coordinating learner (RTD and JAL).
* :func:`rtd_against_no_messages` — the same over the RTD learners alone.
* :func:`rtd_against_cooperative` — the best RTD learner against the best cooperative
  independent learner (:data:`COOPERATIVE`), where the sweep holds them.
* :func:`markdown` and :func:`verdicts` — all, with a verdict per task.

A comparison is *uninformative* for a measure where both learners sit at its ceiling or floor
(:func:`informative`), and is then neither counted as a difference nor as none. Testing k
candidates in a cell and keeping the best favours it, so each p is multiplied by the number of
candidates of its cell (Bonferroni).

A task variant is one value of every swept parameter except :data:`LEARNER_PARAMETERS`, which
belong to the learner (``rtd-q max_influence_distance=1`` is plain RTD, eq. 4–5).
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import math
from collections.abc import Callable
from typing import Any

import pandas as pd
from scipy import stats

from mesa_rtd.wirings import find_algorithm
from mesa_rtd_batch.analysis import (
    faster_p,
    format_estimate,
    format_median,
    km_median,
    mean_ci,
    swept_parameters,
)
from mesa_rtd_batch.protocol import DEFAULT_MODEL, load_model
from mesa_rtd_models.mjr import MultiJointRobot

#: Independent learners with a cooperative rule: they exchange no messages, but their updates
#: are built for agents that share a reward.
COOPERATIVE = ("hysteretic-q", "lenient-q", "distributed-q", "difference-rewards")
#: The significance level of every verdict.
LEVEL = 0.05
#: Mean final success at or above which a learner is at the measure's ceiling.
CEILING = 0.95
#: A learner within this of the ``random`` floor's mean success is at the floor.
FLOOR_MARGIN = 0.05
#: Parameters that belong to the learner, not the task: how far feedback travels, what it
#: carries, who hears the environment, which state its feedback bootstraps on, the modules,
#: what a segment observes.
LEARNER_PARAMETERS = (
    "max_influence_distance",
    "feedback_reward",
    "environment_feedback",
    "bootstrap",
    "module_size",
    "module_decay",
    "state_encoder",
)
#: Learner parameters that change nothing for a learner that sends no messages.
_MESSAGE_PARAMETERS = ("max_influence_distance", "feedback_reward", "environment_feedback")
_DEFAULTS = {
    name: inspect.signature(load_model(DEFAULT_MODEL)).parameters[name].default
    for name in LEARNER_PARAMETERS
}
#: Model parameters the wiring (and so exchanges_messages) depends on.
_WIRING = ("max_influence_distance", "module_size", "module_decay")
#: Learner parameters a matched control keeps (:func:`control_of`).
_CONTROL_PARAMETERS = ("bootstrap", "module_size", "module_decay", "state_encoder")


def _value(value: Any) -> Any:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value.item() if hasattr(value, "item") else value


@functools.cache
def _exchanges(algorithm: str, n_segments: int, wiring: tuple[Any, ...]) -> bool:
    params = dict(zip(_WIRING, wiring, strict=True))
    return MultiJointRobot(n_segments=n_segments, algorithm=algorithm, **params).exchanges_messages


def exchanges_messages(row: pd.Series | dict[str, Any]) -> bool:
    """Whether the run of ``row`` (a per-run row) exchanges messages, read from its wiring.

    :attr:`MultiJointRobot.exchanges_messages` of a model with the row's algorithm,
    ``n_segments`` and wiring parameters; an algorithm neither built in nor registered counts as
    sending none.
    """
    algorithm = str(row["algorithm"])
    if find_algorithm(algorithm) is None:
        return False
    wiring = tuple(_value(row[name]) if name in row else None for name in _WIRING)
    return _exchanges(algorithm, int(row["n_segments"]), wiring)


def _sends_messages(algorithm: str) -> bool:
    """Whether an algorithm's family can send messages at all (its learner parameters matter)."""
    spec = find_algorithm(algorithm)
    return spec is not None and spec.wiring.chain_feedback


def is_default(name: str, value: Any) -> bool:
    """Whether ``value`` is the model's default of the learner parameter ``name``."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return _DEFAULTS[name] is None
    if name == "state_encoder" and value == "link-orientation":
        return True  # the model's None
    return value == _DEFAULTS[name]


def shown_value(value: Any) -> str:
    """A learner parameter's value as labels spell it (1.0 from Parquet as 1)."""
    return f"{int(value)}" if isinstance(value, float) and value.is_integer() else f"{value}"


def with_learners(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with ``learner``, ``task``, ``messages`` and ``control`` columns.

    A learner is an algorithm and its non-default :data:`LEARNER_PARAMETERS`
    (``rtd-q max_influence_distance=1``). An algorithm that cannot send messages given a
    parameter that only messages use (``independent-q environment_feedback=every-agent``) is a
    copy of its run without it, and is left out. ``messages`` is :func:`exchanges_messages`;
    ``control`` the label of the learner's matched control (:func:`control_of`), empty for a
    learner that exchanges none.
    """
    learner_parameters = [p for p in LEARNER_PARAMETERS if p in runs]
    tasks = [p for p in swept_parameters(runs) if p not in LEARNER_PARAMETERS]
    runs = runs.copy()
    suffix = pd.Series("", index=runs.index)
    message_suffix = pd.Series("", index=runs.index)
    for name in learner_parameters:
        other = ~runs[name].map(lambda v, name=name: is_default(name, v))
        text = runs.loc[other, name].map(lambda v, name=name: f" {name}={shown_value(v)}")
        suffix[other] += text
        if name in _MESSAGE_PARAMETERS:
            message_suffix[other] += text
    sends = runs["algorithm"].map(_sends_messages)
    keep = sends | (message_suffix == "")
    runs, suffix = runs[keep].copy(), suffix[keep]
    runs["learner"] = runs["algorithm"].astype(str) + suffix
    if "messages" in runs:  # classified by the caller's own model (the games' players)
        runs["messages"] = runs["messages"].astype(bool)
    else:
        wiring = ["algorithm", "n_segments", *(name for name in _WIRING if name in runs)]
        runs["messages"] = _per_distinct(
            runs, wiring, lambda rows: [exchanges_messages(row) for _, row in rows.iterrows()]
        )
    own = ["algorithm", "messages", *(name for name in _CONTROL_PARAMETERS if name in runs)]
    runs["control"] = _per_distinct(
        runs,
        own,
        lambda rows: [control_of(row) if row["messages"] else "" for _, row in rows.iterrows()],
    )
    if tasks:
        runs["task"] = _per_distinct(
            runs,
            tasks,
            lambda rows: rows.apply(
                lambda row: ", ".join(f"{name}={row[name]}" for name in tasks), axis=1
            ).tolist(),
        )
    else:
        runs["task"] = "the sweep's task"
    return runs


def _per_distinct(
    runs: pd.DataFrame, columns: list[str], label: Callable[[pd.DataFrame], list[Any]]
) -> list[Any]:
    """``label(runs[columns])``, computed once per distinct row of those columns.

    A sweep's 31,200 runs hold a few hundred distinct learners and tasks; labelling every run
    row by row took most of the report's tables. ``label`` gets the distinct rows with the
    columns' own dtypes, so each row reads as it would in the whole frame.
    """
    part = runs[columns]
    distinct = part.drop_duplicates()
    # Groups numbered in order of first appearance, as drop_duplicates keeps them; None and
    # NaN are a group of their own, as they are one distinct value.
    codes = part.groupby(columns, sort=False, dropna=False).ngroup().to_numpy()
    labels = label(distinct)
    return [labels[code] for code in codes]


def control_of(row: pd.Series | dict[str, Any]) -> str:
    """The label of a coordinating learner's matched control: itself without messages.

    An RTD rule's control is the same algorithm with ``max_influence_distance=0`` and the same
    bootstrap, state encoder and module parameters (``feedback_reward`` and
    ``environment_feedback`` mean nothing without messages, and take their defaults); JAL's is
    ``independent-q`` (the same Q-learning rule, each segment alone) with the same bootstrap
    and state encoder. Schedules and the other parameters are the task's, shared by both.
    """
    spec = find_algorithm(str(row["algorithm"]))
    kept = [
        f" {name}={shown_value(row[name])}"
        for name in _CONTROL_PARAMETERS
        if name in row and not is_default(name, row[name])
    ]
    if spec is not None and spec.wiring.joint:
        return "independent-q" + "".join(kept)
    return f"{row['algorithm']} max_influence_distance=0" + "".join(kept)


#: How the tables are read, for the report.
METHOD = (
    "A task variant is one value of each swept parameter but the learner's own "
    "(`max_influence_distance`, `feedback_reward`, `environment_feedback`, `bootstrap`, "
    "`state_encoder`); a learner is named by its non-default learner parameters. Whether a "
    "learner exchanges messages is read from its wiring (`MultiJointRobot.exchanges_messages`), "
    "not its name: an RTD rule with `max_influence_distance=0` sends none. Every learner that "
    "exchanges messages is compared with its **matched control**, the same rule, bootstrap, "
    "state and schedules without messages (an RTD rule with `max_influence_distance=0`; "
    "`independent-q` for JAL), on two questions side by side. **Ends better**: final-window "
    "success, one-sided Mann–Whitney U over seeds. **Gets there faster**: episodes to "
    "convergence, a censored time to an event: Kaplan–Meier median [95% CI] and runs "
    "converged, one-sided log-rank test (scipy.stats); the area under the success curve (share "
    "of all episodes that succeeded) beside it. Each p is multiplied by the number of "
    "candidates tested in its cell (Bonferroni); a verdict needs p < 0.05 in the right "
    "direction. A comparison where both learners sit at the ceiling (mean success ≥ "
    f"{CEILING}) or the floor (within {FLOOR_MARGIN} of the `random` floor's success) of "
    "success, or where neither converges (or both at episode 1), is **uninformative** for "
    "that measure (`n/i`), counted neither as a difference nor as none. Success is mean [95% "
    "t-interval] over seeds; the `random` floor is in every row."
)


def applies(runs: pd.DataFrame) -> bool:
    """Whether the sweep holds the study: the floor and a coordinating learner with its control."""
    if "random" not in set(runs["algorithm"]):
        return False
    learners = with_learners(runs)
    names = set(learners["learner"])
    return bool((learners["messages"] & learners["control"].isin(names)).any())


def tasks(runs: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The runs of each task variant with the paper's rule (no influence-distance limit)."""
    learners = with_learners(runs)
    paper_rule = learners[learners["learner"] == learners["algorithm"]]
    return {task: runs.loc[group.index] for task, group in paper_rule.groupby("task", sort=True)}


def _greater(a: pd.Series, b: pd.Series) -> float:
    """One-sided Mann–Whitney p-value for "a tends to be larger than b"."""
    if a.empty or b.empty:
        return math.nan
    if a.nunique() == 1 and b.nunique() == 1 and a.iloc[0] == b.iloc[0]:
        return 1.0  # every run equal: no evidence either way (scipy would give NaN)
    return float(stats.mannwhitneyu(a, b, alternative="greater").pvalue)


def _cell(values: pd.Series) -> str:
    return format_estimate(mean_ci(values, 0.0, 1.0)) if len(values) else "–"


def informative(mine: pd.DataFrame, theirs: pd.DataFrame, floor: float) -> tuple[bool, bool]:
    """Whether a comparison says anything about (success, speed).

    Success: not if both means are at or above :data:`CEILING`, nor if both are within
    :data:`FLOOR_MARGIN` of the ``random`` floor's mean ``floor``. Speed: not if neither
    learner converged in any run, nor if every run of both converged at episode 1.
    """
    a, b = mine["success_rate"].mean(), theirs["success_rate"].mean()
    ceiling = a >= CEILING and b >= CEILING
    at_floor = a <= floor + FLOOR_MARGIN and b <= floor + FLOOR_MARGIN
    never = not mine["converged"].any() and not theirs["converged"].any()
    first = (mine["convergence_episode"] == 1).all() and (theirs["convergence_episode"] == 1).all()
    return not (ceiling or at_floor), not (never or first)


def _km(frame: pd.DataFrame) -> str:
    median = format_median(km_median(frame["convergence_episode"], frame["converged"]))
    return f"{median} ({int(frame['converged'].sum())}/{len(frame)})"


#: The last :func:`comparisons` computed, under its runs' fingerprint (:func:`_fingerprint`).
_LAST_COMPARISONS: dict[bytes, pd.DataFrame] = {}


def _fingerprint(runs: pd.DataFrame) -> bytes:
    """A digest of ``runs``: its columns, dtypes, index and every value."""
    digest = hashlib.blake2b(digest_size=32)
    digest.update(repr((list(runs.columns), [str(t) for t in runs.dtypes])).encode())
    digest.update(pd.util.hash_pandas_object(runs, index=True).to_numpy().tobytes())
    return digest.digest()


def comparisons(runs: pd.DataFrame) -> pd.DataFrame:
    """Every coordinating learner against its matched control, per task and n_segments.

    A report asks for the comparisons of the same runs once per table, verdict and figure;
    the last runs' are kept, under a digest of their contents, and a copy of them returned.

    Args:
        runs: :func:`mesa_rtd_batch.analysis.per_run`'s table of a sweep.

    Returns:
        One row per task × n_segments × coordinating learner whose control the sweep holds:
        both learners' success, Kaplan–Meier median episodes to convergence [95% CI] (runs
        converged) and area under the success curve, the raw and Bonferroni-adjusted one-sided
        p-values (``k`` candidates in the cell), whether each measure is informative, the
        verdicts ``ends better`` and ``faster`` (``None`` where uninformative), whether the
        learner is an RTD rule, and the ``random`` floor's success.
    """
    key = _fingerprint(runs)
    if key not in _LAST_COMPARISONS:
        _LAST_COMPARISONS.clear()
        _LAST_COMPARISONS[key] = _comparisons(runs)
    return _LAST_COMPARISONS[key].copy()


def _comparisons(runs: pd.DataFrame) -> pd.DataFrame:
    runs = with_learners(runs)
    rows = []
    for (task, n), group in runs.groupby(["task", "n_segments"], sort=True):
        present = set(group["learner"])
        candidates = sorted(
            {
                (learner, control)
                for learner, control, messages in zip(
                    group["learner"], group["control"], group["messages"], strict=True
                )
                if messages and control in present
            }
        )
        random = group[group["learner"] == "random"]
        floor = float(random["success_rate"].mean()) if len(random) else 0.0
        for learner, control in candidates:
            mine = group[group["learner"] == learner]
            theirs = group[group["learner"] == control]
            k = len(candidates)
            ok_success, ok_speed = informative(mine, theirs, floor)
            p_end = _greater(mine["success_rate"], theirs["success_rate"])
            p_fast = faster_p(
                mine["convergence_episode"], mine["converged"], theirs["convergence_episode"],
                theirs["converged"],
            )  # fmt: skip
            adj_end, adj_fast = min(1.0, p_end * k), min(1.0, p_fast * k)
            better = mine["success_rate"].mean() > theirs["success_rate"].mean()
            rows.append(
                {
                    "task": task,
                    "n_segments": n,
                    "learner": learner,
                    "control": control,
                    "rtd": _sends_messages(str(mine["algorithm"].iloc[0])),
                    "k": k,
                    "success": _cell(mine["success_rate"]),
                    "control success": _cell(theirs["success_rate"]),
                    "p end": p_end,
                    "p end (×k)": adj_end,
                    "higher": bool(better),
                    "success informative": ok_success,
                    "ends better": (adj_end < LEVEL and better) if ok_success else None,
                    "episodes to convergence": _km(mine),
                    "control episodes to convergence": _km(theirs),
                    "p fast": p_fast,
                    "p fast (×k)": adj_fast,
                    "speed informative": ok_speed,
                    "faster": (adj_fast < LEVEL) if ok_speed else None,
                    "success area": _cell(mine["success_area"]),
                    "control success area": _cell(theirs["success_area"]),
                    "random success": _cell(random["success_rate"]),
                }
            )
    return pd.DataFrame(rows)


def _verdict_cells(frame: pd.DataFrame) -> pd.DataFrame:
    """Per task and n_segments: whether any candidate ends better, and whether any is faster.

    ``True``/``False``, or ``None`` where every candidate's comparison was uninformative; the
    candidate with the smallest adjusted p of each measure is named, with its control.
    """
    rows = []
    for (task, n), group in frame.groupby(["task", "n_segments"], sort=True):
        row = {"task": task, "n_segments": n}
        for measure, p, flag in (
            ("ends better", "p end (×k)", "success informative"),
            ("faster", "p fast (×k)", "speed informative"),
        ):
            usable = group[group[flag]]
            if usable.empty:
                row[measure] = None
                best = group.sort_values(p).iloc[0]
            else:
                row[measure] = bool(usable[measure].astype(bool).any())
                best = usable.sort_values(p).iloc[0]
            row[f"{measure}: learner"] = best["learner"]
            row[f"{measure}: control"] = best["control"]
            row[f"{measure}: p (×k)"] = best[p]
            if measure == "ends better":
                row["ends better: numbers"] = f"{best['success']} vs {best['control success']}"
            else:
                row["faster: numbers"] = (
                    f"{best['episodes to convergence']} vs "
                    f"{best['control episodes to convergence']}"
                )
        row["random success"] = group["random success"].iloc[0]
        rows.append(row)
    return pd.DataFrame(rows)


_VERDICT_COLUMNS = ("task", "n_segments", "ends better", "faster")


def coordination(runs: pd.DataFrame) -> pd.DataFrame:
    """Per task and n_segments: whether any coordinating learner (RTD, JAL) beats its control."""
    frame = comparisons(runs)
    return _verdict_cells(frame) if len(frame) else pd.DataFrame(columns=list(_VERDICT_COLUMNS))


def rtd_against_no_messages(runs: pd.DataFrame) -> pd.DataFrame:
    """Per task and n_segments: whether any RTD learner beats its own rule without messages."""
    frame = comparisons(runs)
    if frame.empty or not frame["rtd"].any():
        return pd.DataFrame(columns=list(_VERDICT_COLUMNS))
    rtd = frame[frame["rtd"]].copy()
    # The candidates are the RTD learners only: k counts them alone.
    for (_task, _n), group in rtd.groupby(["task", "n_segments"]):
        k = len(group)
        rtd.loc[group.index, "k"] = k
        rtd.loc[group.index, "p end (×k)"] = (group["p end"] * k).clip(upper=1.0)
        rtd.loc[group.index, "p fast (×k)"] = (group["p fast"] * k).clip(upper=1.0)
    rtd["ends better"] = [
        (p < LEVEL and b) if ok else None
        for p, b, ok in zip(
            rtd["p end (×k)"], rtd["higher"], rtd["success informative"], strict=True
        )
    ]
    rtd["faster"] = [
        (p < LEVEL) if ok else None
        for p, ok in zip(rtd["p fast (×k)"], rtd["speed informative"], strict=True)
    ]
    return _verdict_cells(rtd)


def _best(group: pd.DataFrame, learners: list[str]) -> str | None:
    """The learner with the highest mean success (fewer final steps breaks a tie)."""
    scores = [
        (
            group.loc[group["learner"] == name, "success_rate"].mean(),
            -group.loc[group["learner"] == name, "final_steps"].mean(),
            name,
        )
        for name in learners
        if (group["learner"] == name).any()
    ]
    return max(scores)[2] if scores else None


def rtd_against_cooperative(runs: pd.DataFrame) -> pd.DataFrame:
    """Per task and n_segments: the best RTD learner against the best cooperative baseline.

    Both picked by mean success; ends better (Mann–Whitney) and faster (log-rank), each p
    multiplied by the number of RTD candidates. Empty if the sweep holds none of
    :data:`COOPERATIVE`.
    """
    runs = with_learners(runs)
    rtd = sorted(
        set(runs.loc[runs["messages"] & runs["algorithm"].map(_sends_messages), "learner"])
    )
    rows = []
    for (task, n), group in runs.groupby(["task", "n_segments"], sort=True):
        best = _best(group, rtd)
        other = _best(group, list(COOPERATIVE))
        if best is None or other is None:
            continue
        mine, theirs = group[group["learner"] == best], group[group["learner"] == other]
        random = group[group["learner"] == "random"]
        floor = float(random["success_rate"].mean()) if len(random) else 0.0
        ok_success, ok_speed = informative(mine, theirs, floor)
        p_end = min(1.0, _greater(mine["success_rate"], theirs["success_rate"]) * len(rtd))
        p_fast = faster_p(
            mine["convergence_episode"], mine["converged"], theirs["convergence_episode"],
            theirs["converged"],
        )  # fmt: skip
        p_fast = min(1.0, p_fast * len(rtd))
        better = mine["success_rate"].mean() > theirs["success_rate"].mean()
        rows.append(
            {
                "task": task,
                "n_segments": n,
                "best RTD": best,
                "its success": _cell(mine["success_rate"]),
                "best cooperative": other,
                "their success": _cell(theirs["success_rate"]),
                "p end (×k)": p_end,
                "ends better": (p_end < LEVEL and better) if ok_success else None,
                "its episodes to convergence": _km(mine),
                "theirs": _km(theirs),
                "p fast (×k)": p_fast,
                "faster": (p_fast < LEVEL) if ok_speed else None,
            }
        )
    return pd.DataFrame(rows)


def _sizes(frame: pd.DataFrame, column: str) -> str:
    """``n`` where ``column`` is true, and how many cells were uninformative."""
    if frame.empty:
        return "–"
    yes = frame.loc[frame[column].map(lambda v: v is True), "n_segments"].tolist()
    unknown = int(frame[column].map(lambda v: v is None).sum())
    text = ", ".join(map(str, yes)) if yes else "none"
    return text + (f" ({unknown} of {len(frame)} n/i)" if unknown else "")


def verdicts(runs: pd.DataFrame) -> pd.DataFrame:
    """Per task: where coordination and RTD end better and get there faster (the summary)."""
    matters = coordination(runs)
    rtd = rtd_against_no_messages(runs)
    rows = []
    for task, group in matters.groupby("task", sort=True):
        mine = rtd[rtd["task"] == task] if len(rtd) else rtd
        rows.append(
            {
                "task": task,
                "coordination ends better at n =": _sizes(group, "ends better"),
                "coordination gets there faster at n =": _sizes(group, "faster"),
                "RTD ends better than its control at n =": _sizes(mine, "ends better"),
                "RTD gets there faster than its control at n =": _sizes(mine, "faster"),
            }
        )
    return pd.DataFrame(rows)


def _shown(frame: pd.DataFrame) -> pd.DataFrame:
    frame = frame.copy()
    for column in frame.columns:
        if column.startswith("p ") or column.endswith("p (×k)"):
            frame[column] = frame[column].map(lambda p: f"{p:.2g}")
        elif column in ("ends better", "faster"):
            frame[column] = frame[column].map(
                lambda v: "n/i" if v is None else "**yes**" if v else "no"
            )
    return frame


#: The per-cell tables of the study, each written beside the report as a file of this name.
CELL_FILES = {
    "coordination": "coordination.csv",
    "own rule": "rtd_vs_own_rule.csv",
    "cooperative": "rtd_vs_cooperative.csv",
}


def _cell_text(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with its verdicts spelt ``yes``/``no``/``n/i`` (as the tables show them)."""
    frame = frame.copy()
    for column in ("ends better", "faster"):
        if column in frame:
            frame[column] = frame[column].map(
                lambda v: "n/i" if v is None else "yes" if v else "no"
            )
    return frame


def _cell_tables(runs: pd.DataFrame) -> dict[str, pd.DataFrame]:
    return {
        "coordination": coordination(runs),
        "own rule": rtd_against_no_messages(runs),
        "cooperative": rtd_against_cooperative(runs),
    }


def tables(runs: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The study's files beside the report: every comparison and each per-cell table, by name."""
    files = {"comparisons.csv": comparisons(runs)}
    for key, frame in _cell_tables(runs).items():
        if len(frame):
            files[CELL_FILES[key]] = _cell_text(frame)
    return files


def _decisive(
    frame: pd.DataFrame, table_of: Callable[[pd.DataFrame], str],
    link: Callable[[str], str] | None, key: str,
) -> list[str]:  # fmt: skip
    """The cells of ``frame`` where either verdict is yes, and where the others are.

    Without ``link`` (no file beside to hold the rest), every cell.
    """
    if link is None:
        return [table_of(_shown(frame))]
    yes = frame["ends better"].map(lambda v: v is True) | frame["faster"].map(lambda v: v is True)
    unknown = frame["ends better"].map(lambda v: v is None) & frame["faster"].map(
        lambda v: v is None
    )
    counts = (
        f"Yes in {int(yes.sum())} of {len(frame)} cells (either measure); no in "
        f"{int((~yes & ~unknown).sum())}; uninformative for both measures in "
        f"{int(unknown.sum())}. Every cell, with its learner, control, p and numbers: "
        f"{link(CELL_FILES[key])}."
    )
    if not yes.any():
        return [counts]
    return [counts, "", table_of(_shown(frame[yes]))]


def markdown(
    runs: pd.DataFrame,
    table_of: Callable[[pd.DataFrame], str],
    link: Callable[[str], str] | None = None,
) -> str:
    """The study as markdown: a verdict per task, then the cells where a verdict is yes.

    Args:
        runs: The study's runs (:func:`mesa_rtd_batch.analysis.per_run`).
        table_of: Renders a table as markdown.
        link: Renders a link to a file beside the report (:data:`CELL_FILES`,
            ``comparisons.csv``, written from :func:`tables`), which holds every cell of each
            table; without it (no files beside), every cell is shown.
    """
    cells = _cell_tables(runs)
    sections = [
        table_of(verdicts(runs)),
        "",
        "`n/i`: every comparison of the cell uninformative for that measure (both learners at "
        "the ceiling or the floor)."
        + (
            " Every comparison of every cell, each coordinating learner against its matched "
            f"control, is in {link('comparisons.csv')}."
            if link is not None
            else ""
        ),
        "",
        "### Does coordination matter? Each coordinating learner against its matched control",
        "",
        "Per cell, the candidate with the smallest adjusted p for each measure, and its "
        "control" + ("; shown where either verdict is yes." if link is not None else "."),
        "",
        *_decisive(cells["coordination"], table_of, link, "coordination"),
    ]
    if len(cells["own rule"]):
        sections += [
            "",
            "### Does RTD beat its own rule without messages?",
            "",
            *_decisive(cells["own rule"], table_of, link, "own rule"),
        ]
    if len(cells["cooperative"]):
        sections += [
            "",
            "### Does RTD beat the cooperative baselines?",
            "",
            *_decisive(cells["cooperative"], table_of, link, "cooperative"),
        ]
    return "\n".join(sections)
