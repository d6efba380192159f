"""The task-variant study's tables (mesa_rtd_batch.variants), on hand-made per-run frames."""

import pandas as pd
import pytest

from mesa_rtd_batch import variants


def _runs(success, *, task="sparse", n=4, extra=None):
    """Per-run rows: ``success`` maps (algorithm, max_influence_distance) → success rates."""
    rows = []
    for (algorithm, distance), rates in success.items():
        for seed, rate in enumerate(rates):
            rows.append(
                {
                    "algorithm": algorithm,
                    "n_segments": n,
                    "seed": seed,
                    "reward": task,
                    "max_influence_distance": distance,
                    "success_rate": rate,
                    "final_steps": 100 * (1 - rate) + 10,
                    "converged": rate >= 0.9,
                    "convergence_episode": 20 + seed if rate >= 0.9 else 301,
                    "success_area": rate / 2,
                }
            )
    return pd.DataFrame(rows)


LOW, HIGH = [0.1, 0.2, 0.15, 0.1, 0.2, 0.1], [0.9, 1.0, 0.95, 0.9, 1.0, 0.95]


def test_copies_of_learners_without_messages_are_left_out():
    runs = _runs({("independent-q", None): LOW, ("independent-q", 1): LOW, ("rtd-q", 1): HIGH})
    learners = variants.with_learners(runs)
    assert sorted(learners["learner"].unique()) == [
        "independent-q",
        "rtd-q max_influence_distance=1",
    ]
    assert len(learners) == 12


def test_an_rtd_rule_without_messages_is_a_control_not_a_coordinator():
    # The audit's toy table: RTD with max_influence_distance=0 sends nothing, so it is the
    # matched control of the same rule, never a coordinating learner itself.
    runs = _runs(
        {
            ("random", None): [0.0] * 6,
            ("independent-q", None): [0.03] * 6,
            ("rtd-sarsa-lambda", 0): [0.75] * 6,
        }
    )
    learners = variants.with_learners(runs)
    by_name = learners.groupby("learner")["messages"].first()
    assert not by_name["rtd-sarsa-lambda max_influence_distance=0"]
    assert variants.comparisons(runs).empty
    assert not variants.applies(runs)


def test_every_coordinating_learner_meets_its_matched_control():
    from scipy import stats

    runs = _runs(
        {
            ("random", None): [0.0] * 6,
            ("independent-q", None): LOW,
            ("rtd-q", None): HIGH,
            ("rtd-q", 0): LOW,
            ("jal", None): LOW,
            ("rtd-sarsa-lambda", None): HIGH,
            ("rtd-sarsa-lambda", 0): HIGH,  # its own rule alone does as well
        }
    )
    frame = variants.comparisons(runs).set_index("learner")
    assert frame.loc["rtd-q", "control"] == "rtd-q max_influence_distance=0"
    assert frame.loc["jal", "control"] == "independent-q"
    assert frame.loc["rtd-sarsa-lambda", "control"] == "rtd-sarsa-lambda max_influence_distance=0"
    assert (frame["k"] == 3).all()
    p = stats.mannwhitneyu(HIGH, LOW, alternative="greater").pvalue
    assert frame.loc["rtd-q", "p end (×k)"] == pytest.approx(min(1.0, 3 * p))
    assert frame.loc["rtd-q", "ends better"]
    # Both at the ceiling (mean ≥ 0.95): uninformative, not "no difference".
    assert frame.loc["rtd-sarsa-lambda", "ends better"] is None
    # rtd-q converges in every run (episodes 20…25), its control never: faster, by log-rank.
    assert frame.loc["rtd-q", "faster"]
    assert frame.loc["rtd-q", "episodes to convergence"].endswith("(6/6)")
    # jal and independent-q both never converge: speed uninformative.
    assert frame.loc["jal", "faster"] is None
    verdicts = variants.verdicts(runs).iloc[0]
    assert verdicts["coordination ends better at n ="] == "4"
    assert verdicts["RTD gets there faster than its control at n ="] == "4"


def test_the_floor_makes_a_cell_uninformative():
    runs = _runs(
        {
            ("random", None): [0.0] * 6,
            ("rtd-q", None): [0.02] * 6,
            ("rtd-q", 0): [0.0] * 6,
        }
    )
    row = variants.comparisons(runs).iloc[0]
    assert not row["success informative"] and row["ends better"] is None
    text = variants.markdown(runs, lambda frame: frame.to_string())
    assert "n/i" in text


def test_the_random_floor_never_converges_on_the_studys_tasks():
    # The study's convergence criterion must be one that chance does not meet, at every n and
    # on every task of batch/variants.toml (two seeds of each: the full study has twenty).
    import itertools
    import tomllib

    from mesa_rtd_batch.analysis import per_run
    from mesa_rtd_batch.sweep import Sweep
    from mesa_rtd_models.mjr.engine import run_compiled
    from tests.helpers import REPO_ROOT

    config = tomllib.loads((REPO_ROOT / "batch" / "variants.toml").read_text())
    parameters = {k: v for k, v in config["parameters"].items() if k != "max_influence_distance"}
    Sweep.create(["random"], config["n_segments"], 2, config["episodes"], parameters)  # valid
    frames = []
    names = list(parameters)
    for run, (n, seed, values) in enumerate(
        itertools.product(config["n_segments"], range(2), itertools.product(*parameters.values()))
    ):
        params = dict(zip(names, values, strict=True))
        rows = run_compiled(
            seed, algorithm="random", n_segments=n, max_episodes=config["episodes"], **params
        ).episodes
        frames.append(rows.assign(run=run, algorithm="random", n_segments=n, seed=seed, **params))
    runs = per_run(pd.concat(frames, ignore_index=True))
    tasks = len(list(itertools.product(*parameters.values())))
    assert len(runs) == len(config["n_segments"]) * 2 * tasks == 120
    assert not runs["converged"].any()


@pytest.mark.filterwarnings("ignore:The behavior of DataFrame concatenation:FutureWarning")
def test_every_agent_environment_feedback_is_a_learner_of_its_own():
    runs = _runs({("independent-q", None): LOW, ("rtd-q", None): LOW, ("rtd-q", 1): LOW})
    runs["environment_feedback"] = "environment-facing"
    extra = _runs({("rtd-q", None): HIGH, ("independent-q", None): HIGH})
    extra["environment_feedback"] = "every-agent"
    learners = variants.with_learners(pd.concat([runs, extra], ignore_index=True))
    # independent-q sends no messages: its every-agent copy is left out.
    assert sorted(learners["learner"].unique()) == [
        "independent-q",
        "rtd-q",
        "rtd-q environment_feedback=every-agent",
        "rtd-q max_influence_distance=1",
    ]
    assert set(learners["task"]) == {"the sweep's task"}  # only learner parameters vary


def test_rtd_is_read_against_the_cooperative_baselines_when_they_ran():
    plain = _runs({("independent-q", None): LOW, ("rtd-q", None): HIGH})
    assert variants.rtd_against_cooperative(plain).empty
    runs = _runs(
        {
            ("independent-q", None): LOW,
            ("hysteretic-q", None): HIGH,
            ("lenient-q", None): LOW,
            ("rtd-q", None): HIGH,
        }
    )
    runs = pd.concat([runs, _runs({("rtd-q", 0): LOW, ("random", 0): [0.0] * 6})])
    table = variants.rtd_against_cooperative(runs)
    row = table.iloc[0]
    assert row["best cooperative"] == "hysteretic-q"
    assert row["ends better"] is None  # both at the ceiling: uninformative
    assert variants.rtd_against_no_messages(runs).iloc[0]["ends better"]
    text = variants.markdown(runs, lambda frame: frame.to_string())
    assert "### Does RTD beat the cooperative baselines?" in text


def test_with_files_beside_it_the_markdown_shows_the_decisive_cells_and_links_the_rest():
    decisive = _runs({("rtd-q", None): HIGH, ("rtd-q", 0): LOW, ("random", None): [0.0] * 6})
    even = _runs({("rtd-q", None): LOW, ("rtd-q", 0): LOW, ("random", None): [0.0] * 6}, n=5)
    runs = pd.concat([decisive, even], ignore_index=True)
    full = variants.markdown(runs, lambda frame: frame.to_string())
    assert full.count("rtd-q max_influence_distance=0") >= 2  # both cells, each table
    text = variants.markdown(
        runs, lambda frame: frame.to_string(), lambda name: f"[`{name}`](study/{name})"
    )
    assert "Yes in 1 of 2 cells (either measure); no in 1" in text
    for name in ("comparisons.csv", "coordination.csv", "rtd_vs_own_rule.csv"):
        assert f"[`{name}`](study/{name})" in text
    coordination = text.split("### Does coordination matter?")[1].split("###")[0]
    table = coordination.strip().split("\n\n")[-1]
    assert " 4 " in table and " 5 " not in table  # the decisive cell only (n = 4)
    files = variants.tables(runs)
    assert set(files) == {"comparisons.csv", "coordination.csv", "rtd_vs_own_rule.csv"}
    cells = files["coordination.csv"]
    assert cells["n_segments"].tolist() == [4, 5]
    assert cells["ends better"].tolist() == ["yes", "no"]


def test_comparisons_of_changed_runs_are_computed_again_and_a_copy_is_returned():
    runs = _runs({("random", None): [0.0] * 6, ("rtd-q", None): HIGH, ("rtd-q", 0): LOW})
    first = variants.comparisons(runs)
    assert bool(first["ends better"].iloc[0])
    first.loc[:, "ends better"] = False  # the caller's copy: the next answer is unchanged
    assert bool(variants.comparisons(runs)["ends better"].iloc[0])
    # The same learners with the control now as good: a new answer, not the kept one.
    swapped = runs.copy()
    control = swapped["max_influence_distance"] == 0
    swapped.loc[control, "success_rate"] = HIGH
    assert not variants.comparisons(swapped)["ends better"].iloc[0]


def test_labels_are_the_same_whichever_row_of_a_learner_comes_first():
    # Runs of two tasks interleaved, None beside numbers: each run keeps its own labels.
    runs = pd.concat(
        [
            _runs({("rtd-q", None): HIGH, ("rtd-q", 0): LOW}, task="sparse"),
            _runs({("rtd-q", 0): LOW, ("rtd-q", None): HIGH, ("random", None): [0.0] * 6}),
            _runs({("rtd-q", 1): LOW}, task="distance"),
        ],
        ignore_index=True,
    ).sample(frac=1.0, random_state=3)
    labelled = variants.with_learners(runs)
    for _, row in labelled.iterrows():
        distance = row["max_influence_distance"]
        expected = "rtd-q" if pd.isna(distance) else f"rtd-q max_influence_distance={int(distance)}"
        assert row["learner"] == (expected if row["algorithm"] == "rtd-q" else "random")
        assert row["task"] == f"reward={row['reward']}"
        assert row["messages"] == variants.exchanges_messages(row)
        assert row["control"] == (variants.control_of(row) if row["messages"] else "")
