"""The compiled engine's Python side: what a run's parameters become, and what it returns.

Holds the records the kernels read (:class:`Params`, :class:`Tables`) and how a model's parameters
fill them, the checks that refuse what the engine does not implement, and the results
(:class:`EngineResult`, :class:`JointTable`). It takes a built model and imports none:
:func:`mesa_rtd_models.mjr.engine.check_supported` builds one.
"""

from __future__ import annotations

import numbers
from collections import namedtuple
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from mesa_rtd.activation import Schedule
from mesa_rtd.compiled import tables
from mesa_rtd.rules import Rule, rule_of
from mesa_rtd_models.mjr.agents import DifferenceRewardSegment, Segment
from mesa_rtd_models.mjr.engine_parts import _FLOAT_COLUMNS, _INT_COLUMNS, _UPDATES
from mesa_rtd_models.mjr.episodes import EPISODE_COLUMNS
from mesa_rtd_models.mjr.physics import COS, N_ACTIONS, SIN, TURN
from mesa_rtd_models.mjr.world import (
    GrandPrixReward,
    LinkOrientation,
    Pose,
    PredecessorAction,
    SparseReward,
    StepCostReward,
    TargetRelative,
)

__all__ = ["MAX_JOINT_SEGMENTS", "EngineResult", "JointTable", "Params", "Tables"]

if TYPE_CHECKING:
    from mesa_rtd_models.mjr.model import MultiJointRobot

#: The codes physics.encode_state and physics.step_reward take, by encoder and reward class.
_ENCODERS = {cls: cls.code for cls in (LinkOrientation, Pose, TargetRelative, PredecessorAction)}
_REWARDS = {cls: cls.code for cls in (GrandPrixReward, SparseReward, StepCostReward)}


def _states_per_word(n_states: int) -> int:
    """How many states of ``n_states`` values one int64 holds packed (n_states^k < 2^63)."""
    k = 0
    while n_states ** (k + 1) < 2**63:
        k += 1
    return k


#: Segment states packed per int64 word of a joint state (72^10 < 2^63).
_STATES_PER_WORD = _states_per_word(TURN)
#: Most segments a JAL arm may have: its joint state must fit in two words.
MAX_JOINT_SEGMENTS = 2 * _STATES_PER_WORD + 1

#: The numbers of a run the kernels read (a record of scalars).
Params = namedtuple(
    "Params",
    [
        "joint", "simultaneous", "split_reward", "max_distance", "sarsa_style", "trace_mode",
        "peng", "replacing", "alpha", "gamma", "trace_decay", "epsilon", "n_states",
        "states_per_word", "encoder", "reward", "base_x", "base_y", "segment_length",
        "cell_size", "grid_size", "turn", "random_target", "random_pose", "target_c",
        "target_r", "max_episode_steps", "max_episodes", "use_limit", "limit", "window",
        "cutoff", "learns", "terminal_feedback", "action_noise", "every_agent",
        "epsilon_decay", "epsilon_min", "alpha_decay", "alpha_min", "update", "plain_step",
        "step_parameters",
        "max_temperature", "temperature_decay", "moderation", "diffusion", "initial_value",
        "difference", "next_decision", "modular", "n_environment", "torque_budget",
        "torque_penalty", "listed_targets", "credit", "cycle_targets",
    ],
)  # fmt: skip
#: The tables of a run: the initial pose, cos and sin of the headings, the reward's parameters,
#: the feedback schedule's arrays (mesa_rtd.activation.Schedule; empty for the joint learner),
#: the listed target cells, and the Q-tables the learners start from (empty: the initial
#: value; an evaluation's are a trained run's, :func:`_initial_tables`).
Tables = namedtuple(
    "Tables",
    "initial_headings cos_t sin_t reward_params order hears start senders receivers weights "
    "target_cells initial_q initial_rows",
)
# The learners' state is kept in plain arrays indexed by the fields below: a numba record of
# arrays costs an atomic incref and decref on every access to a member, which outweighed the
# arithmetic many times over.


@dataclass(frozen=True)
class JointTable:
    """The written entries of JAL's sparse joint table, in ``SparseQTable.items()`` order.

    Kept as arrays, since a long run writes hundreds of thousands of entries.

    Attributes:
        states: ``(n_entries, n_segments − 1)`` joint states, one segment state per column.
        actions: The composite action of each entry.
        values: Its value.
    """

    states: np.ndarray
    actions: np.ndarray
    values: np.ndarray

    def items(self) -> Iterator[tuple[tuple[int, ...], int, float]]:
        """Every written ``(joint_state, composite_action, value)``, as the model lists them."""
        states = map(tuple, self.states.tolist())
        return zip(states, self.actions.tolist(), self.values.tolist(), strict=True)

    def to_dict(self) -> dict[tuple[tuple[int, ...], int], float]:
        """``{(joint_state, composite_action): value}``."""
        return {(state, action): value for state, action, value in self.items()}

    def __len__(self) -> int:
        return len(self.actions)


@dataclass(frozen=True)
class EngineResult:
    """A finished run of the compiled engine.

    Attributes:
        episodes: One row per finished episode with the model's reporter columns and dtypes
            (``MultiJointRobot.datacollector.get_model_vars_dataframe()``).
        tables: The final Q-tables, one per learner, root first: ``(n_states, N_ACTIONS)``
            float arrays (``DenseQTable.array``), or for ``jal`` one :class:`JointTable`.
        rng_state: The generator's ``bit_generator.state`` after the run (the model's
            ``model.rng.bit_generator.state`` after ``run_model()``).
    """

    episodes: pd.DataFrame
    tables: list[Any]
    rng_state: dict[str, Any]


# ------------------------------------------------------------------------------ the Python API
def _refuse(parameter: str, value: Any, reason: str) -> ValueError:
    return ValueError(
        f"{parameter}={value!r}: {reason}; the compiled engine does not implement it, "
        f"use the Mesa model (MultiJointRobot) instead"
    )


#: The segment classes whose feedback the engine compiles.
_SEGMENT_CLASSES = (Segment, DifferenceRewardSegment)


def _check_credit(model: MultiJointRobot, wiring: Any) -> None:
    """Refuse, by name, what the engine does not compile of DifferenceRewardSegment's credit."""
    name = "segment_class"
    if wiring.joint or wiring.simultaneous or wiring.modular:
        raise _refuse(
            name, DifferenceRewardSegment, f"{model.algorithm}'s messages are not credited"
        )
    if wiring.difference_rewards:
        raise _refuse(
            name, DifferenceRewardSegment, "credited messages are not compiled with "
            "difference-rewards, which credits the reward too"
        )  # fmt: skip
    if model.bootstrap == "next-decision":
        raise _refuse(
            name, DifferenceRewardSegment, "credited messages are not compiled with "
            "bootstrap='next-decision' (its deferred feedback)"
        )  # fmt: skip
    if model.torque_budget is not None:
        raise _refuse(
            name, DifferenceRewardSegment, "credited messages are not compiled with a "
            "torque_budget"
        )  # fmt: skip


def _check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise _refuse("rng", seed, "the engine needs an integer seed")
    if seed < 0:  # numpy's own refusal would not name it
        raise ValueError(f"rng must be a seed ≥ 0, got {seed}")
    # A numpy integer seeds default_rng as the int does (Mesa's Model takes only the int).
    return int(seed)


def _rule(model: MultiJointRobot) -> Rule | None:
    """The declaration of the model's learners' rule, or None if it has none (Python only)."""
    return rule_of(model.rule_class)


def _check_supported(params: dict[str, Any], model: MultiJointRobot) -> None:
    if model.policy_name != "epsilon-greedy":
        raise _refuse("policy", model.policy_name, "only 'epsilon-greedy' is compiled")
    # By name or as an object, the model holds the encoder and reward it runs.
    encoder = model.state_encoder
    if type(encoder) not in _ENCODERS:
        names = ", ".join(cls.__name__ for cls in _ENCODERS)
        raise _refuse("state_encoder", encoder, f"only {names} are compiled")
    reward = model.reward_function
    if type(reward) not in _REWARDS:
        names = ", ".join(cls.__name__ for cls in _REWARDS)
        raise _refuse("reward", reward, f"only {names} are compiled")
    if model.segment_class not in _SEGMENT_CLASSES:
        raise _refuse(
            "segment_class",
            model.segment_class,
            "only the feedback of Segment and DifferenceRewardSegment is compiled",
        )
    if model.learner_class is not None:
        raise _refuse(
            "learner_class",
            model.learner_class,
            "the engine runs the algorithms' rules (register a rule that declares itself with "
            "mesa_rtd.register_algorithm to run it compiled)",
        )
    registered = model.algorithm_spec.learner_class
    declared = _rule(model)
    if registered is not None and declared is None:
        raise _refuse(
            "algorithm",
            model.algorithm,
            f"a rule registered with mesa_rtd.register_algorithm "
            f"({registered.__module__}.{registered.__qualname__}) is not compiled: it overrides "
            f"a hook of TDLearner without declaring its mesa_rtd.rules.Rule",
        )
    if params.get("segment_reporters", False):
        raise _refuse("segment_reporters", True, "the engine gives the model's rows only")
    spec = model.algorithm_spec
    rule = spec.learner_rule(model.joint_rule)
    wiring = spec.wiring
    one_message = not (wiring.joint or wiring.simultaneous or wiring.chain_feedback)
    if declared.update != "td" and not one_message:
        raise _refuse(
            "algorithm", model.algorithm, f"{rule} is compiled for independent learners only"
        )
    if wiring.difference_rewards and not one_message:
        raise _refuse(
            "algorithm", model.algorithm, "difference rewards are compiled for independent "
            "learners only"
        )  # fmt: skip
    if model.segment_class is DifferenceRewardSegment:
        _check_credit(model, wiring)
    if model.bootstrap == "next-decision" and (declared.update != "td" or not declared.plain_step):
        raise _refuse(
            "bootstrap", model.bootstrap, f"the deferred feedback of {rule} is not compiled"
        )
    # A joint state is packed into two int64 words: 2 · states_per_word members at most.
    most = 2 * _states_per_word(encoder.n_states) + 1
    if spec.wiring.joint and model.n_segments > most:
        raise _refuse(
            "n_segments",
            model.n_segments,
            f"the engine packs a joint state of {encoder.n_states:,}-state segments for at most "
            f"{most} segments",
        )


def _joint_table(rows: Any, n_acting: int, n_states: int, per_word: int) -> JointTable:
    words, actions, values = tables.sparse_entries(rows)
    states = np.empty((len(actions), n_acting), np.int64)
    for m in range(n_acting):
        word, place = divmod(m, per_word)
        states[:, m] = words[:, 1 - word] // n_states**place % n_states
    return JointTable(states, actions, values)


def _tables(model: MultiJointRobot) -> Tables:
    """The tables of a run of ``model``'s parameters."""
    if model.joint_agent is None:
        schedule = model.activation.schedule(compiled=(DifferenceRewardSegment,))
    else:  # one learner, which hears the environment alone
        nothing = np.zeros(0, np.int64)
        schedule = Schedule(nothing, np.ones(1, np.int64), 1, nothing, nothing, nothing, None)
    return Tables(
        initial_headings=np.array(model.arm.initial_headings, np.int64),
        cos_t=np.array(COS),
        sin_t=np.array(SIN),
        reward_params=np.array(model.reward_function.parameters, np.float64),
        order=schedule.order,
        hears=schedule.hears,
        start=schedule.start,
        senders=schedule.sender,
        receivers=schedule.receiver,
        weights=np.zeros(0) if schedule.weight is None else schedule.weight,
        target_cells=np.array(model.target_cells or (), np.int64).reshape(-1, 2),
        initial_q=np.zeros((0, 0, 0)),
        initial_rows=tables.sparse_rows(
            np.zeros((0, 2), np.int64), np.zeros(0, np.int64), np.zeros(0)
        ),
    )


def _initial_tables(model: MultiJointRobot, given: Any) -> tuple[np.ndarray, Any]:
    """An engine run's final tables (:attr:`EngineResult.tables`) as a run's starting tables.

    Raises:
        ValueError: Naming ``tables`` if their number, kind or shape does not fit the model.
    """
    if isinstance(given, (str, bytes, Mapping)) or not isinstance(given, Iterable):
        raise ValueError(f"tables must be a list of tables, one per learner, got {given!r:.80}")
    given = list(given)
    joint = model.joint_agent is not None
    expected = 1 if joint else model.n_segments - 1
    if len(given) != expected:
        raise ValueError(f"tables: {len(given)} given, the model has {expected} learners")
    n_states = model.state_encoder.n_states
    if joint:
        n_acting = model.n_segments - 1
        states, actions, values = _joint_entries(given[0], n_acting, n_states)
        per_word = _states_per_word(n_states)
        words = np.zeros((len(actions), 2), np.int64)
        for m in range(n_acting):  # packed as _joint_table unpacks them
            word, place = divmod(m, per_word)
            words[:, 1 - word] += states[:, m] * n_states**place
        return np.zeros((0, 0, 0)), tables.sparse_rows(words, actions, values)
    shape = (n_states, N_ACTIONS)
    arrays = []
    for index, table in enumerate(given):
        array = _numbers(table)
        if isinstance(table, JointTable) or array is None or array.shape != shape:
            raise ValueError(f"tables[{index}] must be a {shape} array of numbers for this learner")
        arrays.append(array)
    return np.array(arrays), _tables(model).initial_rows


def _numbers(values: Any) -> np.ndarray | None:
    """``values`` as a float64 array, or None if they are not real numbers."""
    try:
        array = np.asarray(values)
    except (TypeError, ValueError):
        return None
    if array.dtype.kind not in "biuf":  # bool, ints, floats: no objects, strings or complex
        return None
    return array.astype(np.float64)


def _joint_entries(table: Any, n_acting: int, n_states: int) -> tuple[np.ndarray, ...]:
    """A :class:`JointTable`'s states, actions and values, checked against the model."""
    message = f"tables[0] must be a JointTable of {n_acting}-segment states for this learner"
    if not isinstance(table, JointTable):
        raise ValueError(message)
    states, actions, values = map(_numbers, (table.states, table.actions, table.values))
    if states is None or actions is None or values is None:
        raise ValueError(message)
    if states.ndim != 2 or states.shape[1] != n_acting or actions.shape != values.shape:
        raise ValueError(message)
    if actions.ndim != 1 or len(actions) != len(states):
        raise ValueError(message)
    n_joint = N_ACTIONS**n_acting
    if states.size and (states.min() < 0 or states.max() >= n_states or np.any(states % 1)):
        raise ValueError(f"tables[0]: every segment state must be an integer in [0, {n_states})")
    if actions.size and (actions.min() < 0 or actions.max() >= n_joint or np.any(actions % 1)):
        raise ValueError(f"tables[0]: every joint action must be an integer in [0, {n_joint})")
    return states.astype(np.int64), actions.astype(np.int64), values


def _params(model: MultiJointRobot) -> Params:
    """The numbers of a run of ``model``'s parameters."""
    spec = model.algorithm_spec
    rule = _rule(model)
    learner = (model.learners[0] if model.joint_agent is None else model.joint_agent).learner
    distance = spec.influence_distance(model.max_influence_distance)
    n_states = model.state_encoder.n_states
    reward = model.reward_function
    return Params(
        joint=spec.wiring.joint,
        simultaneous=spec.wiring.simultaneous,
        split_reward=spec.wiring.split_reward,
        max_distance=-1 if distance is None else distance,
        sarsa_style=rule.bootstrap == "chosen",
        trace_mode=rule.traces,
        peng=rule.trace_error == "greedy-state",
        replacing=model.traces == "replacing",
        alpha=model.alpha,
        gamma=model.gamma,
        trace_decay=model.trace_decay,
        # The "random" algorithm acts as ε-greedy with ε = 1 whatever epsilon (its policy).
        epsilon=model.policy.epsilon,
        n_states=n_states,
        states_per_word=_states_per_word(n_states),
        encoder=_ENCODERS[type(model.state_encoder)],
        reward=_REWARDS[type(reward)],
        base_x=float(model.base[0]),
        base_y=float(model.base[1]),
        segment_length=model.segment_length,
        cell_size=model.grid.cell_size,
        grid_size=model.grid.grid_size,
        turn=TURN,
        random_target=model.random_target,
        random_pose=model.random_pose,
        target_c=0 if model.random_target else model.target[0],
        target_r=0 if model.random_target else model.target[1],
        max_episode_steps=model.max_episode_steps,
        max_episodes=model.max_episodes,
        use_limit=model.rtd_error_limit is not None,
        limit=0.0 if model.rtd_error_limit is None else model.rtd_error_limit,
        # The last deadlock_window tips of an episode; it never has more than
        # max_episode_steps + 1.
        window=min(model.deadlock_window, model.max_episode_steps + 1),
        # SparseTraces drops traces below the learner's trace_cutoff (DenseTraces keeps all).
        cutoff=learner.trace_cutoff,
        learns=model.learns,
        terminal_feedback=model.feedback_reward == "terminal",
        action_noise=model.action_noise,
        # environment_feedback="every-agent": every segment also hears the environment.
        every_agent=model.environment_feedback == "every-agent" and distance != 0,
        epsilon_decay=model.epsilon_decay,
        epsilon_min=model.epsilon_min,
        alpha_decay=model.alpha_decay,
        alpha_min=model.alpha_min,
        update=_UPDATES[rule.update],
        plain_step=rule.plain_step,
        step_parameters=rule.parameter_values(learner),
        max_temperature=model.lenient_max_temperature,
        temperature_decay=model.lenient_temperature_decay,
        moderation=model.lenient_moderation,
        diffusion=model.lenient_diffusion,
        initial_value=model.initial_value,
        difference=spec.wiring.difference_rewards,
        # bootstrap="next-decision": environment feedback waits for the next decision.
        next_decision=model.bootstrap == "next-decision",
        modular=spec.wiring.modular,
        # Acting segments per module (None: one module of the whole chain).
        # The environment-facing learners, among which a split reward is shared.
        n_environment=len(model.activation.environment_facing),
        torque_budget=model.torque_budget or 0,  # 0: no budget
        torque_penalty=model.torque_penalty,
        listed_targets=model.target_cells is not None,
        # DifferenceRewardSegment: every message a learner hears carries r − r_−i.
        credit=model.segment_class is DifferenceRewardSegment,
        # An evaluation's targets: episode k aims at target_cells[k % len(target_cells)].
        cycle_targets=False,
    )


def _episodes(ints: np.ndarray, floats: np.ndarray) -> pd.DataFrame:
    """The kernel's per-episode columns as the model's rows (its columns, order and dtypes)."""
    columns = {"Episode": np.arange(1, len(ints) + 1, dtype=np.int64)}
    for k, name in enumerate(_INT_COLUMNS):
        column = ints[:, k]
        columns[name] = column.astype(bool) if name in ("Success", "Deadlock") else column.copy()
    for k, name in enumerate(_FLOAT_COLUMNS):
        columns[name] = floats[:, k].copy()
    return pd.DataFrame({name: columns[name] for name in EPISODE_COLUMNS})
