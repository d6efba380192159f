"""`mesa-rtd report` checks its input: one line and exit 2, before any file is written."""

import json
import os
import shutil

import pandas as pd
import pytest

from mesa_rtd_batch.cli import main
from mesa_rtd_batch.report import write_report
from mesa_rtd_batch.runner import run_sweep
from mesa_rtd_batch.sweep import Sweep

SMALL = {
    "algorithms": ["rtd-q"],
    "n_segments": [3],
    "seeds": 2,
    "episodes": 3,
    "parameters": {"max_episode_steps": [100]},
}
REPORT_FILES = {"summary.md", "summary.csv", "runs.csv", "behaviour.png", "deadlock.svg"}


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "out"
    run_sweep(Sweep.create(**SMALL), out=out, progress=False)
    return out


@pytest.fixture
def folder(stored, tmp_path):
    return shutil.copytree(stored, tmp_path / "sweep")


def report(argv, capsys):
    code = main(["report", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def rows(folder):
    return pd.read_parquet(folder / "results.parquet")


def write_rows(folder, frame):
    frame.to_parquet(folder / "results.parquet", index=False)


def meta(folder):
    return json.loads((folder / "sweep.json").read_text())


def write_meta(folder, document):
    (folder / "sweep.json").write_text(json.dumps(document))


def edit_sweep(**change):
    def edit(folder):
        document = meta(folder)
        document["sweep"].update(change)
        write_meta(folder, document)

    return edit


def edit_meta(**change):
    def edit(folder):
        write_meta(folder, {**meta(folder), **change})

    return edit


def drop_columns(*names):
    return lambda folder: write_rows(folder, rows(folder).drop(columns=list(names)))


def bytes_of(name, data):
    return lambda folder: (folder / name).write_bytes(data)


def as_text(column):
    def edit(folder):
        frame = rows(folder)
        frame[column] = frame[column].map({True: "yes", False: "no"})
        write_rows(folder, frame)

    return edit


def a_run_twice(folder):
    frame = rows(folder)
    write_rows(folder, pd.concat([frame, frame[frame["run"] == 0].assign(run=2)]))


def truncate(name):
    def edit(folder):
        data = (folder / name).read_bytes()
        (folder / name).write_bytes(data[: len(data) // 2])

    return edit


CORRUPTIONS = {
    # columns the analysis needs
    "no Deadlock column": (drop_columns("Deadlock"), "results.parquet lacks the columns Deadlock"),
    "no reporters": (
        drop_columns("Steps", "MeanRTDError"),
        "results.parquet lacks the columns Steps, MeanRTDError",
    ),
    "no swept parameter column": (
        drop_columns("max_episode_steps"),
        "results.parquet lacks the columns max_episode_steps",
    ),
    "Success as text": (as_text("Success"), "column Success must hold true/false"),
    # unreadable files
    "parquet of random bytes": (
        bytes_of("results.parquet", os.urandom(3000)),
        "results.parquet: cannot read it as Parquet",
    ),
    "truncated parquet": (truncate("results.parquet"), "cannot read it as Parquet"),
    "empty parquet": (bytes_of("results.parquet", b""), "cannot read it as Parquet"),
    "truncated JSON": (truncate("sweep.json"), "sweep.json: cannot read it as JSON"),
    "binary JSON": (bytes_of("sweep.json", b"\xff\xfe\x00\x81"), "cannot read it as JSON"),
    "JSON nested deep": (bytes_of("sweep.json", b"[" * 100_000), "cannot read it as JSON"),
    "JSON list": (bytes_of("sweep.json", b"[1, 2]"), "sweep.json holds no sweep description"),
    "no sweep.json": (lambda f: (f / "sweep.json").unlink(), "holds no sweep.json"),
    "sweep without seeds": (
        lambda f: write_meta(f, {**meta(f), "sweep": {"algorithms": ["rtd-q"]}}),
        "the sweep lacks the keys n_segments, seeds, episodes, parameters",
    ),
    "seeds not a list": (edit_sweep(seeds=2), "sweep.seeds must be a list"),
    # the two files come from different sweeps
    "other algorithms": (
        edit_sweep(algorithms=["jal"]),
        "algorithm is [rtd-q] in the data, [jal] in sweep.json",
    ),
    "other n_segments": (edit_sweep(n_segments=[4]), "n_segments is [3] in the data, [4]"),
    "other seeds": (edit_sweep(seeds=[0, 1, 2]), "seed is [0, 1] in the data, [0, 1, 2]"),
    "other parameter values": (
        edit_sweep(parameters={"max_episode_steps": [200]}),
        "max_episode_steps is [100] in the data, [200] in sweep.json",
    ),
    "other parameters": (
        edit_sweep(parameters={"alpha": [0.1]}),
        "results.parquet lacks the columns alpha",
    ),
    "a parameter sweep.json does not list": (
        edit_sweep(parameters={}),
        "the data vary max_episode_steps, sweep.json does not",
    ),
    "other episodes": (edit_sweep(episodes=5), "run 0 has 3 episodes in the data, sweep.json"),
    "other run count": (edit_meta(runs=3), "runs is 3, but its sweep's grid has 2 runs"),
    "more runs in the data": (a_run_twice, "the data hold 3 runs numbered 0…2"),
    "other row count": (edit_meta(rows=5), "the data hold 6 rows, sweep.json 5"),
}


@pytest.mark.parametrize("name", sorted(CORRUPTIONS))
def test_bad_input_is_one_line_and_exit_2_before_any_file(name, folder, tmp_path, capsys):
    corrupt, message = CORRUPTIONS[name]
    corrupt(folder)
    reproduction = tmp_path / "R.md"
    code, out, err = report([folder, "--reproduction", reproduction], capsys)
    assert code == 2, out
    assert err.count("\n") == 1 and err.startswith("mesa-rtd: error: "), err
    assert message in err
    assert "results.parquet" in err or "sweep.json" in err  # names the file
    assert not REPORT_FILES & {p.name for p in folder.iterdir()}
    assert not reproduction.exists()


def test_reproduction_needs_a_finished_sweep_json(folder, tmp_path, capsys):
    document = meta(folder)
    for key in ("rows", "wall_seconds"):
        del document[key]
    write_meta(folder, document)
    code, _, err = report([folder, "--reproduction", tmp_path / "R.md"], capsys)
    assert code == 2
    assert err.count("\n") == 1
    assert "sweep.json lacks rows, wall_seconds, which --reproduction needs" in err
    assert not (tmp_path / "R.md").exists()
    # the report alone does not need them
    code, _, _ = report([folder], capsys)
    assert code == 0


def test_where_the_report_cannot_go(folder, tmp_path, capsys):
    code, _, err = report([folder, "--reproduction", tmp_path / "no" / "R.md"], capsys)
    assert (code, err.count("\n")) == (2, 1)
    assert "--reproduction" in err and "no folder" in err
    (tmp_path / "file").write_text("")
    code, _, err = report([folder, "--out", tmp_path / "file"], capsys)
    assert (code, err.count("\n")) == (2, 1)
    assert "is a file, not a folder" in err
    assert not REPORT_FILES & {p.name for p in folder.iterdir()}


def test_extra_columns_are_allowed_and_guard_steps_totalled(folder, tmp_path, capsys):
    frame = rows(folder)
    frame["GuardSteps"] = 2  # a reporter another version of the model records
    write_rows(folder, frame)
    code, out, _ = report([folder, "--reproduction", tmp_path / "R.md"], capsys)
    assert code == 0
    assert "| guard steps (total) |" in out
    assert "| rtd-q | 3 | 2 |" in (folder / "summary.md").read_text()
    summary = pd.read_csv(folder / "summary.csv")
    assert summary["guard steps (total)"].tolist() == [2 * 6]


def test_a_parameter_swept_over_none_gets_its_own_rows(tmp_path):
    sweep = Sweep.create(**{**SMALL, "parameters": {"max_influence_distance": [None, 1]}})
    run_sweep(sweep, out=tmp_path, progress=False)
    result = write_report(tmp_path)
    assert result["summary"]["runs"].tolist() == [2, 2]  # one row of 4 runs before
    text = (tmp_path / "summary.md").read_text()
    assert "| rtd-q | 3 | 1.0 | 2 |" in text and "| rtd-q | 3 | None | 2 |" in text


def test_summary_csv_holds_numbers_and_the_markdown_the_text(folder, capsys):
    code, _, _ = report([folder], capsys)
    assert code == 0
    summary = pd.read_csv(folder / "summary.csv")
    for name in ("success rate", "converged", "final steps/episode", "final mean RTD error"):
        for column in (name, f"{name} low", f"{name} high"):
            assert pd.api.types.is_float_dtype(summary[column]), column
        assert (summary[f"{name} low"] <= summary[name]).all()
        assert (summary[name] <= summary[f"{name} high"]).all()
    assert "[" not in (folder / "summary.csv").read_text()
    # The Markdown table keeps the text form, built from the same numbers.
    text = (folder / "summary.md").read_text()
    low, high = summary["converged low"].iloc[0], summary["converged high"].iloc[0]
    estimate = summary["converged"].iloc[0]
    assert f"{estimate:.2f} [{low:.2f}, {high:.2f}]" in text


def test_the_summary_table_is_a_file_beside_reproduction_not_in_it(folder, tmp_path):
    reproduction = tmp_path / "R.md"
    write_report(folder, tmp_path / "report", reproduction=reproduction)
    text = reproduction.read_text()
    assert "| rtd-q | 3 | 2 |" not in text  # the table's row, in summary.md only
    for name in ("summary.csv", "runs.csv"):
        assert f"[`{name}`](report/{name})" in text
    # Named, not linked: the docs would take a link to a .md file for one to a page.
    assert "`summary.md`" in text and "](report/summary.md)" not in text


def test_relink_puts_a_stale_sections_summary_table_in_its_file(folder, tmp_path):
    from mesa_rtd_batch import report as module
    from mesa_rtd_batch.report import markdown_table, relink

    study = tmp_path / "study"
    write_report(folder, study)
    table = (study / "summary.md").read_text().strip()
    stale = f"## Old\n\n### Summary table\n\n{table}\n\n### Figures\n"
    other = "## Other\n\n### Summary table\n\n| a |\n|---|\n| 1 |\n"
    path = tmp_path / "R.md"
    path.write_text(
        "# R\n\n<!-- section: Old -->\n" + stale + "<!-- end of section: Old -->\n"
        "<!-- section: Other -->\n" + other + "<!-- end of section: Other -->\n"
    )
    assert relink(path, "Other", study) == [
        "Summary table: the section's table differs from the study's; left in place"
    ]
    assert relink(path, "Old", study) == ["Summary table: linked"]
    text = path.read_text()
    assert table not in text and "| 1 |" in text  # the other section's table is its own
    assert module.summary_links(lambda name: f"[`{name}`](study/{name})") in text
    assert markdown_table is module.markdown_table
    assert relink(path, "Old", study) == ["Summary table: no table under it (already linked?)"]


def test_relinks_command_refuses_a_missing_section_in_one_line(folder, tmp_path, capsys):
    from mesa_rtd_batch.report import main as relink_main

    path = tmp_path / "R.md"
    path.write_text("# R\n")
    with pytest.raises(SystemExit) as raised:
        relink_main([str(folder), "--section", "Nope", "--markdown", str(path)])
    err = capsys.readouterr().err
    assert raised.value.code == 2 and err.count("\n") == 1
    assert "holds no section 'Nope'" in err
    assert path.read_text() == "# R\n"
