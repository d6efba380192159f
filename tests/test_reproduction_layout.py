"""REPRODUCTION.md reads top down: the verdicts, short tables, the long ones in files beside it."""

import re

from tests.helpers import REPO_ROOT

PATH = REPO_ROOT / "REPRODUCTION.md"
TEXT = PATH.read_text(encoding="utf-8")
#: Well under the 100 KB a reader can scroll through; it was 554 KB with every per-cell table.
LIMIT = 100_000


def test_reproduction_is_short_enough_to_read():
    assert len(TEXT.encode("utf-8")) < LIMIT


def test_it_opens_with_the_verdicts():
    first = next(line for line in TEXT.splitlines() if line.startswith("## "))
    assert first == "## Verdicts"
    assert TEXT.index("<!-- section: Verdicts -->") < TEXT.index("## What was run")


def test_every_csv_it_names_is_linked_and_exists():
    # A file named in the text (`comparisons.csv`) must be a link to a file that exists, so the
    # tables moved out of the file can be found from it.
    named = set(re.findall(r"`([\w.-]+\.csv)`", TEXT))
    linked = re.findall(r"\[`([\w.-]+\.csv)`\]\(([^)\s]+)\)", TEXT)
    assert named, "REPRODUCTION.md names no CSV file"
    assert named <= {name for name, _ in linked}, named - {name for name, _ in linked}
    for name, target in linked:
        assert target.endswith(name), (name, target)
        assert (REPO_ROOT / target).is_file(), target


def test_no_table_is_longer_than_a_screen_or_two():
    rows, longest = 0, 0
    for line in TEXT.splitlines():
        rows = rows + 1 if line.startswith("|") else 0
        longest = max(longest, rows)
    assert longest <= 80
