"""A model of one's own (tests/plugins/minimal_model.py) through sweep, --resume, report, Dask."""

import json

import pandas as pd
import pytest

from mesa_rtd_batch.cli import main
from mesa_rtd_batch.protocol import DEFAULT_MODEL, load_model
from mesa_rtd_batch.runner import run_sweep
from mesa_rtd_batch.sweep import Sweep

MODEL = "tests.plugins.minimal_model:Bandit"
GRID = ["--algorithms", "independent-q", "random", "--segments", "1", "2", "--seeds", "3"]
GRID += ["--episodes", "30", "--param", "epsilon=0.2", "--quiet", "--processes", "1"]


def sweep(out, *extra):
    return main(["sweep", "--model", MODEL, *GRID, "--out", str(out), *extra])


def test_sweep_resume_and_report_of_a_model_of_ones_own(tmp_path, capsys):
    out = tmp_path / "bandit"
    assert sweep(out) == 0
    frame = pd.read_parquet(out / "results.parquet")
    assert list(frame.columns) == [
        "run", "algorithm", "n_agents", "seed", "epsilon", "Episode", "Reward", "Best",
    ]  # fmt: skip
    assert len(frame) == 2 * 2 * 3 * 30
    described = json.loads((out / "sweep.json").read_text())["sweep"]
    assert described["model"] == MODEL and described["n_agents"] == [1, 2]
    # A stored run removed, then finished by --resume with the stored sweep alone; the model's
    # module is code, imported only when the command line names it.
    (out / "runs" / "run-000004.arrow").unlink()
    resume = ["sweep", "--resume", "--out", str(out), "--quiet", "--processes", "1"]
    capsys.readouterr()
    assert main(resume) == 2
    assert "--plugin tests.plugins.minimal_model" in capsys.readouterr().err
    named = ["--plugin", "tests.plugins.minimal_model"]
    assert main([*resume, *named]) == 0
    assert pd.read_parquet(out / "results.parquet").equals(frame)
    capsys.readouterr()
    assert main(["report", str(out)]) == 2
    assert "--plugin tests.plugins.minimal_model" in capsys.readouterr().err
    assert main(["report", str(out), *named]) == 0
    printed = capsys.readouterr().out
    assert "Does every learner pull the paying arm?" in printed
    summary = pd.read_csv(out / "summary.csv")
    learned = summary[summary.algorithm == "independent-q"]["Best"]
    floor = summary[summary.algorithm == "random"]["Best"]
    assert (learned >= 0.6).all() and (floor == 0.0).all()  # the random floor never learns
    # As a section of a REPRODUCTION file, the rest of which is kept.
    reproduction = tmp_path / "R.md"
    reproduction.write_text("# Kept\n")
    argv = ["report", str(out), *named, "--reproduction", str(reproduction)]
    assert main([*argv, "--section", "Bandit"]) == 0
    text = reproduction.read_text()
    assert text.startswith("# Kept\n") and "<!-- section: Bandit -->\n## Bandit" in text
    assert "Does every learner pull the paying arm?" in text


def test_dask_runs_it_with_the_local_rows():
    distributed = pytest.importorskip("distributed")
    from mesa_rtd_batch.executors import DaskCluster

    grid = Sweep.create(
        algorithms=["independent-q", "rtd-q"], n_segments=[2], seeds=2, episodes=10, model=MODEL
    )
    local = run_sweep(grid, processes=1, progress=False)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):  # fmt: skip
        frame = run_sweep(grid, executor=DaskCluster(client=client), progress=False)
    pd.testing.assert_frame_equal(frame, local)


@pytest.mark.parametrize(
    ("model", "message"),
    [
        ("nocolon", "give MODULE:CLASS"),
        ("no_such_module_x:Model", "cannot import no_such_module_x"),
        ("tests.plugins.minimal_model:Nope", "has no class Nope"),
        ("tests.plugins.minimal_model:Arm", "lacks sweep_size, episode_reporters"),
        ("tests.plugins.minimal_model:Broken", "raised ZeroDivisionError: a bug of its own"),
    ],
)
def test_bad_models_are_refused_in_one_line(model, message, tmp_path, capsys):
    assert main(["sweep", "--model", model, "--out", str(tmp_path / "x"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_the_arm_answers_the_protocol_and_stays_the_default():
    arm = load_model(DEFAULT_MODEL)
    assert arm.sweep_size == "n_segments" and "compiled" in arm.engines
    assert "model" not in Sweep.create(n_segments=[3], seeds=1, episodes=1).to_dict()


def test_the_readme_sweeps_the_games_as_written(tmp_path, monkeypatch, capsys):
    import re
    import shlex

    from tests.helpers import REPO_ROOT

    text = (REPO_ROOT / "docs" / "how-to" / "sweeps.md").read_text()
    block = re.search(r"## Another model\n.*?```bash\n(.*?)```", text, re.S).group(1)
    commands = [shlex.split(line) for line in block.replace("\\\n", " ").splitlines() if line]
    monkeypatch.chdir(REPO_ROOT)  # the config path is the repository's
    out = tmp_path / "games"
    for command in commands:
        assert command[0] in ("mesa-rtd", ".venv/bin/mesa-rtd")
        argv = [str(out) if arg == "out/games" else arg for arg in command[1:]]
        assert main(argv) == 0
    assert "Is the greedy joint action optimal" in capsys.readouterr().out
    summary = pd.read_csv(out / "summary.csv")
    assert set(summary["game"]) == {
        "climbing", "penalty", "partially-stochastic-climbing", "stochastic-climbing",
    }  # fmt: skip
