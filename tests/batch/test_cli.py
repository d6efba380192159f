"""The mesa-rtd command: exit codes, one-line errors, files written, nothing clobbered."""

import concurrent.futures
import json
import subprocess
import sys

import pytest

from mesa_rtd_batch.cli import main

TINY = ["--algorithms", "rtd-q", "jal", "--segments", "3", "--seeds", "2", "--episodes", "3"]
FAST = ["--param", "max_episode_steps=100", "--processes", "1", "--quiet"]


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("command", [[], ["compare"], ["sweep"], ["report"]])
def test_help_everywhere(command):
    result = subprocess.run(
        [sys.executable, "-m", "mesa_rtd_batch.cli", *command, "--help"],
        capture_output=True,
        text=True,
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
    err = capsys.readouterr().err
    assert err == "mesa-rtd: error: --param alpha has an empty list of values\n"


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["sweep", "--seeds", "-1"], "mesa-rtd: error: --seeds: expected a number ≥ 1, got -1"),
        (["sweep", "--engine", "gpu"], "mesa-rtd: error: --engine: invalid choice: 'gpu'"),
        (["sweep", "--bogus"], "mesa-rtd: error: unrecognized arguments: --bogus"),
        (["report"], "mesa-rtd: error: the following arguments are required: data"),
        (["bogus"], "mesa-rtd: error: COMMAND: invalid choice: 'bogus'"),
    ],
)
def test_every_parse_error_is_one_line(argv, line, capsys):
    # The 6-line usage block before it buried the one line that says what is wrong.
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(line), err


def test_no_command_shows_the_usage(capsys):
    with pytest.raises(SystemExit) as info:
        main([])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: mesa-rtd") and "required: COMMAND" in err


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


# --- issue 12: the command line ------------------------------------------------------------

ONE = ["--algorithms", "rtd-q", "--segments", "3", "--seeds", "1", "--episodes", "2"]


def refused(argv, capsys, tmp_path, *needles):
    """Run ``argv`` into tmp_path/o: exit 2, one line naming every needle, nothing written."""
    out = tmp_path / "o"
    code, stdout, err = run([*argv, "--out", str(out), "--quiet", "--processes", "1"], capsys)
    assert code == 2, (stdout, err)
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, err
    assert not out.exists()
    return err


@pytest.mark.parametrize(
    ("toml", "needles"),
    [
        ("parameters = 5\n", ["parameters must be a table", "got int 5"]),
        ("[[parameters]]\nalpha = 0.1\n", ["parameters must be a table", "got list"]),
        ('parameters = "alpha"\n', ["parameters must be a table"]),
        ("algorithms = {a = 1}\n", ["algorithms must be a list", "table"]),
        ("n_segments = {three = 3}\n", ["n_segments must be a list"]),
        ("seeds = {a = 1}\n", ["seeds must be a list"]),
        ("[parameters]\nalpha = {low = 0.1}\n", ["alpha must be a list"]),
        ('algorithms = [["rtd-q"]]\n', ["algorithms", "unknown algorithm ['rtd-q']"]),
        ("algorithms = 5\n", ["algorithms", "unknown algorithm 5"]),
        ('n_segments = "3"\n', ["n_segments must be an integer"]),
        ("seeds = 2.5\n", ["seeds must be an integer"]),
        ("seeds = 10_000_000_000_000\n", ["seeds must be an integer in [1, 1000000]"]),
        ('episodes = "x"\n', ["episodes must be an integer"]),
        ("episodes = [1, 2]\n", ["episodes must be an integer"]),
        ("episodes = true\n", ["episodes must be an integer"]),
        ("[parameters]\nalpha = 1979-05-27\n", ["alpha must be a real number"]),
        ("n_segments = [3, 3]\n", ["n_segments must be distinct", "3"]),
        ('algorithms = ["jal", "jal"]\n', ["algorithms must be distinct", "'jal'"]),
        ("seeds = [4, 4]\n", ["seeds must be distinct"]),
        ("[parameters]\nalpha = [0.1, 0.1]\n", ["alpha must be distinct", "0.1"]),
        ("[parameters]\nalpha = [1, 1.0]\n", ["alpha must be distinct"]),
        ("[parameters]\ntarget = [[1, 8], [1, 8]]\n", ["target must be distinct", "[1, 8]"]),
    ],
)
def test_a_toml_key_of_the_wrong_type_or_repeated_values_are_one_line(
    toml, needles, tmp_path, capsys
):
    config = tmp_path / "sweep.toml"
    base = 'algorithms = ["rtd-q"]\nn_segments = [3]\nseeds = 1\nepisodes = 2\n'
    # a key given again later in the file would be invalid TOML: the case replaces the base's
    keys = {line.split("=")[0].strip() for line in toml.splitlines() if "=" in line}
    kept = [line for line in base.splitlines() if line.split("=")[0].strip() not in keys]
    config.write_text("\n".join(kept) + "\n" + toml)
    refused(["sweep", "--config", str(config)], capsys, tmp_path, *needles)


def test_a_binary_config_file_is_named_in_the_message(tmp_path, capsys):
    config = tmp_path / "sweep.toml"
    config.write_bytes(b"seeds = 1\n\xff\xfe\x00binary")
    refused(["sweep", "--config", str(config)], capsys, tmp_path, str(config), "not UTF-8")


def test_a_config_that_never_ends_is_refused_without_reading_it_all(tmp_path, capsys):
    # /dev/zero would be read forever; a large file stands in for it.
    config = tmp_path / "sweep.toml"
    config.write_bytes(b"#" * (2 << 20))
    refused(["sweep", "--config", str(config)], capsys, tmp_path, str(config), "larger than")


@pytest.mark.parametrize(
    ("flags", "needles"),
    [
        (["--algorithms", "rtd-q", "rtd-q"], ["algorithms must be distinct", "'rtd-q'"]),
        (["--segments", "3", "4", "3"], ["n_segments must be distinct", "3"]),
        (["--param", "alpha=0.1,0.2,0.1"], ["alpha must be distinct", "0.1"]),
        (["--param", "max_influence_distance=none,None"], ["max_influence_distance", "None"]),
        (["--param", "alpha=0.1", "--param", "alpha=0.2"], ["--param alpha is given twice"]),
    ],
)
def test_repeated_values_are_refused_like_repeated_seeds(flags, needles, tmp_path, capsys):
    argv = ["sweep", *ONE, *flags]
    refused(argv, capsys, tmp_path, *needles)


def test_absurd_process_counts_are_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as info:
        main(["sweep", *ONE, "--processes", "5000"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "at most 1024 workers" in err and err.count("\n") == 1


def test_processes_are_capped_at_the_runs_to_do(tmp_path, capsys, monkeypatch):
    from mesa_rtd_batch import executors

    started = []

    class SerialPool(concurrent.futures.Executor):
        """Records the pool size the executor asks for; runs the work here."""

        def __init__(self, processes):
            started.append(processes)

        def submit(self, function, *args):
            future = concurrent.futures.Future()
            future.set_result(function(*args))
            return future

    monkeypatch.setattr(executors, "_start_pool", SerialPool)
    argv = ["sweep", *ONE, "--seeds", "2", "--processes", "24", "--quiet"]
    code, stdout, err = run([*argv, "--out", str(tmp_path / "o")], capsys)
    assert code == 0, err
    assert started == [2]
    assert "2 local processes (capped at 2 runs)" in stdout
    # a resume with one run left starts no pool at all
    (tmp_path / "o" / "runs" / "run-000001.arrow").unlink()
    (tmp_path / "o" / "results.parquet").unlink()
    code, stdout, _ = run(["sweep", "--resume", "--processes", "24", "--quiet", "--out",
                           str(tmp_path / "o")], capsys)  # fmt: skip
    assert code == 0
    assert started == [2]
    assert "1 local process (capped at 1 run)" in stdout


def closed_port():
    import socket

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))  # bound, never listening: connections are refused
    return sock, sock.getsockname()[1]


def test_an_unreachable_scheduler_is_refused_at_once_leaving_nothing(tmp_path, capsys):
    pytest.importorskip("distributed")
    import time

    sock, port = closed_port()
    with sock:
        start = time.perf_counter()
        refused(
            ["sweep", *ONE, "--executor", "dask", "--scheduler", f"tcp://127.0.0.1:{port}"],
            capsys,
            tmp_path,
            f"--scheduler tcp://127.0.0.1:{port}",
            "cannot connect",
        )
    assert time.perf_counter() - start < 10  # 30 s before the fix


def test_a_silent_scheduler_is_refused_after_a_short_timeout(tmp_path):
    # Something listens but never speaks Dask: the Client's own timeout, shortened. In a child
    # process, since a refused Client leaves distributed's event loop unusable.
    pytest.importorskip("distributed")
    import socket
    import textwrap

    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        port = listener.getsockname()[1]
        out = tmp_path / "o"
        script = textwrap.dedent(f"""
            import sys
            from mesa_rtd_batch import executors
            from mesa_rtd_batch.cli import main
            executors.CONNECT_TIMEOUT = 1.0
            sys.exit(main({["sweep", *ONE, "--quiet", "--executor", "dask", "--scheduler",
                            f"tcp://127.0.0.1:{port}", "--out", str(out)]!r}))
        """)  # fmt: skip
        result = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, timeout=60
        )
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.startswith("mesa-rtd")]
    assert len(lines) == 1 and "no Dask scheduler answers there" in lines[0], result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists()


def test_a_log_gets_one_final_line_not_a_bar(tmp_path, capsys):
    # capsys's stderr is not a terminal, as a log file or a pipe is not
    code, _, err = run(["sweep", *ONE, "--seeds", "2", "--processes", "1", "--out",
                        str(tmp_path / "o")], capsys)  # fmt: skip
    assert code == 0
    assert "\r" not in err
    assert err.splitlines() == [err.strip()]
    assert err.startswith("mesa-rtd: 2/2 runs done in ") and err.strip().endswith(" s")


def test_a_terminal_still_gets_the_bar(tmp_path, capsys, monkeypatch):
    import io

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    code = main(["sweep", *ONE, "--seeds", "2", "--processes", "1", "--out", str(tmp_path / "o")])
    assert code == 0
    assert "\r" in terminal.getvalue() and "2/2" in terminal.getvalue()
    assert "runs done in" not in terminal.getvalue()


def test_no_csv_writes_parquet_only_and_removes_a_stale_csv(tmp_path, capsys):
    out = tmp_path / "run"
    code, _, _ = run(["sweep", *TINY, *FAST, "--out", str(out)], capsys)
    assert code == 0 and (out / "results.csv").exists()
    code, _, _ = run(["sweep", *TINY, *FAST, "--out", str(out), "--resume", "--no-csv"], capsys)
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert "results.parquet" in names and "results.csv" not in names
    # The report reads the Parquet file.
    code, _, _ = run(["report", str(out)], capsys)
    assert code == 0
