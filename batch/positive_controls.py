"""Positive controls: the cooperative games, where the literature says coordination must matter.

Holds the study of ``REPRODUCTION.md``'s section "Positive controls": a sweep of
:class:`~mesa_rtd_models.games.model.CooperativeGame` (:func:`study_sweep`), each learner's
share of runs whose greedy joint action ends optimal beside what Claus & Boutilier (1998),
Matignon, Laurent & Le Fort-Piat (2012) and Wei & Luke (2016) report (:data:`LITERATURE`), and
the arm's study instrument (:func:`mesa_rtd_batch.variants.markdown`) on the games, for both
plays. ``python -m mesa_rtd_batch.positive_controls`` runs it and writes the section.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from mesa_rtd_batch import sections, variants
from mesa_rtd_batch.analysis import format_estimate, wilson
from mesa_rtd_batch.protocol import load_model
from mesa_rtd_batch.report import markdown_table
from mesa_rtd_batch.runner import run_sweep
from mesa_rtd_batch.sweep import Sweep

MODEL = "mesa_rtd_models.games.model:CooperativeGame"
SECTION = "Positive controls"
GAMES = ("climbing", "penalty", "partially-stochastic-climbing", "stochastic-climbing")
LEARNERS = (
    "independent-q", "local-joint", "jal", "rtd-q", "hysteretic-q", "lenient-q",
    "distributed-q", "random",
)  # fmt: skip
#: The exploration of every run: Boltzmann cooling from T = 16 by 0.99 a round (T ≈ 0.1 after
#: 500 rounds), the schedule family of the matrix-game papers; α = 0.1 as theirs.
SETTINGS = {
    "policy": ["softmax"],
    "temperature": [16.0],
    "temperature_decay": [0.99],
    "epsilon": [0.2],  # unused by softmax; the persistent-exploration grid's ε
    "max_influence_distance": [None],  # RTD's messages travel the whole chain
}
#: RTD's matched control: the same rule without messages (issue 24), in every play.
CONTROL = {"algorithms": ["rtd-q"], "parameters": {"max_influence_distance": [0]}}
#: Rounds per run and seeds: the whole study takes about 2 CPU-minutes.
EPISODES, SEEDS = 500, 12
#: The learners of sequential play: what the instrument compares (the floor, the two
#: no-message learners, RTD and JAL).
SEQUENTIAL = ("independent-q", "local-joint", "jal", "rtd-q", "random")
#: The fraction of a run's last rounds whose mean ``Optimal`` is the instrument's success rate.
FINAL_WINDOW = 0.1

#: What the papers report for each (game, learner), as far as it could be read here. No
#: paper's table was readable in this environment (no internet; the stored copies give only a
#: page's opening), so no number of theirs is quoted: each entry is the qualitative result,
#: marked "not verified" where it is our recollection rather than a text we read.
LITERATURE: dict[tuple[str, str], str] = {
    ("climbing", "independent-q"): "C&B 1998: settle on (c,c) or (b,b), not (a,a) (not verified)",
    ("climbing", "jal"): "C&B 1998 JALs: also mostly suboptimal (their JAL is not ours, see below)",
    ("climbing", "hysteretic-q"): "Matignon et al.: reaches (a,a) (number not verified)",
    ("climbing", "distributed-q"): "Matignon et al.: reaches (a,a) (number not verified)",
    ("climbing", "lenient-q"): "Wei & Luke: LMRL2 reaches (a,a) (number not verified)",
    ("penalty", "independent-q"): "C&B 1998: with k = −100 often the safe (b,b) (not verified)",
    ("penalty", "hysteretic-q"): "Matignon et al.: reaches an optimum (number not verified)",
    ("penalty", "distributed-q"): "Matignon et al.: reaches an optimum (number not verified)",
    ("penalty", "lenient-q"): "Wei & Luke: reaches an optimum (number not verified)",
    ("partially-stochastic-climbing", "distributed-q"): (
        "Matignon et al.: fails, its optimism takes the 14 of (b,b) at face value (not verified)"
    ),
    (
        "partially-stochastic-climbing",
        "hysteretic-q",
    ): "Matignon et al.: mostly (a,a) (not verified)",
    ("partially-stochastic-climbing", "lenient-q"): "Wei & Luke: reaches (a,a) (not verified)",
    ("stochastic-climbing", "distributed-q"): "Matignon et al.: fails (not verified)",
    ("stochastic-climbing", "hysteretic-q"): (
        "Matignon et al.: degrades with stochastic rewards (not verified)"
    ),
    ("stochastic-climbing", "lenient-q"): (
        "Wei & Luke: LMRL2 built for this case; reaches (a,a) most often (not verified)"
    ),
}


def study_sweep(seeds: int = SEEDS, episodes: int = EPISODES) -> Sweep:
    """Every learner on every game in simultaneous play; :data:`SEQUENTIAL` in sequential.

    Sequential play twice: with the cooling exploration, and with persistent ε-greedy.
    """
    return Sweep.create(
        model=MODEL,
        algorithms=LEARNERS,
        n_segments=[2],
        seeds=seeds,
        episodes=episodes,
        parameters={"game": list(GAMES), "play": ["simultaneous"], **SETTINGS},
        grids=[
            CONTROL,
            {"algorithms": list(SEQUENTIAL), "parameters": {"play": ["sequential"]}},
            {
                "algorithms": CONTROL["algorithms"],
                "parameters": {"play": ["sequential"], **CONTROL["parameters"]},
            },
            # Persistent exploration (ε-greedy, ε = 0.2 throughout): where player 2 keeps
            # exploring, what player 1 hears from it matters.
            {
                "algorithms": list(SEQUENTIAL),
                "parameters": {"play": ["sequential"], "policy": ["epsilon-greedy"]},
            },
            {
                "algorithms": CONTROL["algorithms"],
                "parameters": {
                    "play": ["sequential"],
                    "policy": ["epsilon-greedy"],
                    **CONTROL["parameters"],
                },
            },
        ],
    )


def per_run(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per run in the shape :mod:`mesa_rtd_batch.variants` reads.

    ``success_rate`` is the mean ``Optimal`` over the run's last :data:`FINAL_WINDOW` of rounds,
    ``Optimal`` its last round's, ``converged`` whether every round of the window was optimal;
    ``final_steps`` is 1 (a round is an episode) and ``n_segments`` the players.
    """
    episodes = int(frame["Episode"].max())
    window = frame[frame["Episode"] > episodes - max(1, int(FINAL_WINDOW * episodes))]
    keys = ["run", "algorithm", "n_agents", "seed", "game", "play", "policy"]
    keys += ["max_influence_distance"] if "max_influence_distance" in frame else []
    runs = (
        window.groupby(keys, sort=True, dropna=False)["Optimal"]
        .agg(["mean", "min", "last"])
        .reset_index()
    )
    # "Optimal" capitalised, as reporters are: the instrument reads lower-case columns as tasks.
    runs = runs.rename(
        columns={"mean": "success_rate", "last": "Optimal", "n_agents": "n_segments"}
    )
    runs["converged"] = runs.pop("min") == 1.0
    runs["final_steps"] = 1.0
    # The instrument's speed measures (issue 24): the round from which every later round was
    # optimal (censored at episodes + 1 where the final window was not), and the share of all
    # rounds optimal; and who exchanges messages, from the wiring, not the arm's geometry.
    whole = frame.groupby("run", sort=True)
    last_miss = whole.apply(
        lambda run: (
            int(run.loc[run["Optimal"] < 1.0, "Episode"].max())
            if (run["Optimal"] < 1.0).any()
            else 0
        ),
        include_groups=False,
    )
    since = runs["run"].map(last_miss) + 1
    runs["convergence_episode"] = since.where(runs["converged"], episodes + 1).astype(int)
    runs["success_area"] = runs["run"].map(whole["Optimal"].mean())
    distance = runs.get("max_influence_distance", pd.Series(math.nan, index=runs.index))
    runs["messages"] = [
        _exchanges_messages(algorithm, d)
        for algorithm, d in zip(runs["algorithm"], distance, strict=True)
    ]
    return runs


def _exchanges_messages(algorithm: str, max_influence_distance: Any) -> bool:
    """The game's ``exchanges_messages`` for the run's learner (read from the wiring)."""
    distance = None if pd.isna(max_influence_distance) else int(max_influence_distance)
    game = load_model(MODEL)(algorithm=algorithm, max_influence_distance=distance)
    return bool(game.exchanges_messages)


def controls_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Simultaneous play: per game and learner, the share of runs ending optimal."""
    simultaneous = runs[runs["play"] == "simultaneous"]
    simultaneous = simultaneous[simultaneous["policy"] == "softmax"]
    rows = []
    for game in GAMES:
        for learner in LEARNERS:
            group = simultaneous[
                (simultaneous["game"] == game) & (simultaneous["algorithm"] == learner)
            ]
            share = wilson(int(group["Optimal"].sum()), len(group))
            rows.append(
                {
                    "game": game,
                    "learner": learner,
                    "literature": LITERATURE.get((game, learner), "–"),
                    "ours: runs ending optimal [95% CI]": format_estimate(share),
                }
            )
    return pd.DataFrame(rows)


DEVIATIONS = """\
How to read it, and where ours differ from the papers' set-ups:

- **Settings.** Every learner explores by Boltzmann selection cooling from T = 16 by ×0.99 a
  round for 500 rounds, with α = 0.1 (hysteretic β = 0.01; lenient: the library's LMRL2
  defaults). The papers' exact schedules, episode counts and trial counts could not be read
  here, so these are ours, not theirs; a run counts as optimal when its greedy joint action
  after the last round is unique and earns the best expected payoff (11 in the climbing games,
  10 in the penalty game with k = −100).
- **`jal` is not Claus & Boutilier's JAL.** Theirs are two agents that each learn Q over joint
  actions and choose by the expected value against a belief of the other's play (fictitious
  play), and they converge to an equilibrium that need not be the optimum. Ours is one
  centralised learner over the nine joint actions: a bandit that finds (a,a) whenever it
  explores enough. It is the upper bound of coordination here, not a reproduction of their JAL.
- **`lenient-q` keeps LMRL2's update, not its action selection.** The library's lenient rule
  forgives negative updates by a pair's temperature as LMRL2 does, but it chooses with the
  model's policy (the cooling Boltzmann above, a temperature shared by all actions), not with
  LMRL2's per-state temperature-driven selection.
- **`distributed-q` starts at 0.0**, a lower bound of the optimal payoff as Lauer & Riedmiller
  require. Started at the lowest payoff instead (−30; what the arm does, whose returns may all
  be negative), untried actions look worst and Boltzmann selection almost never tries (a, a)
  together: it then ended optimal in 6 of 12 climbing runs, and in all 12 from 0.0.
- **`hysteretic-q` and the schedule.** With this fast schedule its values of a fall early,
  while both players still explore widely and a meets −30 often; β = 0.01 is slow to undo
  that once exploration has cooled. With a slower schedule (×0.998 a round over 2,500 rounds)
  it reached (a, a) in 20 of 20 seeds in a run of ours (`tests/models/games/test_model.py`
  asserts at least 8 of 10), as the papers report for deterministic games.
- **`local-joint` in a matrix game** is an independent learner on half the reward (the same
  greedy action); `rtd-q` in simultaneous play hears its successor's values, which average over
  its own choices and cannot tell it what to coordinate on.
"""


#: The plays and explorations of the study, in the order "Reading it" takes them.
_SETTINGS = (
    ("simultaneous", "softmax", "simultaneous play, cooling Boltzmann exploration"),
    ("sequential", "softmax", "sequential play, cooling Boltzmann exploration"),
    ("sequential", "epsilon-greedy", "sequential play, persistent ε-greedy (ε = 0.2)"),
)


def _setting(task: str) -> tuple[str, str]:
    values = dict(part.split("=", 1) for part in task.split(", "))
    return values.get("play", ""), values.get("policy", "")


def _count(verdicts: pd.DataFrame, measure: str, play: str, policy: str) -> str:
    cells = verdicts[[_setting(task) == (play, policy) for task in verdicts["task"]]]
    if cells.empty:
        return "no game"
    values = list(cells[measure])
    held = sum(v is True for v in values)
    uninformative = sum(v is None for v in values)
    text = f"{held} of {len(values)} games"
    return text + (f" ({uninformative} n/i)" if uninformative else "")


def reading(runs: pd.DataFrame) -> str:
    """The section's "Reading it": per play and exploration, in how many games each verdict holds.

    Counted from the instrument's own verdicts (:func:`mesa_rtd_batch.variants.coordination`
    and :func:`~mesa_rtd_batch.variants.rtd_against_no_messages`), so that the text says what
    the runs show whichever way they go.
    """
    coordination = variants.coordination(runs)
    rtd = variants.rtd_against_no_messages(runs)
    lines = ["Reading it (counted from the tables above):", ""]
    for play, policy, name in _SETTINGS:
        lines.append(
            f"- **{name}**: coordination ends better in "
            f"{_count(coordination, 'ends better', play, policy)} and gets there faster in "
            f"{_count(coordination, 'faster', play, policy)}; RTD against its own rule without "
            f"messages ends better in {_count(rtd, 'ends better', play, policy)} and gets "
            f"there faster in {_count(rtd, 'faster', play, policy)}."
        )
    lines += [
        "",
        "Why it can go so (the mechanism, not a measurement): in simultaneous play an RTD "
        "message carries the successor's values, which average over the sender's own choices "
        "and cannot say what to coordinate on; in sequential play player 2 sees player 1's "
        "action and the message gives player 1 max_b Q₂(a, b). Under a cooling schedule "
        "player 2's exploration dies out and an independent player 1's returns approach that "
        "best response too; under persistent exploration they keep averaging over player 2's "
        "exploratory −30s and −100s.",
    ]
    return "\n".join(lines)


def section_text(frame: pd.DataFrame, seconds: float, out: Path, command: str, link=None) -> str:
    """The section: the literature table, the instrument on both plays, how it was made.

    With ``link`` (a function of a file name, :func:`mesa_rtd_batch.sections.linker`), the
    instrument's per-cell tables are files in ``out`` (:func:`mesa_rtd_batch.variants.tables`,
    written by the caller) and the section links them.
    """
    runs = per_run(frame)
    instrument = variants.markdown(runs, markdown_table, link)
    n = runs["seed"].nunique()
    return "\n".join(
        [
            f"## {SECTION}",
            "",
            "The cooperative games of `models/games` (Claus & Boutilier's climbing and penalty "
            "games, k = −100; the partially and fully stochastic climbing games), where the "
            "literature says players learning alone must fail to coordinate. "
            f"{len(runs)} runs ({n} seeds per learner, game and play, {EPISODES:,} rounds each) "
            f"in {seconds:.0f} s on this machine. Regenerate with `{command}`.",
            "",
            "### The literature's results beside ours (simultaneous play)",
            "",
            markdown_table(controls_table(runs)),
            "",
            DEVIATIONS,
            "### The study's instrument on the games",
            "",
            "The test of the task-variant study (`mesa_rtd_batch.variants`): per game and play "
            "the best coordinating learner (RTD or JAL) against each learner that exchanges no "
            "messages, on the final-window share of optimal greedy joint actions. In sequential "
            "play player 2 sees player 1's action, and RTD's message tells player 1 the value "
            "of player 2's best response; in simultaneous play the messages cannot carry it.",
            "",
            instrument,
            "",
            reading(runs),
            "",
            f"Per-run data: `{out.as_posix()}/runs.csv` (the sweep's rows: its `--out`)."
            if link is None
            else f"Per-run data: {link('runs.csv')} (the sweep's rows: its `--out`).",
        ]
    )


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m mesa_rtd_batch.positive_controls`` (read by the CLI reference)."""
    parser = sections.study_parser(
        "python -m mesa_rtd_batch.positive_controls",
        "Run the positive controls' sweep (the cooperative games) into --out and write its "
        "section of --markdown, keeping the rest of the file.",
        out=Path("out/positive_controls"),
        out_help="the sweep's folder",
        section=SECTION,
    )
    parser.add_argument(
        "--study",
        type=Path,
        default=Path("batch/positive_controls_study"),
        help="where the per-run table (runs.csv) the section is read from goes "
        "(default: %(default)s)",
    )
    parser.add_argument(
        "--seeds",
        type=sections.ascii_int,
        default=SEEDS,
        help="seeds per cell (default: %(default)s)",
    )
    parser.add_argument(
        "--data",
        type=Path,
        metavar="DIR",
        help="write the section from this finished study's --out instead of running it",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mesa_rtd_batch.positive_controls [--out DIR] [--markdown FILE] [--seeds N]``.

    Runs the study's sweep into ``--out`` and writes its section of ``--markdown`` (default:
    "Positive controls" of REPRODUCTION.md), keeping the rest of the file.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.section = sections.check_name(args.section)
        if args.markdown.exists():
            sections.check_markers(
                args.markdown.read_text(encoding="utf-8"), f"--markdown {args.markdown}"
            )
    except (OSError, UnicodeDecodeError) as error:
        parser.error(f"--markdown {args.markdown}: cannot read it as UTF-8 text ({error})")
    except ValueError as error:
        parser.error(str(error))
    if not 1 <= args.processes <= 256:
        parser.error("--processes must be in [1, 256]")
    if not 1 <= args.seeds <= 10_000:
        parser.error("--seeds must be in [1, 10000]")
    if not args.markdown.parent.is_dir() or not os.access(args.markdown.parent, os.W_OK):
        parser.error(f"--markdown {args.markdown}: no writable folder {args.markdown.parent}")
    if args.markdown.exists() and not args.markdown.is_file():
        parser.error(f"--markdown {args.markdown} is not a regular file; name a file")
    if args.data is not None:
        try:
            frame = pd.read_parquet(args.data / "results.parquet")
            seconds = json.loads((args.data / "sweep.json").read_text())["wall_seconds"]
        except (OSError, ValueError, KeyError) as error:
            parser.error(f"--data {args.data}: no finished study ({' '.join(str(error).split())})")
        args.out = args.data
    else:
        start = time.perf_counter()
        frame = run_sweep(
            study_sweep(args.seeds), processes=args.processes, out=args.out, overwrite=True,
            progress=False,
        )  # fmt: skip
        seconds = time.perf_counter() - start
    command = "python -m mesa_rtd_batch.positive_controls"
    args.study.mkdir(parents=True, exist_ok=True)
    runs = per_run(frame)
    runs.to_csv(args.study / "runs.csv", index=False)
    # The instrument's per-cell tables beside the file, which links them.
    for name, table in variants.tables(runs).items():
        table.to_csv(args.study / name, index=False)
    link = sections.linker(args.study, args.markdown)
    text = section_text(frame, seconds, args.study, command, link)
    old = args.markdown.read_text(encoding="utf-8") if args.markdown.exists() else ""
    args.markdown.write_text(sections.with_section(old, args.section, text), encoding="utf-8")
    print(f"positive controls: {len(frame)} rows in {seconds:.0f} s → {args.out}, {args.markdown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
