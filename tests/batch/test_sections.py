"""Sections of REPRODUCTION.md: each study rewrites its own and keeps the rest."""

import pytest

from mesa_rtd_batch import sections
from mesa_rtd_batch.cli import main

PAPER = "# Reproduction\n\n## The claims\n\ntext\n"


def test_a_section_is_appended_then_replaced_in_place():
    once = sections.with_section(PAPER, "Task variants", "## Task variants\n\nfirst\n")
    assert once.startswith(PAPER.rstrip("\n"))
    assert once.endswith(
        "<!-- section: Task variants -->\n## Task variants\n\nfirst\n"
        "<!-- end of section: Task variants -->\n"
    )
    both = sections.with_section(once, "Any target", "two\n")
    again = sections.with_section(both, "Task variants", "second\n")
    assert "first" not in again and "second" in again
    # Replaced where it was: before the section written after it.
    assert again.index("second") < again.index("two")


def test_regenerating_the_file_keeps_its_sections():
    old = sections.with_section(PAPER, "Task variants", "kept\n")
    new = sections.keep_sections(old, "# Reproduction\n\nnew text\n")
    assert "new text" in new and "kept" in new and "\ntext\n" not in new
    assert sections.keep_sections("", "x\n") == "x\n"


def test_a_report_becomes_a_section_one_heading_level_down():
    text = "# Title\n\n## What\n\n```bash\n# not a heading\n```\n\n### Under x\n"
    shown = sections.demote(text, "Task variants")
    assert shown.splitlines()[0] == "## Task variants"
    assert "### What" in shown and "#### Under x" in shown and "\n# not a heading" in shown


@pytest.mark.parametrize("name", ["", "  ", "a\nb", "x --> y", "A > B", "<b>"])
def test_bad_section_names_are_refused(name):
    with pytest.raises(ValueError, match="--section"):
        sections.check_name(name)


def test_the_report_writes_its_section_and_keeps_the_rest(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["sweep", "--algorithms", "rtd-q", "jal", "--segments", "3", "--seeds", "2"]
    argv += ["--episodes", "3", "--param", "max_episode_steps=60", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    target = tmp_path / "R.md"
    assert main(["report", str(out), "--reproduction", str(target)]) == 0
    paper = target.read_text()
    assert main(["report", str(out), "--reproduction", str(target), "--section", "Again"]) == 0
    text = target.read_text()
    assert text.startswith(paper.rstrip("\n"))
    assert "<!-- section: Again -->\n## Again\n" in text and "--section Again" in text
    # Regenerating the main text keeps the section.
    assert main(["report", str(out), "--reproduction", str(target)]) == 0
    assert target.read_text() == text
    capsys.readouterr()
    assert main(["report", str(out), "--section", "Again"]) == 2
    assert "--section names a section of --reproduction" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["a\rb", "a\u2028b", "a\x0bb", "x" * 201])
def test_names_that_would_not_read_back_as_one_line_are_refused(name):
    with pytest.raises(ValueError, match="--section"):
        sections.check_name(name)


@pytest.mark.parametrize(
    "text, message",
    [
        ("# Mine\n<!-- section: X -->\n## Precious\n", "section 'X' has no end marker"),
        (
            "<!-- section: X -->\na\n<!-- end of section: X -->\n"
            "<!-- section: X -->\nb\n<!-- end of section: X -->\n",
            "section 'X' appears twice",
        ),
        ("text\n<!-- end of section: X -->\n", "end marker of section 'X' without its start"),
    ],
)
def test_broken_markers_are_refused_before_anything_is_rewritten(text, message, tmp_path, capsys):
    with pytest.raises(ValueError, match=message):
        sections.check_markers(text, "--reproduction R.md")
    out = tmp_path / "run"
    argv = ["sweep", "--algorithms", "rtd-q", "--segments", "3", "--seeds", "1", "--episodes"]
    argv += ["2", "--param", "max_episode_steps=30", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    target = tmp_path / "R.md"
    target.write_text(text)
    capsys.readouterr()
    assert main(["report", str(out), "--reproduction", str(target), "--section", "X"]) == 2
    assert message in capsys.readouterr().err
    assert target.read_text() == text  # untouched


@pytest.mark.parametrize("name", ["results.csv", "sweep.json", "runs/run-000000.arrow"])
def test_the_sweeps_own_files_are_not_a_reproduction(name, tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["sweep", "--algorithms", "rtd-q", "--segments", "3", "--seeds", "1", "--episodes"]
    argv += ["2", "--param", "max_episode_steps=30", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    before = (out / name).read_bytes()
    capsys.readouterr()
    code = main(["report", str(out), "--reproduction", str(out / name), "--section", "Z"])
    assert code == 2 and "is a file of the sweep" in capsys.readouterr().err
    assert (out / name).read_bytes() == before
    assert main(["report", str(out), "--reproduction", str(out / "summary.csv")]) == 2


def test_a_sweep_without_rtd_runs_reports(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["sweep", "--algorithms", "hysteretic-q", "lenient-q", "--segments", "3", "--seeds"]
    argv += [
        "1",
        "--episodes",
        "2",
        "--param",
        "max_episode_steps=30",
        "--quiet",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert main(["report", str(out)]) == 0
    assert (out / "behaviour.png").exists()
