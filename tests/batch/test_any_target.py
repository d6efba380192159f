"""Issue 14's any-target study: the tidy frame, the engine→model tables, and the report."""

import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from mesa_rtd_batch import any_target
from mesa_rtd_batch.analysis import mean_ci
from mesa_rtd_batch.any_target import (
    COLUMNS,
    HELD_OUT_SHARE,
    SEEDS,
    TASK,
    final_checkpoint,
    install_tables,
    markdown_section,
    run_study,
    target_split,
    trained_model,
)
from mesa_rtd_models.mjr import MultiJointRobot
from mesa_rtd_models.mjr.engine import run_compiled
from tests.helpers import run_arm

# Short runs of the study's task: enough steps to reach now and then, few enough to be quick.
SHORT = TASK | {"max_episode_steps": 60}
TINY = {
    "learners": {
        "random": {"algorithm": "random"},
        "independent-q": {"algorithm": "independent-q"},
        "jal": {"algorithm": "jal"},
        "rtd-sarsa-lambda": {"algorithm": "rtd-sarsa-lambda"},
    },
    "n_segments": [3, 4],
    "seeds": 2,
    "episodes": 20,
    "checkpoint_every": 10,
    "checkpoint_segments": [4],
    "evaluation_episodes": 4,
    "task": SHORT,
}


def tables_of(arm):
    out = []
    for agent in arm.learners:
        values = agent.learner.values
        out.append(values.array.copy() if hasattr(values, "array") else list(values.items()))
    return out


def assert_same_tables(mine, theirs):
    assert len(mine) == len(theirs)
    for a, b in zip(mine, theirs, strict=True):
        if isinstance(a, list):
            assert a == b
        else:
            assert a.tobytes() == b.tobytes()


@pytest.fixture(scope="module")
def tiny_frame():
    return run_study(**TINY, processes=1)


# ------------------------------------------------------------------------ the tidy frame
def test_tiny_study_has_one_row_per_run_and_checkpoint(tiny_frame):
    frame = tiny_frame
    assert list(frame.columns) == list(COLUMNS)
    # Per learner: n = 3 at the last checkpoint only, n = 4 at 10 and 20; two seeds each.
    assert len(frame) == 4 * 2 * (1 + 2)
    assert frame.groupby(["algorithm", "n_segments", "seed", "episodes_trained"]).size().eq(1).all()
    assert set(frame.loc[frame.n_segments == 3, "episodes_trained"]) == {20}
    assert set(frame.loc[frame.n_segments == 4, "episodes_trained"]) == {10, 20}
    assert list(frame["algorithm"].unique()) == list(TINY["learners"])  # the learners' order
    for column in ("n_segments", "seed", "episodes_trained"):
        assert frame[column].dtype == np.int64
    assert frame["success"].between(0, 1).all()
    assert frame["steps"].between(1, SHORT["max_episode_steps"]).all()
    # The shares are of 4 held-out episodes.
    assert ((frame["success"] * 4) % 1 == 0).all()


def test_a_checkpoint_is_the_prefix_of_a_longer_run(tiny_frame):
    alone = run_study(**TINY | {"n_segments": [4], "episodes": 10}, processes=1)
    early = tiny_frame[tiny_frame.episodes_trained == 10].reset_index(drop=True)
    pd.testing.assert_frame_equal(alone, early, check_exact=True)


def test_serial_and_two_processes_give_the_same_frame(tiny_frame):
    pd.testing.assert_frame_equal(run_study(**TINY, processes=2), tiny_frame, check_exact=True)


def test_the_random_floor_depends_on_the_split_only(tiny_frame):
    # random learns nothing: each checkpoint of a seed evaluates the same cells alike.
    floor = tiny_frame[tiny_frame.algorithm == "random"]
    assert floor.groupby(["n_segments", "seed"])["success"].nunique().eq(1).all()
    assert frame_columns_are_shares(floor)


def frame_columns_are_shares(frame):
    return frame["in_sample_success"].between(0, 1).all() and frame["success"].between(0, 1).all()


@pytest.mark.parametrize("n_segments", [3, 4, 6, 8])
def test_no_held_out_cell_is_ever_a_training_target(n_segments):
    splits = [target_split(n_segments, seed) for seed in range(SEEDS)]
    for training, held_out in splits:
        assert training and held_out
        assert not set(training) & set(held_out)
        assert len(held_out) == max(1, round(HELD_OUT_SHARE * (len(training) + len(held_out))))
    assert len({held for _, held in splits}) == SEEDS  # a split of its own per seed
    # Every target a run draws is a training cell: the model's draws, which the engine's equal.
    training, held_out = splits[3]
    arm = MultiJointRobot(
        **TASK | {"n_segments": n_segments, "algorithm": "random", "max_episode_steps": 2},
        target_cells=training, rng=3,
    )  # fmt: skip
    seen = set()
    for _ in range(400):
        seen.add(arm.target)
        arm.run_episodes(1)
    assert seen <= set(training)
    assert not seen & set(held_out)
    assert len(seen) > len(training) // 2


def test_the_study_trains_on_training_cells_and_evaluates_held_out_ones(monkeypatch):
    calls = []
    original = any_target.evaluate_compiled

    def spy(tables, targets, episodes, **params):
        calls.append((set(params["target_cells"]), set(targets)))
        return original(tables, targets, episodes, **params)

    monkeypatch.setattr(any_target, "evaluate_compiled", spy)
    frame = run_study(**TINY | {"n_segments": [3], "checkpoint_segments": []}, processes=1)
    assert len(calls) == 2 * len(frame)
    for (training, held_out), (same, inside) in zip(calls[::2], calls[1::2], strict=True):
        assert not training & held_out and same == training and inside == training


@pytest.mark.parametrize("algorithm", ["random", "rtd-sarsa-lambda", "jal"])
def test_a_study_row_is_the_mesa_models_evaluation_of_the_engines_tables(algorithm):
    """The study evaluates on the engine; a Mesa model holding the same tables agrees."""
    params = SHORT | {"algorithm": algorithm}
    job = any_target._Job(algorithm, tuple(sorted(params.items())), 4, 3, 40, 25)
    row = any_target._run_job(job)
    training, held_out = target_split(4, 3, params)
    model = trained_model(
        3, **params | {"n_segments": 4, "max_episodes": 40} | {"target_cells": training}
    )
    frame = model.evaluate(targets=held_out, episodes=25)
    inside = model.evaluate(targets=training, episodes=25)
    assert row["success"] == frame["Success"].mean()
    assert row["steps"] == frame["Steps"].mean()
    assert row["in_sample_success"] == inside["Success"].mean()
    assert row["in_sample_steps"] == inside["Steps"].mean()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"seeds": 0}, "seeds"),
        ({"seeds": [1, 1]}, "seeds"),
        ({"n_segments": []}, "n_segments"),
        ({"episodes": 0}, "episodes"),
        ({"checkpoint_every": 0}, "checkpoint_every"),
        ({"checkpoint_segments": [5]}, "checkpoint_segments"),
        ({"evaluation_episodes": 0}, "evaluation_episodes"),
        ({"processes": 0}, "processes"),
        ({"learners": {}}, "learners"),
        ({"learners": {"x": {"alpha": 0.1}}}, "learners"),
        ({"learners": {"x": {"algorithm": "nope"}}}, "algorithm"),
        ({"task": SHORT | {"cell_size": -1.0}}, "cell_size"),
    ],
)
def test_bad_input_is_refused_naming_the_parameter(change, message, monkeypatch):
    def never(job):  # nothing may start before every value is checked
        raise AssertionError("a run started")

    monkeypatch.setattr(any_target, "_run_job", never)
    with pytest.raises(ValueError, match=message) as error:
        run_study(**{"processes": 1} | TINY | change)
    assert "\n" not in str(error.value)


# --------------------------------------------------------------- engine tables in a model
@pytest.mark.parametrize("algorithm", ["independent-q", "rtd-sarsa-lambda", "jal", "local-joint"])
def test_engine_trained_evaluation_equals_the_mesa_trained_one(algorithm):
    params = SHORT | {"n_segments": 4, "algorithm": algorithm, "max_episodes": 15}
    mesa = run_arm(rng=5, **params)
    engine = trained_model(5, **params)
    assert_same_tables(tables_of(engine), tables_of(mesa))
    assert any(np.any(t) if not isinstance(t, list) else t for t in tables_of(engine))
    pd.testing.assert_frame_equal(
        engine.evaluate(episodes=6), mesa.evaluate(episodes=6), check_exact=True
    )


@pytest.mark.parametrize("algorithm", ["rtd-q", "jal"])
def test_evaluation_changes_no_q_value(algorithm):
    arm = trained_model(2, **SHORT | {"n_segments": 4, "algorithm": algorithm, "max_episodes": 15})
    before = tables_of(arm)
    first = arm.evaluate(episodes=5)
    assert_same_tables(tables_of(arm), before)
    # ... so a second evaluation sees the same values and gives the same frame.
    pd.testing.assert_frame_equal(arm.evaluate(episodes=5), first, check_exact=True)


def test_installed_tables_are_copies():
    params = SHORT | {"n_segments": 3, "algorithm": "independent-q", "max_episodes": 10}
    result = run_compiled(1, **params)
    arm = MultiJointRobot(rng=1, **params)
    install_tables(arm, result.tables)
    result.tables[0][:] = 99.0
    assert not (arm.learners[0].learner.values.array == 99.0).any()
    assert all(agent.learner.eligibility == {} for agent in arm.learners)


def test_install_tables_refuses_tables_that_do_not_fit():
    params = SHORT | {"n_segments": 4, "algorithm": "independent-q", "max_episodes": 3}
    tables = run_compiled(0, **params).tables
    arm = MultiJointRobot(rng=0, **params)
    with pytest.raises(ValueError, match=r"tables: 2 given, the model has 3"):
        install_tables(arm, tables[:2])
    with pytest.raises(ValueError, match=r"tables\[1\] must be a \(3456, 3\) array"):
        install_tables(arm, [tables[0], tables[1][:10], tables[2]])
    jal = MultiJointRobot(rng=0, **params | {"algorithm": "jal"})
    with pytest.raises(ValueError, match=r"tables\[0\] must be a JointTable"):
        install_tables(jal, tables[:1])
    # Nothing was installed by a refused call.
    assert not any(agent.learner.values.array.any() for agent in arm.learners)


# ------------------------------------------------------------------------------ the report
def synthetic_frame():
    rows = []
    shares = {"alpha": [0.9, 0.7, 0.8], "beta": [0.2, 0.4, 0.3]}
    for algorithm, values in shares.items():
        for n in (3, 4, 5):
            for seed, value in enumerate(values):
                for episodes in (500, 1000):
                    late = episodes == 1000
                    rows.append(
                        {
                            "algorithm": algorithm,
                            "n_segments": n,
                            "seed": seed,
                            "episodes_trained": episodes,
                            # The last checkpoint differs by size; the early one is 0.
                            "success": (value - 0.1 * (n - 4)) if late else 0.0,
                            "steps": 10.0 * n + seed if late else 99.0,
                            "in_sample_success": 1.0 if late else 0.0,
                            "in_sample_steps": 20.0,
                        }
                    )
    return pd.DataFrame(rows)


def test_the_markdown_numbers_come_from_the_frame():
    frame = synthetic_frame()
    text = markdown_section(frame, wall_seconds=123.4)
    mean, low, high = mean_ci([0.9, 0.7, 0.8], 0.0, 1.0)
    assert mean == pytest.approx(0.8) and low < 0.8 < high
    assert f"| alpha | 0.80 [{low:.2f}, {high:.2f}] | 1.00 [1.00, 1.00] | 41.0 | 3 |" in text
    assert "| beta | 0.30 [" in text
    assert "after 1,000 training episodes" in text
    assert "**met**; the best is alpha at 0.80" in text
    # The n_segments curve at the last checkpoint: alpha 0.9, 0.8, 0.7; beta 0.4, 0.3, 0.2.
    assert "| n = 3 | n = 4 | n = 5 |" in text
    assert "| alpha | 0.90 | 0.80 | 0.70 |" in text
    assert "| beta | 0.40 | 0.30 | 0.20 |" in text
    assert "The study took 123 s." in text
    # Change the frame and the text follows.
    lower = frame.assign(success=frame["success"] - 0.05)
    changed = markdown_section(lower)
    assert "**not met**; the best is alpha at 0.75" in changed
    assert "| alpha | 0.85 | 0.75 | 0.65 |" in changed
    assert "The study took" not in changed


def test_a_missing_size_shows_a_dash():
    frame = synthetic_frame()
    frame = frame[~((frame.algorithm == "beta") & (frame.n_segments == 5))]
    assert "| beta | 0.40 | 0.30 | – |" in markdown_section(frame)


def test_final_checkpoint_keeps_each_runs_last_episodes():
    frame = synthetic_frame()
    frame = frame[~((frame.n_segments == 3) & (frame.episodes_trained == 1000))]
    final = final_checkpoint(frame)
    assert set(final.loc[final.n_segments == 3, "episodes_trained"]) == {500}
    assert set(final.loc[final.n_segments != 3, "episodes_trained"]) == {1000}


def test_the_figure_has_a_line_per_algorithm_in_each_panel():
    figure = any_target.figure(synthetic_frame())
    assert isinstance(figure, Figure)
    left, right = figure.axes
    labels = [
        line.get_label() for line in right.get_lines() if not line.get_label().startswith("_")
    ]
    assert labels == ["alpha", "beta"]
    (alpha,) = [line for line in right.get_lines() if line.get_label() == "alpha"]
    assert list(alpha.get_xdata()) == [3, 4, 5]
    assert np.allclose(alpha.get_ydata(), [0.9, 0.8, 0.7])
    (early,) = [line for line in left.get_lines() if line.get_label() == "alpha"]
    assert list(early.get_xdata()) == [500, 1000]
    assert not math.isnan(early.get_ydata()[1])


@pytest.mark.parametrize(
    "argv",
    [
        ["--processes", "0"],
        ["--markdown", "/no/such/folder/A.md"],
        ["--out", "{file}"],
        ["--markdown", "{folder}"],
        ["--markdown", "{binary}"],
        ["--section", "a --> b"],
    ],
)
def test_the_command_refuses_bad_input_in_one_line_before_any_work(argv, tmp_path, capsys):
    from mesa_rtd_batch.any_target import main

    (tmp_path / "f").write_text("x")
    (tmp_path / "b.md").write_bytes(b"\xff\xfe\x00")
    argv = [a.format(file=tmp_path / "f", folder=tmp_path, binary=tmp_path / "b.md") for a in argv]
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("python -m mesa_rtd_batch.any_target: error: ")


def test_the_command_writes_its_section_and_keeps_the_rest(tmp_path, monkeypatch, capsys):
    import mesa_rtd_batch.any_target as module

    monkeypatch.setattr(module, "run_study", lambda processes: synthetic_frame())
    target = tmp_path / "R.md"
    target.write_text("# Reproduction\n\nthe paper's sweep\n")
    argv = ["--out", str(tmp_path / "o"), "--markdown", str(target), "--section", "Any target"]
    assert module.main(argv) == 0
    text = target.read_text()
    assert text.startswith("# Reproduction\n\nthe paper's sweep\n")
    assert "<!-- section: Any target -->\n## Any target\n" in text
    assert "--section 'Any target'" in text and "\n### n_segments = 4" in text
    assert module.main(argv) == 0
    assert target.read_text() == text


def test_the_command_refuses_a_dangling_markdown_link_before_making_out(tmp_path, capsys):
    from mesa_rtd_batch.any_target import main

    (tmp_path / "dangle.md").symlink_to(tmp_path / "missing" / "R.md")
    with pytest.raises(SystemExit) as stop:
        main(["--out", str(tmp_path / "made"), "--markdown", str(tmp_path / "dangle.md")])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a regular file" in err[0]
    assert not (tmp_path / "made").exists()
