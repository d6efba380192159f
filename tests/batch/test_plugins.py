"""Rules of one's own from the command line: ``--plugin``, TOML ``plugins``, workers, resume.

The plugin is ``tests.plugins.hysteretic``, the README's hysteretic rule as a user writes it.
Every sweep of it is checked against the Mesa model run directly with the same parameters.
"""

import json
import subprocess
import sys

import pandas as pd
import pytest

import tests.plugins.hysteretic  # noqa: F401 — registers the rule in this process too
from mesa_rtd import QLearning, register_algorithm, registry
from mesa_rtd_batch.cli import main
from mesa_rtd_batch.runner import run_sweep
from mesa_rtd_batch.sweep import Sweep, load_plugins
from mesa_rtd_models.mjr.episodes import EPISODE_COLUMNS
from tests.helpers import REPO_ROOT, run_arm

PLUGIN = "tests.plugins.hysteretic"
NAME = "rtd-hysteretic-sarsa-lambda"
GRID = [
    "--algorithms", NAME, "rtd-sarsa-lambda",
    "--segments", "3", "4",
    "--seeds", "2",
    "--episodes", "4",
    "--param", "max_episode_steps=120",
    "--quiet",
]  # fmt: skip


def cli(*args):
    return [sys.executable, "-m", "mesa_rtd_batch.cli", *args]


def model_rows(algorithm, n_segments, seed, **params):
    arm = run_arm(
        algorithm=algorithm, n_segments=n_segments, rng=seed, max_episodes=4,
        max_episode_steps=120, **params,
    )  # fmt: skip
    return arm.datacollector.get_model_vars_dataframe()


def assert_rows_are_the_models(frame, **params):
    columns = list(EPISODE_COLUMNS)
    runs = frame.groupby("run")
    assert runs.ngroups == 8
    for _, run in runs:
        first = run.iloc[0]
        expected = model_rows(first.algorithm, int(first.n_segments), int(first.seed), **params)
        pd.testing.assert_frame_equal(
            run[columns].reset_index(drop=True),
            expected.reset_index(drop=True),
            check_exact=True,
            check_dtype=False,
        )
    # the registered rule is not the plain one: its rows differ
    ours = frame[frame.algorithm == NAME].reset_index(drop=True)
    plain = frame[frame.algorithm == "rtd-sarsa-lambda"].reset_index(drop=True)
    assert not ours[columns].equals(plain[columns])


def test_a_plugin_rule_is_swept_from_the_command_line_on_two_processes(tmp_path):
    out = tmp_path / "hysteretic"
    # A fresh interpreter: nothing is registered but what --plugin imports, and the two spawned
    # workers import it themselves.
    result = subprocess.run(
        cli("sweep", "--plugin", PLUGIN, *GRID, "--processes", "2", "--out", str(out)),
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert "2 local processes" in result.stdout
    assert json.loads((out / "sweep.json").read_text())["sweep"]["plugins"] == [PLUGIN]
    assert_rows_are_the_models(pd.read_parquet(out / "results.parquet"))


def test_a_plugin_rule_through_main_in_this_process(tmp_path, capsys):
    out = tmp_path / "main"
    code = main(["sweep", "--plugin", PLUGIN, *GRID, "--processes", "1", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert_rows_are_the_models(pd.read_parquet(out / "results.parquet"))


def test_resume_imports_the_stored_plugins_when_named(tmp_path):
    out = tmp_path / "resumed"
    first = subprocess.run(
        cli("sweep", "--plugin", PLUGIN, *GRID, "--processes", "1", "--out", str(out)),
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert first.returncode == 0, first.stderr
    whole = pd.read_parquet(out / "results.parquet")
    # As after a kill: two runs of the registered rule missing, no final tables.
    for run in (1, 2):
        (out / "runs" / f"run-{run:06d}.arrow").unlink()
    for name in ("results.parquet", "results.csv"):
        (out / name).unlink(missing_ok=True)
    again = cli("sweep", "--resume", "--out", str(out), "--processes", "2", "--quiet")
    # sweep.json is data: its plugins are imported only when the command line names them.
    refused = subprocess.run(again, cwd=REPO_ROOT, capture_output=True, text=True)
    assert refused.returncode == 2 and f"add --plugin {PLUGIN} if" in refused.stderr
    resumed = subprocess.run(
        [*again, "--plugin", PLUGIN], cwd=REPO_ROOT, capture_output=True, text=True
    )
    assert resumed.returncode == 0, resumed.stderr
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["runs_in_last_session"] == 2
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), whole)


def test_toml_plugins_key(tmp_path, capsys):
    config = tmp_path / "sweep.toml"
    config.write_text(
        f'plugins = ["{PLUGIN}"]\nalgorithms = ["{NAME}", "rtd-sarsa-lambda"]\n'
        "n_segments = [3, 4]\nseeds = 2\nepisodes = 4\n"
        "[parameters]\nmax_episode_steps = [120]\nalpha_decay = [0.5]\n"
    )
    out = tmp_path / "toml"
    argv = ["sweep", "--config", str(config), "--processes", "1", "--quiet", "--out", str(out)]
    code = main(argv)
    assert code == 0, capsys.readouterr().err
    frame = pd.read_parquet(out / "results.parquet")
    assert set(frame.alpha_decay) == {0.5}
    assert_rows_are_the_models(frame, alpha_decay=0.5)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["--plugin", "no_such_module_here", "--algorithms", "rtd-q"],
            "--plugin no_such_module_here: cannot import it (ModuleNotFoundError: No module named",
        ),
        (
            ["--plugin", "tests.helpers", "--algorithms", "not-registered-anywhere"],
            "algorithms: unknown algorithm 'not-registered-anywhere'; valid: rtd-q,",
        ),
        (["--param", "epsilon_decay=0.5,0"], "epsilon_decay must be in (0, 1], got 0.0"),
        (["--param", "alpha_min=0.2"], "alpha_min must be in [0, alpha] = [0, 0.1]"),
    ],
)
def test_bad_plugins_and_schedules_are_one_line_and_exit_2(argv, message, tmp_path, capsys):
    code = main(["sweep", *argv, "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_the_plugin_rule_sweeps_on_the_compiled_engine_with_the_models_rows(tmp_path):
    # The rule declares itself (its Rule, with its own step-size function): the engine runs it.
    out = tmp_path / "compiled"
    argv = ["sweep", "--plugin", PLUGIN, *GRID, "--engine", "compiled", "--processes", "1"]
    assert main([*argv, "--out", str(out)]) == 0
    assert_rows_are_the_models(pd.read_parquet(out / "results.parquet"))


def test_a_plugin_rule_that_does_not_declare_itself_is_refused_by_the_engine(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr(registry, "_registered", dict(registry._registered))

    class Undeclared(QLearning):
        def step_size(self, error):
            return self.alpha / 2

    register_algorithm("undeclared-half-q", Undeclared)
    code = main([
        "sweep", "--algorithms", "undeclared-half-q", "--engine", "compiled", "--quiet",
        "--out", str(tmp_path / "o"),
    ])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    assert "algorithm='undeclared-half-q': a rule registered with mesa_rtd" in err
    assert len(err.strip().splitlines()) == 1


def test_a_plugin_that_fails_while_importing_is_one_line(tmp_path, monkeypatch, capsys):
    (tmp_path / "clashing_rules.py").write_text(
        "from mesa_rtd import QLearning, register_algorithm\n"
        "register_algorithm('rtd-q', QLearning)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    code = main(["sweep", "--plugin", "clashing_rules", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert err == (
        "mesa-rtd: error: --plugin clashing_rules: cannot import it (ValueError: "
        "register_algorithm: 'rtd-q' is a built-in algorithm; choose another name)\n"
    )


def test_schedules_sweep_by_param(tmp_path, capsys):
    out = tmp_path / "schedules"
    code = main([
        "sweep", "--algorithms", "rtd-sarsa-lambda", "jal", "--segments", "3", "--seeds", "1",
        "--episodes", "6", "--param", "max_episode_steps=120", "--param",
        "epsilon_decay=1,0.5", "--param", "epsilon_min=0.05", "--engine", "compiled",
        "--processes", "1", "--quiet", "--out", str(out),
    ])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    frame = pd.read_parquet(out / "results.parquet")
    assert sorted(set(frame.epsilon_decay)) == [0.5, 1.0]
    for _, run in frame.groupby("run"):
        first = run.iloc[0]
        arm = run_arm(
            algorithm=first.algorithm, n_segments=3, rng=0, max_episodes=6, max_episode_steps=120,
            epsilon_decay=float(first.epsilon_decay), epsilon_min=0.05,
        )  # fmt: skip
        expected = arm.datacollector.get_model_vars_dataframe()
        pd.testing.assert_frame_equal(
            run[list(EPISODE_COLUMNS)].reset_index(drop=True),
            expected,
            check_exact=True,
            check_dtype=False,
        )


def test_a_rule_registered_at_run_time_is_not_in_spawned_workers(monkeypatch):
    # Why plugins are modules: a spawned worker starts clean and knows only what it imports.
    monkeypatch.setattr(registry, "_registered", dict(registry._registered))
    register_algorithm("registered-here-only", QLearning, family="independent")
    sweep = Sweep.create(
        algorithms=["registered-here-only"], n_segments=[3], seeds=2, episodes=2,
        parameters={"max_episode_steps": [50]},
    )  # fmt: skip
    assert len(run_sweep(sweep, processes=1, progress=False)) == 4  # here it runs
    with pytest.raises(ValueError, match=r"algorithm must be one of .*got 'registered-here-only'"):
        run_sweep(sweep, processes=2, progress=False)


def test_the_plugin_is_imported_in_dask_workers():
    distributed = pytest.importorskip("distributed")
    from mesa_rtd_batch.executors import DaskCluster

    sweep = Sweep.create(
        algorithms=[NAME, "rtd-sarsa-lambda"], n_segments=[3, 4], seeds=2, episodes=4,
        parameters={"max_episode_steps": [120]}, plugins=[PLUGIN],
    )  # fmt: skip
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):  # fmt: skip
        frame = run_sweep(sweep, executor=DaskCluster(client=client), progress=False)
    assert_rows_are_the_models(frame)


def test_plugins_in_the_sweeps_description_only_when_there_are_some():
    plain = Sweep.create(algorithms=["rtd-q"], n_segments=[3], seeds=1, episodes=1)
    assert "plugins" not in plain.to_dict()  # sweep.json as before plugins existed
    mine = Sweep.create(
        algorithms=[NAME], n_segments=[3], seeds=1, episodes=1, plugins=[PLUGIN, PLUGIN]
    )
    assert mine.plugins == (PLUGIN,)  # a module named twice is imported once
    assert mine.to_dict()["plugins"] == [PLUGIN]
    assert Sweep.from_dict(mine.to_dict()) == mine


@pytest.mark.parametrize(
    ("plugins", "error", "message"),
    [
        ("tests.plugins.hysteretic", TypeError, "plugins must be a list of module names"),
        ([7], ValueError, r"--plugin 7: not a module name"),
        (["a/b"], ValueError, r"--plugin 'a/b': not a module name"),
        ([".relative"], ValueError, r"not a module name"),
    ],
)
def test_bad_plugin_lists_are_refused(plugins, error, message):
    with pytest.raises(error, match=message):
        Sweep.create(algorithms=["rtd-q"], plugins=plugins)


def test_load_plugins_imports_once():
    load_plugins([PLUGIN, PLUGIN])  # already imported: nothing happens, nothing is refused
    assert NAME in registry.registered_algorithms()
