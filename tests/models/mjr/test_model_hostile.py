"""Hostile input and invariants, as properties: hundreds of random parameter sets.

Every parameter set is either refused up front with ValueError/TypeError naming a parameter, or
accepted and runs a bounded number of steps with finite values everywhere.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from batch.cli import main
from mesa_rtd import DenseQTable, Feedback, influence_weight
from mesa_rtd.td import RULES
from models.mjr import ALGORITHMS, MultiJointRobot

junk = st.one_of(st.none(), st.text(max_size=3), st.booleans(), st.lists(st.integers(), max_size=2))
unit = st.one_of(
    st.sampled_from([0.0, 1.0, 0.5, 1e-9, 1 - 1e-9]),
    st.floats(-0.5, 1.5),
    st.sampled_from([math.nan, math.inf, -math.inf]),
)
PARAMETERS = {
    "n_segments": st.one_of(st.integers(-1, 9), st.floats(0, 9), junk),
    "algorithm": st.one_of(st.sampled_from(sorted(ALGORITHMS)), st.text(max_size=8)),
    "alpha": unit,
    "gamma": unit,
    "trace_decay": unit,
    "influence_decay": unit,
    "epsilon": unit,
    "target": st.one_of(
        st.none(),
        st.just("random"),
        st.tuples(st.integers(-3, 25), st.integers(-3, 25)),
        junk,
    ),
    "grid_size": st.one_of(st.integers(-1, 40), junk),
    "segment_length": st.one_of(st.floats(-1, 3), st.sampled_from([1e-300, 1e300, math.nan])),
    "max_episode_steps": st.one_of(st.integers(-1, 60), junk),
    "max_episodes": st.integers(-1, 4),
    "rtd_error_limit": st.one_of(st.none(), st.floats(-1, 2), st.just(math.nan)),
    "max_influence_distance": st.one_of(st.none(), st.integers(-2, 5)),
    "traces": st.sampled_from(["accumulating", "replacing", "dutch"]),
    "policy": st.sampled_from(["epsilon-greedy", "softmax", "greedy"]),
    "temperature": st.one_of(st.floats(-1, 5), st.just(math.inf)),
    "joint_rule": st.sampled_from([*RULES, "td"]),
}


closed_unit = st.one_of(st.sampled_from([0.0, 1.0, 1e-9, 1 - 1e-9]), st.floats(0, 1))
VALID = {
    "n_segments": st.integers(2, 8),
    "algorithm": st.sampled_from(sorted(ALGORITHMS)),
    "alpha": st.one_of(st.sampled_from([1.0, 1e-9]), st.floats(1e-6, 1)),
    "gamma": closed_unit,
    "trace_decay": closed_unit,
    "influence_decay": closed_unit,
    "epsilon": closed_unit,
    "target": st.sampled_from([None, "random"]),
    "grid_size": st.integers(2, 40),
    "segment_length": st.floats(1e-3, 1e3),
    "max_episode_steps": st.integers(1, 80),
    "max_episodes": st.integers(1, 5),
    "rtd_error_limit": st.one_of(st.none(), st.floats(0, 2)),
    "max_influence_distance": st.one_of(st.none(), st.integers(0, 5)),
    "traces": st.sampled_from(["accumulating", "replacing"]),
    "policy": st.sampled_from(["epsilon-greedy", "softmax"]),
    "temperature": st.floats(1e-3, 100),
    "joint_rule": st.sampled_from(list(RULES)),
}


def all_values(arm):
    for agent in arm.learners:
        values = agent.learner.values
        if isinstance(values, DenseQTable):
            yield from values.array.ravel().tolist()
        else:
            yield from (value for _, _, value in values.items())
        yield from agent.learner.eligibility.values()


def run_bounded(arm):
    steps = min(arm.max_episodes * arm.max_episode_steps, 250)
    for _ in range(steps):
        arm.step()
    values = list(all_values(arm))
    assert all(math.isfinite(v) for v in values)
    assert math.isfinite(arm.episode.rtd_error_sum)
    assert all(math.isfinite(c) for point in arm.joint_positions for c in point)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.fixed_dictionaries({}, optional=PARAMETERS))
def test_model_refuses_clearly_or_runs_finite(kwargs):
    try:
        arm = MultiJointRobot(rng=0, **kwargs)
    except (ValueError, TypeError) as error:
        message = str(error)
        assert any(name in message for name in kwargs), message
        return
    run_bounded(arm)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.fixed_dictionaries({}, optional=VALID), st.integers(0, 2**32 - 1))
def test_any_valid_parameters_run_finite(kwargs, seed):
    # Some valid-looking combinations are still refused (a grid too coarse for a random
    # target); a refusal must then name what is wrong.
    try:
        arm = MultiJointRobot(rng=seed, **kwargs)
    except ValueError as error:
        assert "target" in str(error), error
        return
    run_bounded(arm)


@pytest.mark.parametrize("algorithm", sorted(ALGORITHMS))
@pytest.mark.parametrize("epsilon", [0.0, 1.0])
def test_extreme_learning_parameters_stay_finite(algorithm, epsilon):
    arm = MultiJointRobot(
        n_segments=6,
        algorithm=algorithm,
        alpha=1.0,
        gamma=1.0,
        trace_decay=1.0,
        influence_decay=1.0,
        epsilon=epsilon,
        rng=1,
        max_episodes=4,
        max_episode_steps=500,
    )
    arm.run_model()
    assert all(math.isfinite(v) for v in all_values(arm))


def test_an_overshooting_step_is_scaled_back_by_hand():
    # α = 1 and two messages of weight 1: Σ rate = 2 > 1, so the summed step is halved.
    # Q = 0; errors 2 − 0 = 2 and 4 − 0 = 4 (γ·0 next values): unscaled ΔQ = 6, scaled ΔQ = 3.
    values = DenseQTable(1, 1)
    learner = RULES["q"](values, alpha=1.0, gamma=0.5)
    learner.start(0, 0)
    learner.receive(Feedback(2.0, 0.0, 0.0))
    learner.receive(Feedback(4.0, 0.0, 0.0))
    learner.learn()
    assert values.array[0, 0] == 3.0
    # at α = 0.25 the gain is 0.5: no scaling, ΔQ = 0.25·(2 − 3) + 0.25·(4 − 3) = 0
    learner.alpha = 0.25
    learner.start(0, 0)
    learner.receive(Feedback(2.0, 0.0, 0.0))
    learner.receive(Feedback(4.0, 0.0, 0.0))
    learner.learn()
    assert values.array[0, 0] == 3.0


options = st.lists(
    st.one_of(
        st.tuples(
            st.just("--algorithms"), st.lists(st.sampled_from([*ALGORITHMS, "x"]), max_size=2)
        ),
        st.tuples(
            st.just("--segments"), st.lists(st.sampled_from(["1", "2", "3", "x", "-4"]), max_size=2)
        ),
        st.tuples(st.just("--seeds"), st.lists(st.sampled_from(["0", "1", "2", "a"]), max_size=1)),
        st.tuples(
            st.just("--episodes"), st.lists(st.sampled_from(["0", "1", "2", "-1"]), max_size=1)
        ),
        st.tuples(
            st.just("--processes"), st.lists(st.sampled_from(["0", "1", "x", "5000"]), max_size=1)
        ),
        st.tuples(
            st.just("--param"),
            st.lists(
                st.sampled_from(
                    [
                        "alpha=0.5",
                        "alpha=2",
                        "gamma=",
                        "speed=1",
                        "epsilon=1,0",
                        "=3",
                        "alpha=1,1.0",
                    ]
                ),
                max_size=2,
            ),
        ),
    ),
    max_size=4,
)


@settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(options)
def test_cli_refuses_clearly_or_succeeds(tmp_path_factory, chosen):
    out = tmp_path_factory.mktemp("cli") / "out"
    argv = ["sweep", "--out", str(out), "--quiet", "--param", "max_episode_steps=20"]
    argv += ["--segments", "3", "--seeds", "1", "--episodes", "1", "--processes", "1"]
    for flag, values in chosen:
        argv += [flag, *values]
    try:
        code = main(argv)
    except SystemExit as exit:  # argparse's own refusals
        assert exit.code == 2
        assert not out.exists()
        return
    assert code in (0, 2)
    if code == 2:
        assert not out.exists()  # refused before anything was written
    else:
        assert (out / "results.parquet").is_file()


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 30), st.floats(0, 1))
def test_influence_weight_is_decay_to_the_distance_minus_one(distance, decay):
    assert influence_weight(distance, decay) == decay ** (distance - 1)


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from([("sarsa-lambda", "sarsa"), ("watkins-q-lambda", "q"), ("peng-q-lambda", "q")]),
    st.integers(0, 2**32 - 1),
    st.sampled_from(["accumulating", "replacing"]),
)
def test_lambda_zero_is_the_one_step_rule(pair, seed, traces):
    tables = []
    for name in pair:
        rng = np.random.default_rng(seed)
        values = DenseQTable(4, 3)
        learner = RULES[name](values, alpha=0.3, gamma=0.9, trace_decay=0.0, traces=traces)
        for _ in range(50):
            learner.start(int(rng.integers(4)), int(rng.integers(3)), bool(rng.random() < 0.7))
            for _ in range(int(rng.integers(1, 4))):
                learner.receive(Feedback(*rng.normal(size=3).tolist()), float(rng.random()))
            learner.learn()
        tables.append(values.array)
    assert np.array_equal(tables[0], tables[1])


class Watched:
    """An action-value store that only its owner may touch, checked at every call."""

    def __init__(self, table, owner, acting):
        self._table, self._owner, self._acting = table, owner, acting

    def __getattr__(self, name):
        attribute = getattr(self._table, name)
        if not callable(attribute):
            return attribute

        def checked(*args, **kwargs):
            assert self._acting and self._acting[-1] is self._owner, (
                f"{name}() on the table of {self._owner!r} while "
                f"{self._acting[-1] if self._acting else 'the model'!r} acts"
            )
            return attribute(*args, **kwargs)

        return checked


AGENT_METHODS = ("choose", "perform", "feedback", "environment_feedback", "receive", "learn")


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from(sorted(set(ALGORITHMS) - {"jal"})),
    st.integers(2, 7),
    st.integers(0, 2**32 - 1),
)
def test_a_segment_reads_other_segments_only_through_feedback(algorithm, n_segments, seed):
    arm = MultiJointRobot(
        n_segments=n_segments, algorithm=algorithm, rng=seed, max_episode_steps=40
    )
    acting = []
    for agent in arm.learners:
        for name in AGENT_METHODS:
            method = getattr(agent, name)

            def as_agent(*args, _method=method, _agent=agent, **kwargs):
                acting.append(_agent)
                try:
                    return _method(*args, **kwargs)
                finally:
                    acting.pop()

            setattr(agent, name, as_agent)
        agent.learner.values = Watched(agent.learner.values, agent, acting)
    for _ in range(120):
        arm.step()


def toml_value(value):
    """A value as TOML text (inline tables for dicts)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    return str(value)  # a TOML literal such as a date


scalar = st.one_of(
    st.integers(-2, 4),
    st.sampled_from([0.5, 1.5, True, False, "rtd-q", "jal", "x", "1979-05-27"]),
)
shaky = st.one_of(
    scalar,
    st.lists(scalar, max_size=2),
    st.dictionaries(st.sampled_from(["a", "alpha"]), scalar, max_size=1),
)
SWEEP_KEYS = {
    "algorithms": st.one_of(shaky, st.lists(st.sampled_from(["rtd-q", "jal"]), max_size=2)),
    "n_segments": st.one_of(shaky, st.lists(st.sampled_from([3, 1]), max_size=2)),
    "seeds": st.one_of(shaky, st.sampled_from([1, 2, [0, 1], [1, 1]])),
    "episodes": st.sampled_from([1, 2, 0, -1, "2", [1], 2.0, True, {"a": 1}]),
    "parameters": st.one_of(
        shaky,
        st.dictionaries(
            st.sampled_from(["alpha", "gamma", "speed", "rng", "target"]),
            st.one_of(shaky, st.lists(st.sampled_from([0.1, 0.5, 2.0]), max_size=2)),
            max_size=1,
        ),
    ),
    "junk": scalar,
}


@settings(
    max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.fixed_dictionaries({}, optional=SWEEP_KEYS),
    st.sampled_from(["text", "bytes", "below-a-file"]),
    st.binary(max_size=40),
)
def test_cli_config_files_are_refused_in_one_line_or_run(
    tmp_path_factory, capsys, document, how, noise
):
    capsys.readouterr()
    folder = tmp_path_factory.mktemp("config")
    config = folder / "sweep.toml"
    # small defaults for the keys the document leaves out: a sweep that runs stays short
    small = {"algorithms": ["rtd-q"], "n_segments": [3], "seeds": 1, "episodes": 1}
    document = {**small, **document}
    text = "\n".join(f"{k} = {toml_value(v)}" for k, v in document.items())
    if how == "bytes":
        config.write_bytes(text.encode() + b"\n" + noise + b"\xff" * (not noise.isascii()))
    else:
        config.write_text(text)
    if how == "below-a-file":
        (folder / "file").write_text("x")
        out = folder / "file" / "out"
    else:
        out = folder / "out"
    argv = ["sweep", "--config", str(config), "--out", str(out), "--quiet", "--processes", "1"]
    argv += ["--param", "max_episode_steps=20"]  # overrides the file's: keeps each run short
    code = main(argv)  # never raises: a refusal is exit code 2
    _, err = capsys.readouterr()
    event(f"exit {code}")
    assert code in (0, 2)
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
        assert err.startswith("mesa-rtd: error: ")
        assert not out.exists()  # nothing half-written
    else:
        assert (out / "results.parquet").is_file()
        assert not [p for p in out.rglob("*.tmp")]
