"""The first screen of REPRODUCTION.md: every claim and task, its verdict and the numbers.

Built from the files the studies leave in the repository (the paper sweep's ``runs.csv``, the
study reports' ``verdicts.csv`` and the any-target ``study.csv``), so it is regenerated after
them, with nothing run again: ``python -m mesa_rtd_batch.summary`` rewrites the section
:data:`SECTION` of REPRODUCTION.md (``make reproduction`` does it last). A study whose files are
missing is said to be so, not guessed at.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from mesa_rtd_batch import analysis, sections
from mesa_rtd_batch.any_target import GOAL_SEGMENTS, final_checkpoint, success_by

#: The section of REPRODUCTION.md this module writes.
SECTION = "Verdicts"
#: Where each study's files are, relative to the repository, and the heading it is under.
STUDIES = {
    "paper": ("batch/reproduction/runs.csv", "#the-claims"),
    "variants": ("batch/variants_study/verdicts.csv", "#task-variants"),
    "torque": ("batch/torque_study/verdicts.csv", "#torque-budget"),
    "any-target": ("batch/any_target_study/study.csv", "#any-target-learning"),
}


def claim_numbers(claim: analysis.Claim) -> str:
    """The numbers behind a claim's verdict, in one line (the verdict tables' *numbers*).

    (a) and (d) count the pairs their evidence lists (held ``✔``, half ``(½)``); (b) and (c)
    give their evidence's first line.
    """
    first = claim.evidence.split("\n")[0]
    numbers = first if len(first) <= 160 else first[:157] + "…"
    if claim.key == "a":
        held = sum("✔" in line for line in claim.evidence.splitlines())
        tested = sum(line.startswith("- n=") and "log-rank" in line
                     for line in claim.evidence.splitlines())  # fmt: skip
        numbers = f"{held} of {tested} (RTD variant, n) pairs much faster than JAL"
    elif claim.key == "d":
        pairs = [line for line in claim.evidence.splitlines() if line.startswith("- n=")]
        held = sum(line.endswith("✔") for line in pairs)
        half = sum(line.endswith("(½)") for line in pairs)
        numbers = f"{held} of {len(pairs)} (λ variant, n) pairs hold, {half} half"
    return numbers


def _paper(root: Path) -> list[str]:
    path, link = STUDIES["paper"]
    if not (root / path).exists():
        return [f"| (a)–(d) | the paper's task | not regenerated | `{path}` missing | – |"]
    runs = pd.read_csv(root / path)
    return [
        f"| ({claim.key}) {claim.statement} | the paper's (fixed target, 1000 steps) | "
        f"**{claim.verdict}** | {claim_numbers(claim)} | [detail]({link}) |"
        for claim in analysis.claims(runs)
    ]


def _study(root: Path, key: str, title: str) -> list[str]:
    path, link = STUDIES[key]
    if not (root / path).exists():
        return [f"| {title} | – | not regenerated | `{path}` missing | – |"]
    frame = pd.read_csv(root / path, keep_default_na=False)
    lines = []
    for row in frame.itertuples(index=False):
        values = dict(zip(frame.columns, row, strict=True))
        task = values["task"]
        lines.append(
            f"| {title}: does coordination matter? | {task} | ends better at n = "
            f"{values['coordination ends better at n =']}; faster at n = "
            f"{values['coordination gets there faster at n =']} | against each learner's "
            f"matched control | [detail]({link}) |"
        )
        lines.append(
            f"| {title}: does RTD beat its own rule without messages? | {task} | ends better "
            f"at n = {values['RTD ends better than its control at n =']}; faster at n = "
            f"{values['RTD gets there faster than its control at n =']} | RTD with "
            f"`max_influence_distance=0` | [detail]({link}) |"
        )
    return lines


def _any_target(root: Path) -> list[str]:
    path, link = STUDIES["any-target"]
    title = "Any-target learning: held-out targets"
    if not (root / path).exists():
        return [f"| {title} | – | not regenerated | `{path}` missing | – |"]
    frame = pd.read_csv(root / path)
    if "in_sample_success" not in frame:
        return [
            f"| {title} | random targets | stale: made before the held-out split | "
            f"`{path}` has no in-sample column | [detail]({link}) |"
        ]
    goal = final_checkpoint(frame)
    goal = goal[goal["n_segments"] == GOAL_SEGMENTS]
    table = success_by(goal, ["algorithm"])
    best = table.loc[table["success"].idxmax()]
    inside = success_by(goal.assign(success=goal["in_sample_success"]), ["algorithm"])
    own = inside[inside["algorithm"] == best["algorithm"]].iloc[0]
    floor = table[table["algorithm"] == "random"]
    floor_text = f"; random {floor['success'].iloc[0]:.2f}" if len(floor) else ""
    return [
        f"| {title} | n = {GOAL_SEGMENTS}, target-relative state | best held-out: "
        f"{best['algorithm']} | {best['success']:.2f} [{best['low']:.2f}, {best['high']:.2f}] "
        f"held out, {own['success']:.2f} in sample{floor_text} | [detail]({link}) |"
    ]


def verdict_screen(root: Path | str = ".") -> str:
    """The section's markdown: one table of every claim and task, with links to the detail."""
    root = Path(root)
    lines = [
        f"## {SECTION}",
        "",
        "Generated by `python -m mesa_rtd_batch.summary` from the studies' files; do not edit. "
        "*Ends better*: final-window success; *faster*: episodes to convergence (Kaplan–Meier, "
        "log-rank), each against the matched control, the `random` floor beside every table; "
        "`n/i`: every comparison of the cell uninformative (ceiling or floor).",
        "",
        "| claim | task | verdict | numbers | detail |",
        "|---|---|---|---|---|",
        *_paper(root),
        *_study(root, "variants", "Task variants"),
        *_study(root, "torque", "Torque budget (positive control)"),
        *_any_target(root),
    ]
    return "\n".join(lines) + "\n"


#: The torque-budget pilot's section and its file.
PILOT_SECTION = "Torque budget: the pilot"
PILOT = "batch/torque_study/pilot.csv"


def pilot(root: Path | str = ".") -> str | None:
    """Every attempt of the torque-budget pilot (issue 24) and its numbers, or None."""
    path = Path(root) / PILOT
    if not path.exists():
        return None
    frame = pd.read_csv(path)
    lines = [
        f"## {PILOT_SECTION}",
        "",
        f"Every attempt at a design on which coordination is required, from `{PILOT}` (means "
        "over the attempt's seeds; `success window` counts runs with 20 episodes in a row at "
        "≥ 95% success, the pilot's quick criterion, without the step bound). The study "
        "(section *Torque budget*) runs the first design that showed JAL far above the "
        "no-message learners and the random floor, at 20 seeds and n = 3–6.",
        "",
    ]
    for (attempt, design), part in frame.groupby(["attempt", "design"], sort=False):
        lines += [
            f"### Attempt {attempt}: {design}",
            "",
            "| n_segments | learner | runs | success | area under success curve | success window |",
            "|---|---|---|---|---|---|",
        ]
        for row in part.itertuples(index=False):
            lines.append(
                f"| {row.n_segments} | {row.learner} | {row.runs} | {row.success:.2f} | "
                f"{row.success_area:.2f} | {row.success_window_reached}/{row.runs} |"
            )
        lines.append("")
    return "\n".join(lines)


def write(markdown: Path | str = "REPRODUCTION.md", root: Path | str = ".") -> None:
    """Rewrite the section :data:`SECTION` of ``markdown``, at the top if it has none.

    The pilot's section (:func:`pilot`) is rewritten too, after the torque-budget study's.
    """
    markdown = Path(markdown)
    old = markdown.read_text(encoding="utf-8") if markdown.exists() else ""
    sections.check_markers(old, f"--markdown {markdown}")
    notes = pilot(root)
    if notes is not None:
        old = sections.with_section(old, PILOT_SECTION, notes)
    body = verdict_screen(root)
    if f"<!-- section: {SECTION} -->" in old:
        text = sections.with_section(old, SECTION, body)
    else:
        head, _, rest = old.partition("\n")
        block = sections.with_section("", SECTION, body)
        text = f"{head}\n\n{block}\n{rest.lstrip()}" if head.startswith("# ") else block + old
    markdown.write_text(text, encoding="utf-8")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mesa_rtd_batch.summary [REPRODUCTION.md]``: rewrite the verdict screen."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) > 1 or any(a.startswith("-") for a in args):
        print("usage: python -m mesa_rtd_batch.summary [MARKDOWN]", file=sys.stderr)
        return 2
    markdown = Path(args[0]) if args else Path("REPRODUCTION.md")
    try:
        write(markdown, markdown.parent)
    except (OSError, ValueError) as error:
        print(f"python -m mesa_rtd_batch.summary: {' '.join(str(error).split())}", file=sys.stderr)
        return 2
    print(f"verdicts → {markdown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["SECTION", "main", "verdict_screen", "write"]
