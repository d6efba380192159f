"""Issue 16's study (``batch/long_arms.py``): the verdict by hand, the shipped sweep, the report."""

import tomllib

import pandas as pd
import pytest

from mesa_rtd_batch import long_arms
from mesa_rtd_batch.cli import _read_config, main
from mesa_rtd_batch.sweep import Sweep
from tests.helpers import REPO_ROOT

EPISODES = 300


def runs_of(algorithm, n, converged_at, size=None, decay=None):
    """Per-run rows: one run per entry of ``converged_at`` (None: never converged)."""
    return pd.DataFrame(
        {
            "algorithm": algorithm,
            "n_segments": n,
            "seed": range(len(converged_at)),
            "module_size": size,
            "module_decay": decay,
            "episodes": EPISODES,
            "converged": [c is not None for c in converged_at],
            "convergence_episode": [EPISODES + 1 if c is None else c for c in converged_at],
            "success_rate": [0.0 if c is None else 1.0 for c in converged_at],
        }
    )


def study():
    never = [None] * 20
    return pd.concat(
        [
            runs_of("rtd-q", 7, [100, 120] + [None] * 18),  # the reference: 2/20 = 0.10
            runs_of("rtd-q", 15, never),
            runs_of("independent-q", 15, [40] * 20),
            runs_of("random", 15, never),
            # 10/20 at episode 50: as often as the reference and far fewer episodes.
            runs_of("rtd-modular-q", 15, [50] * 10 + [None] * 10, size=1, decay=0.0),
            # 1/20: fewer episodes than flat, but less often than the reference (0.05 < 0.10).
            runs_of("rtd-modular-q", 15, [50] + [None] * 19, size=3, decay=0.3),
        ],
        ignore_index=True,
    )


def test_the_goal_by_hand():
    goal = long_arms.verdict(study()).set_index("learner")
    assert list(goal.index) == ["rtd-modular-q size=1 decay=0", "rtd-modular-q size=3 decay=0.3"]
    assert goal.loc["rtd-modular-q size=1 decay=0", "goal"]
    assert not goal.loc["rtd-modular-q size=3 decay=0.3", "goal"]  # not as often
    assert (goal["flat at n=7"] == "0.10").all() and (goal["flat at this n"] == "0.00").all()
    assert goal.loc["rtd-modular-q size=1 decay=0", "mean episodes"] == f"{(50 + 301) / 2:.0f}"
    # Two configurations were tried at n = 15: the p-value is doubled.
    assert 0 < goal.loc["rtd-modular-q size=1 decay=0", "p (fewer episodes)"] < 0.05


def test_the_goal_fails_where_flat_is_as_fast():
    runs = study()
    flat = runs["algorithm"].eq("rtd-q") & runs["n_segments"].eq(15)
    runs.loc[flat, ["converged", "convergence_episode"]] = [True, 20]
    goal = long_arms.verdict(runs)
    assert not goal["goal"].any()


def test_module_messages_against_none():
    table = long_arms.against_no_messages(study())
    (row,) = table.to_dict("records")
    # decay=0 sends no messages: only size=3 decay=0.3 is a candidate, and independent-q is faster.
    assert row["best modular with module messages"] == "rtd-modular-q size=3 decay=0.3"
    assert not row["messages help"]


def test_labels_and_applies():
    runs = study()
    assert long_arms.applies(runs)
    assert not long_arms.applies(runs[runs["algorithm"] != "rtd-q"])
    labels = set(long_arms.with_learner(runs)["learner"])
    assert {"rtd-q", "random", "rtd-modular-q size=1 decay=0"} <= labels
    table = long_arms.table(runs)
    row = table[(table["learner"] == "rtd-q") & (table["n_segments"] == 7)].iloc[0]
    assert row["converged"].startswith("2/20 0.10 [")
    figure = long_arms.figure(runs)
    assert len(figure.axes) == 2  # across n, and the size sweep at n = 15


def test_the_shipped_sweep_is_valid_and_holds_the_comparison():
    config = _read_config(REPO_ROOT / "batch" / "long_arms.toml")
    sweep = Sweep.from_dict(config)
    assert {"random", "independent-q", "rtd-q", "rtd-sarsa-lambda"} <= set(sweep.algorithms)
    assert 7 in sweep.n_segments and max(sweep.n_segments) >= 30
    (grid,) = tomllib.loads((REPO_ROOT / "batch" / "long_arms.toml").read_text())["grids"]
    assert grid["algorithms"] == ["rtd-modular-q", "rtd-modular-sarsa-lambda"]
    assert grid["parameters"]["module_size"] == [1, 2, 3, 5, 8]
    assert min(grid["n_segments"]) >= long_arms.LONG


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_the_report_writes_the_section(tmp_path, capsys):
    config = tmp_path / "long.toml"
    config.write_text(
        'algorithms = ["random", "independent-q", "rtd-q"]\nn_segments = [7, 15]\n'
        "seeds = 2\nepisodes = 25\n"
        '[parameters]\nreward = ["sparse"]\ncell_size = [0.5]\nmax_episode_steps = [60]\n'
        'module_size = ["none"]\nmodule_decay = ["none"]\n'
        '[[grids]]\nalgorithms = ["rtd-modular-q"]\nn_segments = [15]\n'
        "[grids.parameters]\nmodule_size = [1, 3]\nmodule_decay = [0.0]\n"
    )
    out, report = tmp_path / "out", tmp_path / "report"
    assert main(["sweep", "--config", str(config), "--engine", "compiled", "--out", str(out),
                 "--processes", "1", "--quiet"]) == 0  # fmt: skip
    reproduction = tmp_path / "REPRODUCTION.md"
    reproduction.write_text("# Reproduction\n\nThe paper's part.\n")
    code = main(["report", str(out), "--out", str(report), "--reproduction", str(reproduction),
                 "--section", "Beyond the paper"])  # fmt: skip
    capsys.readouterr()
    assert code == 0
    text = reproduction.read_text()
    assert text.startswith("# Reproduction\n\nThe paper's part.\n")
    assert "<!-- section: Beyond the paper -->" in text and "## Beyond the paper" in text
    assert "### Long arms: modular influence traces against flat RTD" in text
    assert "#### Verdict" in text
    # The long tables are files beside the report, linked from the section.
    for name in long_arms.TABLE_FILES.values():
        assert f"[`{name}`](report/{name})" in text
    assert "rtd-modular-q size=3 decay=0" in (report / "long_arms_learners.csv").read_text()
    assert (report / "long_arms.png").exists() and "long_arms.png" in text


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_sweep_without_the_reference_says_the_goal_cannot_be_judged(tmp_path, capsys):
    # The tester's crash: a modular and a flat learner but no n = 7 reference (KeyError).
    out, report = tmp_path / "out", tmp_path / "report"
    sweep = ["sweep", "--algorithms", "rtd-q", "rtd-modular-q", "--segments", "3", "--seeds", "1"]
    assert main([*sweep, "--episodes", "3", "--quiet", "--out", str(out)]) == 0
    reproduction = tmp_path / "REPRODUCTION.md"
    reproduction.write_text("# Reproduction\n")
    assert main(["report", str(out), "--out", str(report), "--reproduction", str(reproduction),
                 "--section", "Beyond the paper"]) == 0  # fmt: skip
    capsys.readouterr()
    text = reproduction.read_text()
    assert "The goal cannot be judged here: it needs modular runs at n ≥ 15" in text
