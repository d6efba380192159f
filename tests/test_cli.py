"""The mesa-rtd command: exit codes, one-line errors, files written, nothing clobbered."""

import json
import subprocess
import sys

import pytest

from batch.cli import main

TINY = ["--algorithms", "rtd-q", "jal", "--segments", "3", "--seeds", "2", "--episodes", "3"]
FAST = ["--param", "max_episode_steps=100", "--processes", "1", "--quiet"]


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("command", [[], ["compare"], ["sweep"], ["report"]])
def test_help_everywhere(command):
    result = subprocess.run(
        [sys.executable, "-m", "batch.cli", *command, "--help"], capture_output=True, text=True
    )
    assert result.returncode == 0
    assert "usage: mesa-rtd" in result.stdout


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["sweep", "--algorithms", "rtd-q", "magic-q"], "unknown algorithm 'magic-q'"),
        (["sweep", "--param", "alpha=2"], "alpha must be in (0, 1]"),
        (["sweep", "--param", "speed=1,2"], "unknown model parameter 'speed'"),
        (["sweep", "--segments", "1"], "n_segments"),
        (["sweep", "--config", "no/such/file.toml"], "cannot read it"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    code, _, err = run([*argv, "--out", str(tmp_path / "o"), "--quiet"], capsys)
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_empty_parameter_list_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as info:
        main(["sweep", "--param", "alpha="])
    assert info.value.code == 2
    assert "empty list of values" in capsys.readouterr().err


def test_invalid_toml_and_unknown_keys(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("algorithms = [rtd-q\n")
    code, _, err = run(["sweep", "--config", str(bad), "--out", str(tmp_path / "o")], capsys)
    assert (code, "not valid TOML" in err) == (2, True)
    odd = tmp_path / "odd.toml"
    odd.write_text('algorithms = ["rtd-q"]\nspeed = 3\n')
    code, _, err = run(["sweep", "--config", str(odd), "--out", str(tmp_path / "o")], capsys)
    assert (code, "unknown sweep keys ['speed']" in err) == (2, True)


def test_sweep_then_report_writes_data_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, _ = run(["sweep", *TINY, *FAST, "--out", str(out)], capsys)
    assert code == 0, stdout
    assert {"results.parquet", "results.csv", "sweep.json"} <= {p.name for p in out.iterdir()}
    code, stdout, _ = run(["report", str(out), "--reproduction", str(tmp_path / "R.md")], capsys)
    assert code == 0
    for name in ["fig8_rtd_error", "success_convergence", "deadlock", "behaviour"]:
        for suffix, magic in ((".png", b"\x89PNG"), (".svg", b"<?xml")):
            data = (out / f"{name}{suffix}").read_bytes()
            assert data.startswith(magic) and len(data) > 5000
    text = (tmp_path / "R.md").read_text()
    assert "Verdict" in text and "(a)" in text and "(d)" in text
    assert "| rtd-q | 3 | 2 |" in (out / "summary.md").read_text()


def test_an_occupied_output_folder_is_never_clobbered(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "results.parquet").write_bytes(b"precious")
    code, _, err = run(["sweep", *TINY, *FAST, "--out", str(out)], capsys)
    assert code == 2
    assert "already holds files" in err and "--overwrite" in err
    assert (out / "results.parquet").read_bytes() == b"precious"
    code, _, _ = run(["sweep", *TINY, *FAST, "--out", str(out), "--overwrite"], capsys)
    assert code == 0
    assert (out / "results.parquet").read_bytes() != b"precious"


def test_report_of_a_folder_without_data(tmp_path, capsys):
    code, _, err = run(["report", str(tmp_path)], capsys)
    assert code == 2
    assert "no results.parquet" in err


def test_same_seeds_give_the_same_table(tmp_path, capsys):
    for name in ("a", "b"):
        assert run(["sweep", *TINY, *FAST, "--out", str(tmp_path / name)], capsys)[0] == 0
    a = (tmp_path / "a" / "results.csv").read_text()
    b = (tmp_path / "b" / "results.csv").read_text()
    assert a == b


def test_the_compiled_engine_from_the_command_line(tmp_path, capsys):
    for engine in ("mesa", "compiled"):
        argv = ["sweep", *TINY, *FAST, "--engine", engine, "--out", str(tmp_path / engine)]
        assert run(argv, capsys)[0] == 0
    mesa_rows = (tmp_path / "mesa" / "results.csv").read_text()
    assert mesa_rows == (tmp_path / "compiled" / "results.csv").read_text()
    code, _, err = run(
        ["sweep", *TINY, *FAST, "--engine", "compiled", "--param", "policy=softmax",
         "--out", str(tmp_path / "x")],
        capsys,
    )  # fmt: skip
    assert code == 2 and "policy='softmax'" in err and "use the Mesa model" in err


def test_compare_twice_into_its_folder_reuses_the_runs(tmp_path, capsys):
    out = tmp_path / "compare"
    argv = ["compare", *TINY, "--processes", "1", "--quiet", "--out", str(out)]
    assert run(argv, capsys)[0] == 0
    first = (out / "results.csv").read_text()
    code, stdout, _ = run(argv, capsys)
    assert code == 0 and "holds this comparison already" in stdout
    assert json.loads((out / "sweep.json").read_text())["runs_in_last_session"] == 0
    assert (out / "results.csv").read_text() == first
    # another grid into the same folder is still refused
    other = ["compare", *TINY, "--seeds", "3", "--processes", "1", "--quiet", "--out", str(out)]
    code, _, err = run(other, capsys)
    assert code == 2 and "already holds files" in err
