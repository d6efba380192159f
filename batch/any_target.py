"""The any-target study: learn on random targets, then reach held-out ones greedily.

Every learner trains on the compiled engine (:func:`mesa_rtd_models.mjr.engine.run_compiled`) with
``target="random"`` and the ``target-relative`` state, the same task for all of them
(:data:`TASK`). The targets are truly held out (issue 24): each seed splits the arm's reachable
cells (:func:`target_split`) into training cells, from which every training episode's target is
drawn (``target_cells``), and a disjoint set of held-out cells, never a training target. At each
checkpoint greedy episodes from the engine's final Q-tables run on the held-out cells, and as
many on training cells (the in-sample success beside it), on the engine too
(:func:`~mesa_rtd_models.mjr.engine.evaluate_compiled`, whose frames equal
:meth:`MultiJointRobot.evaluate <mesa_rtd_models.mjr.model.MultiJointRobot.evaluate>`'s for a
Mesa model holding those tables: :func:`install_tables` loads them into one). The tables equal
the Mesa model's own bit for bit (the engine's contract), so the figures do not depend on which
of the two trained or evaluated the policy; the tests check that too.

A checkpoint is a run of its own: the engine trains from the first episode only, and the run
with ``max_episodes=k`` is the first ``k`` episodes of any longer run of the same seed. So
intermediate checkpoints cost training time; they are taken only at the sizes in
``checkpoint_segments`` (the learning curve), the other sizes only at the last one.

Holds :func:`run_study` (the tidy frame), :func:`markdown_section` and :func:`figure` (its
report), and the helpers :func:`install_tables` and :func:`trained_model`.
"""

from __future__ import annotations

import argparse
import math
import os
import shlex
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from mesa_rtd.validation import check_int
from mesa_rtd.values import DenseQTable, SparseQTable
from mesa_rtd_batch import palette, sections
from mesa_rtd_batch.analysis import mean_ci
from mesa_rtd_batch.executors import LocalProcesses
from mesa_rtd_batch.store import atomic_write
from mesa_rtd_models.mjr import MultiJointRobot
from mesa_rtd_models.mjr.engine import JointTable, evaluate_compiled, run_compiled
from mesa_rtd_models.mjr.physics import N_ACTIONS

#: The task every learner gets, the same for all ("do not tune per algorithm").
#: Chosen in a pilot at n = 4 (3 seeds, 5,000 episodes, 100 held-out targets; see the module's
#: report): the distance reward is the only one with which anything learns in 5,000 episodes
#: (sparse and step-cost: every learner ≤ 0.09 held-out, the random floor 0.06); ε = 0.05
#: raised every greedy figure over 0.1; cells of half a segment keep the needed precision the
#: same at every n (today's 20 cells per side are 0.45 segment at n = 4, 0.85 at n = 8).
TASK: dict[str, Any] = {
    "target": "random",
    "state_encoder": "target-relative",
    "reward": "distance",
    "cell_size": 0.5,
    "max_episode_steps": 200,
    "epsilon": 0.05,
    "alpha": 0.1,
    "gamma": 0.7,
}
#: The learners of the study: label → parameters (the label is the algorithm, plus any
#: parameter that sets it apart, spelled as :func:`mesa_rtd_batch.figures.with_variants` does).
LEARNERS: dict[str, dict[str, Any]] = {
    "random": {"algorithm": "random"},
    "independent-q": {"algorithm": "independent-q"},
    "local-joint": {"algorithm": "local-joint"},
    "jal": {"algorithm": "jal"},
    "rtd-q max_influence_distance=1": {"algorithm": "rtd-q", "max_influence_distance": 1},
    "rtd-q": {"algorithm": "rtd-q"},
    "rtd-sarsa-lambda": {"algorithm": "rtd-sarsa-lambda"},
    "rtd-watkins-q-lambda": {"algorithm": "rtd-watkins-q-lambda"},
    "rtd-peng-q-lambda": {"algorithm": "rtd-peng-q-lambda"},
}
#: Columns of :func:`run_study`'s frame: ``success`` and ``steps`` on the held-out cells,
#: ``in_sample_success`` and ``in_sample_steps`` on training cells.
COLUMNS = (
    "algorithm", "n_segments", "seed", "episodes_trained", "success", "steps",
    "in_sample_success", "in_sample_steps",
)  # fmt: skip
#: Share of the reachable cells each seed holds out.
HELD_OUT_SHARE = 0.25
#: The split's generator is ``[SPLIT_SEED, seed]``: apart from the training's own draws.
SPLIT_SEED = 24
#: Seeds of the study.
SEEDS = 20
#: Segment counts of the study's curve.
SEGMENTS = (3, 4, 5, 6, 7, 8)
#: The size the study's goal is set at.
GOAL_SEGMENTS = 4
#: The goal: held-out greedy success of at least one learner.
GOAL_SUCCESS = 0.8
#: Most training episodes the goal allows.
EPISODES = 5000
#: Episodes between checkpoints of the learning curve. Each checkpoint is a run of its own from
#: the first episode (the engine returns a run's final tables only), so the curve's k points
#: cost k(k + 1)/2 runs' worth of episodes: every 1,000 episodes, 5 points, 3 times a final run.
CHECKPOINT_EVERY = 1000
#: Held-out greedy episodes per evaluation (one target cell each).
EVALUATION_EPISODES = 100


# ------------------------------------------------------------------------ tables → a model
def install_tables(model: MultiJointRobot, tables: Sequence[Any]) -> None:
    """Load an engine run's final Q-tables (:attr:`.EngineResult.tables`) into ``model``.

    Each learner gets a new value table holding the engine's values (dense arrays copied, JAL's
    written entries set in the engine's order, which is the model's), with no traces and no
    current pair, as between episodes. The current episode starts over, so nothing the old
    tables chose lingers.

    Args:
        model: A model of the parameters the tables were trained with.
        tables: One ``(n_states, 3)`` array per learner, root first, or one
            :class:`~mesa_rtd_models.mjr.engine.JointTable` for ``jal``.

    Raises:
        ValueError: Naming ``tables`` if their number, kind or shape does not fit the model.
    """
    learners = [agent.learner for agent in model.learners]
    tables = list(tables)
    if len(tables) != len(learners):
        raise ValueError(f"tables: {len(tables)} given, the model has {len(learners)} learners")
    new = []
    for index, (table, learner) in enumerate(zip(tables, learners, strict=True)):
        mine = learner.values
        if isinstance(mine, SparseQTable):
            if not isinstance(table, JointTable):
                raise ValueError(f"tables[{index}] must be a JointTable for this joint learner")
            values = SparseQTable(mine.n_actions, mine.initial_value)
            for state, action, value in table.items():
                values.set(state, action, value)
        else:
            shape = (mine.n_states, N_ACTIONS)
            if isinstance(table, JointTable) or np.shape(table) != shape:
                raise ValueError(f"tables[{index}] must be a {shape} array for this learner")
            values = DenseQTable(*shape, mine.initial_value)
            values.array[:] = table
        new.append(values)
    for learner, values in zip(learners, new, strict=True):
        learner.restore(values, {}, None)
    model.restart_episode()


def trained_model(seed: int, **params: Any) -> MultiJointRobot:
    """A Mesa model holding what the compiled engine learned in ``params``' run of ``seed``.

    A non-learning algorithm (``random``) is not trained: it has nothing to learn, and its
    evaluation draws from generators of its own.
    """
    model = MultiJointRobot(rng=seed, **params)
    if model.learns:
        install_tables(model, run_compiled(seed, **params).tables)
    return model


# ------------------------------------------------------------------------------- the split
def target_split(
    n_segments: int, seed: int, task: Mapping[str, Any] | None = None
) -> tuple[tuple[tuple[int, int], ...], tuple[tuple[int, int], ...]]:
    """The seed's training cells and its disjoint held-out cells.

    Every cell the arm's tip can reach except the straight arm's start cell
    (:meth:`~mesa_rtd_models.mjr.world.Arm.reachable`), in a random order drawn from
    ``np.random.default_rng([SPLIT_SEED, seed])``; the first :data:`HELD_OUT_SHARE` of them (at
    least one) are held out, the rest are the training cells.

    Returns:
        ``(training, held_out)``, each a tuple of ``(column, row)`` cells.
    """
    params = dict(TASK if task is None else task)
    params = {k: v for k, v in params.items() if k in ("cell_size", "grid_size")}
    arm = MultiJointRobot(n_segments=n_segments, algorithm="random", rng=0, **params).arm
    start = arm.grid.cell_of(*arm.start_tip)
    side = arm.grid.grid_size
    cells = [
        (c, r)
        for c in range(side)
        for r in range(side)
        if (c, r) != start and arm.reachable((c, r))
    ]
    order = np.random.default_rng([SPLIT_SEED, seed]).permutation(len(cells))
    shuffled = [cells[k] for k in order]
    held = max(1, round(HELD_OUT_SHARE * len(cells)))
    return tuple(shuffled[held:]), tuple(shuffled[:held])


# ------------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class _Job:
    label: str
    params: tuple[tuple[str, Any], ...]
    n_segments: int
    seed: int
    episodes_trained: int
    evaluation_episodes: int

    def cost(self) -> float:
        """A rough guess of the job's time, to start the longest first."""
        slow = 8.0 if "lambda" in self.label else 4.0 if self.label == "jal" else 1.0
        return slow * self.n_segments * self.episodes_trained


def _run_job(job: _Job) -> dict[str, Any]:
    params = dict(job.params) | {"n_segments": job.n_segments, "max_episodes": job.episodes_trained}
    training, held_out = target_split(job.n_segments, job.seed, params)
    params["target_cells"] = training
    model = MultiJointRobot(rng=job.seed, **params)  # checks them, as the engine would
    if model.learns:
        tables = run_compiled(job.seed, **params).tables
    else:  # random: nothing to learn, and its tables are not read
        tables = [np.zeros((model.state_encoder.n_states, N_ACTIONS))] * len(model.learners)
    # The Mesa model's evaluate() of these tables, on the engine (equal frames, tested).
    frame = evaluate_compiled(tables, held_out, job.evaluation_episodes, **params)
    inside = evaluate_compiled(tables, training, job.evaluation_episodes, **params)
    return {
        "algorithm": job.label,
        "n_segments": job.n_segments,
        "seed": job.seed,
        "episodes_trained": job.episodes_trained,
        "success": float(frame["Success"].mean()),
        "steps": float(frame["Steps"].mean()),
        "in_sample_success": float(inside["Success"].mean()),
        "in_sample_steps": float(inside["Steps"].mean()),
    }


def _int_list(name: str, values: Any, low: int) -> list[int]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise TypeError(f"{name} must be a list of integers, got {values!r}")
    values = [check_int(name, value, low=low) for value in values]
    if not values:
        raise ValueError(f"{name} must hold at least one value")
    if len(set(values)) != len(values):
        raise ValueError(f"{name} must not repeat a value, got {values!r}")
    return values


def run_study(
    learners: Mapping[str, Mapping[str, Any]] | None = None,
    n_segments: Sequence[int] = SEGMENTS,
    seeds: int | Sequence[int] = SEEDS,
    episodes: int = EPISODES,
    checkpoint_every: int = CHECKPOINT_EVERY,
    checkpoint_segments: Sequence[int] = (GOAL_SEGMENTS,),
    evaluation_episodes: int = EVALUATION_EPISODES,
    processes: int = 2,
    task: Mapping[str, Any] | None = None,
) -> pd.DataFrame:
    """Train every learner × n_segments × seed on random targets; evaluate on held-out ones.

    Args:
        learners: Label → model parameters (at least ``algorithm``); default :data:`LEARNERS`.
        n_segments: Arm sizes.
        seeds: A count (seeds 0…count − 1) or a list of seeds.
        episodes: Training episodes of the last checkpoint.
        checkpoint_every: Episodes between checkpoints at the sizes in ``checkpoint_segments``.
        checkpoint_segments: Sizes evaluated every ``checkpoint_every`` episodes (a learning
            curve); the others are evaluated after ``episodes`` only. Each must be one of
            ``n_segments``.
        evaluation_episodes: Held-out greedy episodes per evaluation, one target cell each
            (``MultiJointRobot.evaluate``'s fixed seeded set).
        processes: Worker processes (1: in this process). The frame does not depend on it.
        task: Parameters every learner shares; default :data:`TASK`. A learner's own
            parameters win over them.

    Returns:
        One row per (algorithm, n_segments, seed, episodes_trained), in :data:`COLUMNS`:
        ``success`` is the share of held-out episodes that reached their target, ``steps``
        their mean length. Rows are sorted by the learners' order, then by the other keys.

    Raises:
        ValueError: Naming the parameter, for a bad value (the model's checks included: every
            combination is built once before any training starts).
        TypeError: Naming the parameter, for a value of the wrong type.
    """
    learners = dict(LEARNERS if learners is None else learners)
    if not learners:
        raise ValueError("learners must hold at least one learner")
    sizes = _int_list("n_segments", n_segments, low=2)
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        seed_list = list(range(check_int("seeds", seeds, low=1)))
    else:
        seed_list = _int_list("seeds", seeds, low=0)
    episodes = check_int("episodes", episodes, low=1)
    every = check_int("checkpoint_every", checkpoint_every, low=1)
    curve = (
        _int_list("checkpoint_segments", checkpoint_segments, low=2) if checkpoint_segments else []
    )
    missing = sorted(set(curve) - set(sizes))
    if missing:
        raise ValueError(f"checkpoint_segments={missing} must be among n_segments={sizes}")
    evaluation_episodes = check_int("evaluation_episodes", evaluation_episodes, low=1)
    processes = check_int("processes", processes, low=1, high=1024)
    shared = dict(TASK if task is None else task)

    jobs = []
    for label, own in learners.items():
        if not isinstance(own, Mapping) or "algorithm" not in own:
            raise ValueError(f"learners[{label!r}] must be a mapping with an 'algorithm'")
        params = shared | dict(own)
        for n in sizes:
            # Refuse a bad combination now, not halfway through the study.
            cells = target_split(n, 0, params)[0]
            MultiJointRobot(
                rng=0, **params | {"n_segments": n, "max_episodes": episodes, "target_cells": cells}
            )
            stops = range(every, episodes + 1, every) if n in curve else ()
            checkpoints = sorted(set(stops) | {episodes})
            frozen = tuple(sorted(params.items()))
            for seed in seed_list:
                for k in checkpoints:
                    jobs.append(_Job(label, frozen, n, seed, k, evaluation_episodes))
    jobs.sort(key=_Job.cost, reverse=True)
    rows = list(LocalProcesses(processes).map_unordered(_run_job, jobs))
    frame = pd.DataFrame(rows, columns=list(COLUMNS))
    order = {label: k for k, label in enumerate(learners)}
    frame = frame.sort_values(
        ["algorithm", "n_segments", "seed", "episodes_trained"],
        key=lambda column: column.map(order) if column.name == "algorithm" else column,
        ignore_index=True,
    )
    return frame.astype({"n_segments": np.int64, "seed": np.int64, "episodes_trained": np.int64})


# ------------------------------------------------------------------------------ the report
def final_checkpoint(frame: pd.DataFrame) -> pd.DataFrame:
    """The rows of each (algorithm, n_segments) at its most training episodes."""
    last = frame.groupby(["algorithm", "n_segments"], sort=False)["episodes_trained"]
    return frame[frame["episodes_trained"] == last.transform("max")]


def success_by(frame: pd.DataFrame, keys: Sequence[str]) -> pd.DataFrame:
    """Held-out success per group: mean over seeds and its 95% t-interval, clipped to [0, 1].

    The interval is over seeds (each seed's share of held-out episodes is one value), not over
    episodes: the episodes of one seed share one policy, so they are not independent draws.

    Returns:
        One row per group with ``keys``, ``seeds``, ``success``, ``low``, ``high`` and
        ``steps`` (the mean held-out episode length), in the frame's order.
    """
    rows = []
    for group, part in frame.groupby(list(keys), sort=False):
        mean, low, high = mean_ci(part["success"].tolist(), 0.0, 1.0)
        group = group if isinstance(group, tuple) else (group,)
        rows.append(
            dict(zip(keys, group, strict=True))
            | {"seeds": len(part), "success": mean, "low": low, "high": high}
            | {"steps": float(part["steps"].mean())}
        )
    return pd.DataFrame(rows)


def markdown_section(frame: pd.DataFrame, wall_seconds: float | None = None) -> str:
    """A REPRODUCTION.md section on the study in ``frame`` (:func:`run_study`'s columns).

    A table of every algorithm's held-out success at :data:`GOAL_SEGMENTS` segments after its
    most episodes (mean over seeds, 95% t-interval over seeds), whether the goal is met, and a
    line per algorithm of the success against n_segments at the last checkpoint. Every number
    is computed from ``frame``.
    """
    final = final_checkpoint(frame)
    lines = ["## Any-target learning", ""]
    task = ", ".join(f"`{k}={v!r}`" for k, v in TASK.items())
    lines += [
        f"Each learner trains on random targets ({task}) on the compiled engine, then acts "
        "greedily on held-out target cells (`MultiJointRobot.evaluate`). The targets are held "
        "out: each seed splits the cells the tip can reach (all but the start cell) at random, "
        f"{HELD_OUT_SHARE:.0%} held out and the rest for training; every training episode's "
        "target is drawn uniformly from the training cells (`target_cells`), so no held-out "
        "cell is ever a training target (a test checks it), and each seed has a split of its "
        f"own. Each evaluation is {EVALUATION_EPISODES} greedy episodes on the held-out cells, "
        "and as many on training cells (in-sample) beside it. Success is the share of those "
        "episodes that reach their cell; the interval is a 95% t-interval over seeds (each "
        "seed's share is one value). The `random` arm learns nothing.",
        "",
    ]
    goal = final[final["n_segments"] == GOAL_SEGMENTS]
    if len(goal):
        table = success_by(goal, ["algorithm"])
        episodes = int(goal["episodes_trained"].max())
        lines += [
            f"### n_segments = {GOAL_SEGMENTS}, after {episodes:,} training episodes",
            "",
            "| algorithm | held-out success [95% CI] | in-sample success [95% CI] | "
            "held-out steps per episode | seeds |",
            "|---|---|---|---|---|",
        ]
        inside = (
            success_by(goal.assign(success=goal["in_sample_success"]), ["algorithm"])
            if "in_sample_success" in goal
            else None
        )
        for k, row in enumerate(table.itertuples()):
            if inside is not None:
                other = inside.iloc[k]
                shown = f"{other.success:.2f} [{other.low:.2f}, {other.high:.2f}]"
            else:
                shown = "–"
            lines.append(
                f"| {row.algorithm} | {row.success:.2f} [{row.low:.2f}, {row.high:.2f}] | "
                f"{shown} | {row.steps:.1f} | {row.seeds} |"
            )
        best = table.loc[table["success"].idxmax()]
        met = best["success"] >= GOAL_SUCCESS and episodes <= EPISODES
        lines += [
            "",
            f"Goal (≥ {GOAL_SUCCESS} held-out success at n = {GOAL_SEGMENTS} within "
            f"{EPISODES:,} episodes): **{'met' if met else 'not met'}**; the best is "
            f"{best['algorithm']} at {best['success']:.2f}.",
            "",
        ]
    sizes = sorted(final["n_segments"].unique())
    if sizes:
        curve = success_by(final, ["algorithm", "n_segments"])
        lines += [
            "### Held-out success against n_segments, at the last checkpoint",
            "",
            "| algorithm | " + " | ".join(f"n = {n}" for n in sizes) + " |",
            "|---|" + "---|" * len(sizes),
        ]
        for algorithm, part in curve.groupby("algorithm", sort=False):
            by_size = dict(zip(part["n_segments"], part["success"], strict=True))
            cells = [
                "–" if n not in by_size or math.isnan(by_size[n]) else f"{by_size[n]:.2f}"
                for n in sizes
            ]
            lines.append(f"| {algorithm} | " + " | ".join(cells) + " |")
        lines.append("")
    if wall_seconds is not None:
        lines += [f"The study took {wall_seconds:.0f} s.", ""]
    return "\n".join(lines)


def figure(frame: pd.DataFrame) -> Figure:
    """Held-out success against training episodes (at the curve's size) and against n_segments.

    Mean over seeds with its 95% t-interval, one line per algorithm; built with matplotlib's
    object API, so it never touches pyplot's state.
    """
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    left, right = fig.subplots(1, 2, sharey=True)
    sizes = frame.groupby("n_segments")["episodes_trained"].nunique()
    curve_size = int(sizes.idxmax()) if len(sizes) else GOAL_SEGMENTS
    over_time = success_by(
        frame[frame["n_segments"] == curve_size], ["algorithm", "episodes_trained"]
    )
    over_size = success_by(final_checkpoint(frame), ["algorithm", "n_segments"])
    for ax, data, x in ((left, over_time, "episodes_trained"), (right, over_size, "n_segments")):
        for algorithm, part in data.groupby("algorithm", sort=False):
            # The one palette: a learner has the colour it has in every other figure.
            style = palette.style(str(algorithm), list(map(str, data["algorithm"].unique())))
            ax.plot(part[x], part["success"], markersize=3, label=algorithm, **style)
            ax.fill_between(
                part[x], part["low"], part["high"], alpha=0.15, color=style["color"], linewidth=0
            )
        ax.axhline(GOAL_SUCCESS, color="grey", linewidth=0.8, linestyle=":")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    left.set_xlabel("training episodes (random targets)")
    left.set_ylabel("held-out greedy success")
    left.set_title(f"n_segments = {curve_size}")
    right.set_xlabel("n_segments")
    right.set_title("after the last checkpoint")
    right.legend(fontsize=7, loc="best")
    return fig


__all__ = [
    "COLUMNS",
    "LEARNERS",
    "TASK",
    "build_parser",
    "figure",
    "final_checkpoint",
    "install_tables",
    "markdown_section",
    "run_study",
    "success_by",
    "trained_model",
]


#: The section of REPRODUCTION.md the study writes.
SECTION = "Any-target learning"


def section_text(
    frame: pd.DataFrame,
    wall_seconds: float | None,
    out: os.PathLike | str = "batch/any_target_study",
    markdown: os.PathLike | str = "REPRODUCTION.md",
    section: str = SECTION,
) -> str:
    """The study's section of REPRODUCTION.md, with the command that regenerates it."""
    command = f"python -m mesa_rtd_batch.any_target --out {sections.quoted(Path(out))}"
    command += f" --markdown {sections.quoted(Path(markdown))} --section {shlex.quote(section)}"
    body = f"## {section}\n\nGenerated by `{command}`; do not edit.\n\n"
    # markdown_section's own "## …" title gives way to the section's; its "###" stay.
    return body + markdown_section(frame, wall_seconds).split("\n", 1)[1].lstrip("\n")


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m mesa_rtd_batch.any_target`` (the docs' CLI reference reads it)."""
    return sections.study_parser(
        "python -m mesa_rtd_batch.any_target",
        "Run the any-target study with its defaults: write study.csv and study.png into --out, "
        "and its markdown as the section NAME of --markdown, keeping the rest of the file. "
        "Everything is checked before the study starts.",
        out=Path("batch/any_target_study"),
        out_help="the folder of study.csv and study.png",
        section=SECTION,
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mesa_rtd_batch.any_target [--out DIR] [--markdown FILE] [--section NAME]``.

    Runs the study with its defaults; writes ``study.csv`` and ``study.png`` into ``--out``
    and its markdown as the section NAME of ``--markdown`` (:mod:`mesa_rtd_batch.sections`; default:
    the section "Any-target learning" of REPRODUCTION.md), keeping the rest of the file.
    """
    import time

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.section = sections.check_name(args.section)
    except ValueError as error:
        parser.error(str(error))
    if not 1 <= args.processes <= 256:
        parser.error("--processes must be in [1, 256]")
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {args.out} is a file, not a folder")
    # Everything about --markdown is checked before --out is made and the study's minutes:
    # a link, a read-only file, a folder that cannot be written, broken markers. Its other
    # sections are kept, so it must be readable text.
    try:
        for flag, path in (("--out", args.out), ("--markdown", args.markdown)):
            sections.check_path(path, flag)  # both are named in the section's command
        old = sections.read_file(args.markdown, "--markdown")
    except ValueError as error:
        parser.error(str(error))
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        parser.error(f"--out {args.out}: cannot create it ({error.strerror})")
    if not os.access(args.out, os.W_OK):
        parser.error(f"{args.out}: not writable")
    start = time.perf_counter()
    frame = run_study(processes=args.processes)
    wall = time.perf_counter() - start
    text = section_text(frame, wall, args.out, args.markdown, args.section)
    try:
        # Each file whole or not at all: a full disk leaves the old ones as they were.
        atomic_write(args.out / "study.csv", lambda name: frame.to_csv(name, index=False))
        atomic_write(
            args.out / "study.png", lambda name: figure(frame).savefig(name, dpi=110, format="png")
        )
        sections.write_file(
            args.markdown, sections.with_section(old, args.section, text), "--markdown"
        )
    except OSError as error:  # store.OutputError names the file and the reason
        parser.error(str(error))
    except ValueError as error:
        parser.error(str(error))
    print(f"any-target study: {len(frame)} rows in {wall:.0f} s → {args.out}, {args.markdown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
