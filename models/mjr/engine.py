"""A compiled engine for whole training runs of the arm, equal to the Mesa model bit for bit.

:func:`run_compiled` runs one built-in algorithm of :class:`~models.mjr.model.MultiJointRobot`
from its first episode to its last in numba-compiled kernels. For the same parameters and
integer seed it returns the model's per-episode rows and final Q-tables exactly::

    arm = MultiJointRobot(rng=seed, **params)
    arm.run_model()
    arm.datacollector.get_model_vars_dataframe()   # == run_compiled(seed, **params).episodes

Equal, not similar: the kernels repeat the model's floating-point operations in the model's
order (TD errors, the gain guard, traces faded and applied entry by entry, CPython's
compensated ``sum()`` in the ε-greedy mean and the deadlock test, the geometry from the same
cos/sin tables), and they draw from a ``numpy.random.Generator`` seeded like Mesa's
``model.rng`` (``np.random.default_rng(seed)``; Mesa draws nothing from it at construction), in
the model's order. numba's ``Generator.random()`` and ``Generator.integers(low, high[, size])``
advance the same bit generator as NumPy's and give the same numbers, so every ε-greedy draw,
tie-break and random target matches; the generator's state after a run equals the model's too
(:attr:`EngineResult.rng_state`).

Supported: every algorithm in :data:`~models.mjr.model.ALGORITHMS`, every rule as
``joint_rule``, accumulating and replacing traces, ε-greedy, ``max_influence_distance``, the
default, an explicit or a random target, the default :class:`~models.mjr.world.LinkOrientation`
state and :class:`~models.mjr.world.GrandPrixReward` reward (any ``grand_prix`` and ``scale``),
and every numeric parameter of the model. JAL's sparse joint table is a numba typed dict keyed
by the joint state packed base 72 into two int64 words (ten segment states each), so arms up to
21 segments fit. Anything else (softmax, a custom state encoder or reward, ``segment_class``,
``learner_class``, ``segment_reporters``, a seed that is not an integer) raises ``ValueError``
naming the parameter: use the Mesa model for those.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numba import njit, types
from numba.typed import Dict

from models.mjr.agents import Segment
from models.mjr.algorithms import ALGORITHMS
from models.mjr.episodes import EPISODE_COLUMNS
from models.mjr.model import MultiJointRobot
from models.mjr.world import (
    _COS,
    _SIN,
    ROTATIONS,
    STEP_DEGREES,
    TURN,
    GrandPrixReward,
    LinkOrientation,
)

__all__ = ["EngineResult", "JointTable", "run_compiled"]

#: Rule codes of the kernels; a rule missing here is refused (use the Mesa model).
_RULES = {"q": 0, "sarsa": 1, "sarsa-lambda": 2, "watkins-q-lambda": 3, "peng-q-lambda": 4}
_Q, _SARSA, _SARSA_LAMBDA, _WATKINS, _PENG = range(5)
#: The wirings of models.mjr.model.ALGORITHMS the kernel implements.
_FAMILIES = ("rtd", "independent", "local-joint", "joint")

#: Segment states packed per int64 word of a joint state (72^10 < 2^63).
_STATES_PER_WORD = 10
#: Most segments a JAL arm may have: its joint state must fit in two words.
MAX_JOINT_SEGMENTS = 2 * _STATES_PER_WORD + 1

_JOINT_KEY = types.UniTuple(types.int64, 2)
_JOINT_ROW = types.DictType(types.int64, types.float64)
_TRACE_KEY = types.UniTuple(types.int64, 3)

# Columns of the per-episode output arrays.
_I_STEPS, _I_SUCCESS, _I_DEADLOCK, _I_GUARD = range(4)
_F_ERROR, _F_FINAL, _F_PATH, _F_STRAIGHT, _F_ROOT = range(5)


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
        tables: The final Q-tables, one per learner, root first: ``(72, 3)`` float arrays
            (``DenseQTable.array``), or for ``jal`` one :class:`JointTable`.
        rng_state: The generator's ``bit_generator.state`` after the run (the model's
            ``model.rng.bit_generator.state`` after ``run_model()``).
    """

    episodes: pd.DataFrame
    tables: list[Any]
    rng_state: dict[str, Any]


# ------------------------------------------------------------------ arithmetic as in Python
# The hot path lives in _run itself, and its helpers take and return scalars only: every array
# or typed-dict argument of a compiled call costs an atomic incref and decref in numba, which
# outweighed the arithmetic many times over.
@njit(cache=True)
def _neumaier_add(total, compensation, x):
    """One step of CPython 3.12's ``sum()`` of floats (Neumaier's compensated summation)."""
    t = total + x
    if abs(total) >= abs(x):
        compensation += (total - t) + x
    else:
        compensation += (x - t) + total
    return t, compensation


@njit(cache=True)
def _neumaier_end(total, compensation):
    """The result of ``sum()``: the compensation is added if it is non-zero and finite."""
    if compensation != 0.0 and math.isfinite(compensation):
        total += compensation
    return total


@njit(cache=True)
def _max3(v0, v1, v2):
    """``max(row)`` of a row of three actions: the first maximum, as Python's max keeps it."""
    best = v0
    if v1 > best:
        best = v1
    if v2 > best:
        best = v2
    return best


@njit(cache=True)
def _mean3(v0, v1, v2):
    """``DenseQTable.mean`` of a row of three: ``sum(row) / len(row)`` with CPython's sum."""
    total, compensation = _neumaier_add(0.0 + v0, 0.0, v1)  # sum() starts from the int 0
    total, compensation = _neumaier_add(total, compensation, v2)
    return _neumaier_end(total, compensation) / 3


@njit(cache=True)
def _distance(x0, y0, x1, y1):
    """``world.point_distance``."""
    dx = x1 - x0
    dy = y1 - y0
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def _wrap(heading):
    """A heading in (-72, 144) brought into [0, 72): ``heading % TURN``."""
    if heading < 0:
        return heading + 72
    if heading >= 72:
        return heading - 72
    return heading


@njit(cache=True)
def _trace_discount(rule, gamma, trace_decay, greedy):
    """``TDLearner.trace_discount`` of each rule."""
    if rule in (_SARSA_LAMBDA, _PENG):
        return gamma * trace_decay
    if rule == _WATKINS:
        return gamma * trace_decay if greedy else 0.0
    return 0.0


@njit(cache=True)
def _receive(
    value, rate, current, trace, abs_sum, weight_sum, low, high, slack, reward, next_value,
    weight, alpha, gamma, has_traces, peng, best,
):  # fmt: skip
    """``TDLearner.receive`` on a learner's step accumulators and range; returns them updated.

    ``value`` is Q(s_t, a_t) before learning, ``best`` max Q(s_t, ·) (Peng's trace error).
    """
    error = reward + gamma * next_value - value
    target = value + error
    if target > high:
        high = target
    elif target < low:
        low = target
    slack += abs(reward)
    step_rate = weight * alpha
    rate += step_rate
    step = step_rate * error
    current += step
    if has_traces:
        if peng:
            step = weight * alpha * (reward + gamma * next_value - best)
        trace += step
    abs_sum += weight * abs(error)
    weight_sum += weight
    return rate, current, trace, abs_sum, weight_sum, low, high, slack


@njit(cache=True)
def _gain_guard(rate, trace_here, current_step, trace_step):
    """``TDLearner.learn``'s guard: a step of gain above 1 is scaled back to gain 1."""
    gain = rate * (1.0 + trace_here)
    if gain > 1.0:
        return current_step / gain, trace_step / gain, True
    return current_step, trace_step, False


@njit(cache=True)
def _in_range(value, low, high):
    """``TDLearner.learn``'s range: ``value`` stopped at [low, high]; and whether it was."""
    if value > high:
        return high, True
    if value < low:
        return low, True
    return value, False


# ------------------------------------------------------------------- geometry and episodes
@njit(cache=True)
def _draw_target(rng, headings0, base_x, base_y, seg_len, cos_t, sin_t, cell_size, start):
    """``MultiJointRobot._draw_target``; ``ok`` is false where the model raises."""
    n = headings0.shape[0]
    for _ in range(1000):
        turns = rng.integers(0, 72, size=n - 1)
        heading = headings0[0]
        x = base_x + seg_len * cos_t[heading]
        y = base_y + seg_len * sin_t[heading]
        for m in range(n - 1):
            heading = (heading + turns[m]) % 72
            x += seg_len * cos_t[heading]
            y += seg_len * sin_t[heading]
        column = math.floor(x / cell_size)
        row = math.floor(y / cell_size)
        if column != start[0] or row != start[1]:
            return True, column, row
    return False, -1, -1


@njit(cache=True)
def _is_deadlock(trail_x, trail_y, n_pushed, cell_size):
    """``MultiJointRobot._is_deadlock`` over a ring buffer of the last ``window`` tips."""
    window = trail_x.shape[0]
    m = min(n_pushed, window)
    first = n_pushed - m
    sx = 0.0 + trail_x[first % window]
    sy = 0.0 + trail_y[first % window]
    cx = 0.0
    cy = 0.0
    for i in range(first + 1, n_pushed):
        sx, cx = _neumaier_add(sx, cx, trail_x[i % window])
        sy, cy = _neumaier_add(sy, cy, trail_y[i % window])
    mean_x = _neumaier_end(sx, cx) / m
    mean_y = _neumaier_end(sy, cy) / m
    spread = _distance(trail_x[first % window], trail_y[first % window], mean_x, mean_y)
    for i in range(first + 1, n_pushed):
        d = _distance(trail_x[i % window], trail_y[i % window], mean_x, mean_y)
        if d > spread:
            spread = d
    return spread < cell_size


@njit(cache=True)
def _grow(ints, floats, n):
    """The per-episode arrays, doubled if row ``n`` does not fit."""
    if n < ints.shape[0]:
        return ints, floats
    bigger_i = np.zeros((2 * ints.shape[0], ints.shape[1]), np.int64)
    bigger_f = np.zeros((2 * floats.shape[0], floats.shape[1]), np.float64)
    bigger_i[:n] = ints[:n]
    bigger_f[:n] = floats[:n]
    return bigger_i, bigger_f


# ----------------------------------------------------------- the joint learner (SparseQTable)
@njit(cache=True)
def _joint_key(headings, k):
    """The joint state (headings[1], …, headings[k]) packed base 72: (high word, low word)."""
    low = 0
    for m in range(min(k, _STATES_PER_WORD) - 1, -1, -1):
        low = low * 72 + headings[m + 1]
    high = 0
    for m in range(k - 1, _STATES_PER_WORD - 1, -1):
        high = high * 72 + headings[m + 1]
    return (high, low)


@njit(cache=True)
def _sparse_get(rows, key, a):
    """``SparseQTable.get`` (unwritten pairs are 0.0)."""
    if key in rows:
        return rows[key].get(a, 0.0)
    return 0.0


@njit(cache=True)
def _sparse_best(rows, key, n_actions):
    """``SparseQTable.best``."""
    if key not in rows:
        return 0.0
    row = rows[key]
    first = True
    best = 0.0
    for v in row.values():
        if first:
            best = v
            first = False
        elif v > best:
            best = v
    if len(row) < n_actions and best < 0.0:
        return 0.0
    return best


@njit(cache=True)
def _sparse_mean(rows, key, n_actions):
    """``SparseQTable.mean``: ``(sum(row.values()) + unwritten · 0.0) / n_actions``."""
    if key not in rows:
        return 0.0
    row = rows[key]
    first = True
    total = 0.0
    compensation = 0.0
    for v in row.values():
        if first:
            total = 0.0 + v
            first = False
        else:
            total, compensation = _neumaier_add(total, compensation, v)
    total = _neumaier_end(total, compensation)
    return (total + (n_actions - len(row)) * 0.0) / n_actions


@njit(cache=True)
def _sparse_greedy(rng, rows, key, n_actions):
    """``SparseQTable.greedy_action``: ties in ascending action order, one draw if several."""
    if key not in rows:
        return rng.integers(0, n_actions) if n_actions > 1 else 0
    row = rows[key]
    best = _sparse_best(rows, key, n_actions)
    if len(row) == n_actions or best != 0.0:
        n = 0
        for v in row.values():
            if v == best:
                n += 1
        ties = np.empty(n, np.int64)
        n = 0
        for a, v in row.items():
            if v == best:
                ties[n] = a
                n += 1
        ties.sort()
        return ties[rng.integers(0, n)] if n > 1 else ties[0]
    n = 0
    for v in row.values():
        if v != best:
            n += 1
    below = np.empty(n, np.int64)
    n = 0
    for a, v in row.items():
        if v != best:
            below[n] = a
            n += 1
    below.sort()
    n_ties = n_actions - n
    action = rng.integers(0, n_ties) if n_ties > 1 else 0
    for excluded in below:
        if excluded <= action:
            action += 1
        else:
            break
    return action


@njit(cache=True)
def _sparse_add(rows, key, a, amount):
    """``SparseQTable.add``: a new state's row and a new action are appended in order."""
    if key not in rows:
        rows[key] = Dict.empty(types.int64, types.float64)
    row = rows[key]
    row[a] = row.get(a, 0.0) + amount


@njit(cache=True)
def _start_joint(key, a, discount, previous, has_previous, replacing, cutoff, traces):
    """``TDLearner.start`` with ``SparseTraces`` (insertion order kept as Python keeps it)."""
    if discount == 0.0:
        traces.clear()
        return
    if has_previous:
        traces[previous] = 1.0 if replacing else traces.get(previous, 0.0) + 1.0
    # fade: {k: e·d for k, e in traces if e·d >= cutoff}, in place, order kept.
    marked = np.empty((len(traces), 3), np.int64)
    for i, k in enumerate(traces):
        marked[i, 0] = k[0]
        marked[i, 1] = k[1]
        marked[i, 2] = k[2]
    for i in range(marked.shape[0]):
        k = (marked[i, 0], marked[i, 1], marked[i, 2])
        faded = traces[k] * discount
        if faded >= cutoff:
            traces[k] = faded
        else:
            traces.pop(k)
    if replacing:
        current = (key[0], key[1], a)
        if current in traces:
            traces.pop(current)


@njit(cache=True)
def _apply_joint(rows, traces, trace_step, low, high):
    """``SparseTraces.apply``: Q(s, a) += step · e(s, a) in trace order, kept in [low, high].

    The model widens the range to the table's own values first; a table the learner alone
    wrote lies inside it already, so here that is a no-op.
    """
    stopped = False
    for k, e in traces.items():
        key = (k[0], k[1])
        value, hit = _in_range(_sparse_get(rows, key, k[2]) + trace_step * e, low, high)
        stopped |= hit
        if key not in rows:
            rows[key] = Dict.empty(types.int64, types.float64)
        rows[key][k[2]] = value
    return stopped


@njit(cache=True)
def _joint_entries(rows):
    """The written entries of a joint table in ``SparseQTable.items()`` order."""
    n = 0
    for row in rows.values():
        n += len(row)
    words = np.empty((n, 2), np.int64)
    actions = np.empty(n, np.int64)
    values = np.empty(n, np.float64)
    i = 0
    for key, row in rows.items():
        for a, v in row.items():
            words[i, 0] = key[0]
            words[i, 1] = key[1]
            actions[i] = a
            values[i] = v
            i += 1
    return words, actions, values


# ----------------------------------------------------------------------------- the run kernel
@njit(cache=True)
def _run(
    rng, headings0, joint, simultaneous, split_reward, max_distance, rule, replacing,
    alpha, gamma, trace_decay, epsilon, weights, n_states, rotations, cos_t, sin_t,
    base_x, base_y, seg_len, cell_size, step_degrees, random_target, fixed_target, start_cell,
    grand_prix, scale, max_episode_steps, max_episodes, use_limit, limit, window, cutoff,
):  # fmt: skip
    """Every step of every episode of ``MultiJointRobot.run_model()``.

    Returns ``(status, n_episodes, ints, floats, q, rows)``: status 0, or 1 where the model
    raises "could not draw a random target"; the per-episode integer and float columns; the
    dense Q-tables (learner, state, action); the joint learner's rows.
    """
    n_segments = headings0.shape[0]
    n_acting = n_segments - 1
    n_cells = n_states * 3
    sarsa_style = rule in (_SARSA, _SARSA_LAMBDA)
    peng = rule == _PENG

    # Dense learners: Q, the traces flattened to (learner, state·3 + action) with the span of
    # entries marked since the last clear (every trace outside it is 0, and stays 0 when
    # faded), and the current pair.
    n_dense = 0 if joint else n_acting
    q = np.zeros((n_dense, n_states, 3))
    qf = q.reshape((n_dense, n_cells))
    ef = np.zeros((n_dense, n_cells))
    span_low = np.full(n_dense, n_cells, np.int64)
    span_high = np.zeros(n_dense, np.int64)
    any_trace = np.zeros(n_dense, np.bool_)
    pair_s = np.zeros(n_dense, np.int64)
    pair_a = np.zeros(n_dense, np.int64)
    has_pair = np.zeros(n_dense, np.bool_)
    # Step accumulators of every learner (TDLearner._reset_step).
    n_learners = 1 if joint else n_acting
    acc_value = np.zeros(n_learners)
    acc_has = np.zeros(n_learners, np.bool_)
    acc_rate = np.zeros(n_learners)
    acc_current = np.zeros(n_learners)
    acc_trace = np.zeros(n_learners)
    acc_abs = np.zeros(n_learners)
    acc_weight = np.zeros(n_learners)
    # TDLearner's range: [low − slack, high + slack] (DenseQTable's initial value is 0.0).
    range_low = np.zeros(n_learners)
    range_high = np.zeros(n_learners)
    slack = np.zeros(n_learners)
    # Environment-facing learners: those no learner downstream sends feedback to.
    n_environment = n_acting if max_distance == 0 else 1

    # The joint learner: rows {state: {action: value}}, traces {(state, action): e}.
    n_joint = 3**n_acting if joint else 1
    rows = Dict.empty(_JOINT_KEY, _JOINT_ROW)
    traces = Dict.empty(_TRACE_KEY, types.float64)
    joint_key = (0, 0)
    joint_action = 0
    joint_has_pair = False

    turn = np.zeros(n_acting, np.int64)  # this step's rotation of each acting segment
    ints = np.zeros((min(max_episodes, 1024), 4), np.int64)
    floats = np.zeros((min(max_episodes, 1024), 5))
    trail_x = np.zeros(window)
    trail_y = np.zeros(window)
    headings = headings0.copy()

    target_c = fixed_target[0]
    target_r = fixed_target[1]
    if random_target:
        ok, target_c, target_r = _draw_target(
            rng, headings0, base_x, base_y, seg_len, cos_t, sin_t, cell_size, start_cell
        )
        if not ok:
            return 1, 0, ints, floats, q, rows

    episode = 1
    while True:
        # _start_episode
        headings[:] = headings0
        tip_x = base_x
        tip_y = base_y
        for k in range(n_segments):
            tip_x += seg_len * cos_t[headings[k]]
            tip_y += seg_len * sin_t[headings[k]]
        if random_target and episode > 1:
            ok, target_c, target_r = _draw_target(
                rng, headings0, base_x, base_y, seg_len, cos_t, sin_t, cell_size, start_cell
            )
            if not ok:
                return 1, episode - 1, ints, floats, q, rows
        center_x = (target_c + 0.5) * cell_size
        center_y = (target_r + 0.5) * cell_size
        final_distance = _distance(tip_x, tip_y, center_x, center_y)
        start_x = tip_x
        start_y = tip_y
        trail_x[0] = tip_x
        trail_y[0] = tip_y
        n_pushed = 1
        steps = 0
        guard_steps = 0
        error_sum = 0.0
        path_length = 0.0
        root_rotation = 0.0
        if episode > max_episodes:
            break  # the model starts (and draws the target of) one episode past its last

        while True:
            # ---------------------------------------------------------------- step(): act
            previous_x = tip_x
            previous_y = tip_y
            previous_distance = final_distance
            if joint:
                key = _joint_key(headings, n_acting)
                if rng.random() < epsilon:
                    a = rng.integers(0, n_joint)
                    greedy = _sparse_get(rows, key, a) == _sparse_best(rows, key, n_joint)
                else:
                    a = _sparse_greedy(rng, rows, key, n_joint)
                    greedy = True
                discount = _trace_discount(rule, gamma, trace_decay, greedy)
                previous = (joint_key[0], joint_key[1], joint_action)
                _start_joint(key, a, discount, previous, joint_has_pair, replacing, cutoff, traces)
                joint_key = key
                joint_action = a
                joint_has_pair = True
                acc_has[0] = False
                acc_rate[0] = acc_current[0] = acc_trace[0] = acc_abs[0] = acc_weight[0] = 0.0
                composite = a
                for m in range(n_acting):
                    turn[m] = rotations[composite % 3]
                    composite //= 3
            else:
                # Segment j sees the link it rotates turned by every segment before it that
                # has acted (sequential) or by none (simultaneous).
                offset = 0
                for j in range(n_acting):
                    s = _wrap(headings[j + 1] + offset)
                    # EpsilonGreedy.select
                    v0 = q[j, s, 0]
                    v1 = q[j, s, 1]
                    v2 = q[j, s, 2]
                    best = _max3(v0, v1, v2)
                    if rng.random() < epsilon:
                        a = rng.integers(0, 3)
                        greedy = q[j, s, a] == best
                    else:
                        greedy = True
                        ties = (v0 == best) + (v1 == best) + (v2 == best)
                        k = rng.integers(0, ties) if ties > 1 else 0
                        a = 0
                        for b in range(3):
                            if q[j, s, b] == best:
                                if k == 0:
                                    a = b
                                    break
                                k -= 1
                    # TDLearner.start with DenseTraces
                    discount = _trace_discount(rule, gamma, trace_decay, greedy)
                    if discount == 0.0:
                        if any_trace[j]:
                            ef[j, span_low[j] : span_high[j]] = 0.0
                            span_low[j] = n_cells
                            span_high[j] = 0
                            any_trace[j] = False
                    else:
                        if has_pair[j]:
                            marked = pair_s[j] * 3 + pair_a[j]
                            if replacing:
                                ef[j, marked] = 1.0
                            else:
                                ef[j, marked] += 1.0
                            any_trace[j] = True
                            span_low[j] = min(span_low[j], marked)
                            span_high[j] = max(span_high[j], marked + 1)
                        if any_trace[j]:
                            faded = ef[j, span_low[j] : span_high[j]]
                            for i in range(faded.shape[0]):
                                faded[i] *= discount
                        if replacing:
                            ef[j, s * 3 + a] = 0.0
                    pair_s[j] = s
                    pair_a[j] = a
                    has_pair[j] = True
                    acc_has[j] = False
                    acc_rate[j] = acc_current[j] = acc_trace[j] = acc_abs[j] = 0.0
                    acc_weight[j] = 0.0
                    turn[j] = rotations[a]
                    if not simultaneous:
                        offset = _wrap(offset + turn[j])
            # Every segment turns all links after it: link k turns by Σ_{m<k} turn[m].
            offset = 0
            for k in range(1, n_segments):
                offset = _wrap(offset + turn[k - 1])
                headings[k] = _wrap(headings[k] + offset)
            if turn[0] != 0:
                root_rotation += abs(turn[0]) * step_degrees

            tip_x = base_x
            tip_y = base_y
            for k in range(n_segments):
                tip_x += seg_len * cos_t[headings[k]]
                tip_y += seg_len * sin_t[headings[k]]
            distance = _distance(tip_x, tip_y, center_x, center_y)
            reached = (
                math.floor(tip_x / cell_size) == target_c
                and math.floor(tip_y / cell_size) == target_r
            )
            reward = scale * (previous_distance - distance)
            if reached:
                reward = reward + grand_prix

            # ------------------------------------ activation.feed_back(reward, reached)
            share = reward / n_environment if split_reward else reward
            total = 0.0
            if joint:
                chosen = 0.0
                best = 0.0
                if not reached:
                    after = _joint_key(headings, n_acting)
                    best = _sparse_best(rows, after, n_joint)
                    if sarsa_style:
                        mean = _sparse_mean(rows, after, n_joint)
                        chosen = (1.0 - epsilon) * best + epsilon * mean
                if not acc_has[0]:
                    acc_value[0] = _sparse_get(rows, joint_key, joint_action)
                    acc_has[0] = True
                has_traces = len(traces) > 0
                here = _sparse_best(rows, joint_key, n_joint) if peng and has_traces else 0.0
                (
                    acc_rate[0], acc_current[0], acc_trace[0], acc_abs[0], acc_weight[0],
                    range_low[0], range_high[0], slack[0],
                ) = _receive(
                    acc_value[0], acc_rate[0], acc_current[0], acc_trace[0], acc_abs[0],
                    acc_weight[0], range_low[0], range_high[0], slack[0], share,
                    chosen if sarsa_style else best, 1.0, alpha, gamma, has_traces, peng, here,
                )  # fmt: skip
                # TDLearner.learn
                error = 0.0
                if acc_weight[0] != 0.0:
                    trace_here = traces.get((joint_key[0], joint_key[1], joint_action), 0.0)
                    current_step, trace_step, guarded = _gain_guard(
                        acc_rate[0], trace_here, acc_current[0], acc_trace[0]
                    )
                    low = range_low[0] - slack[0]
                    high = range_high[0] + slack[0]
                    if trace_step != 0.0:
                        guarded |= _apply_joint(rows, traces, trace_step, low, high)
                    value, hit = _in_range(
                        _sparse_get(rows, joint_key, joint_action) + current_step, low, high
                    )
                    if joint_key not in rows:
                        rows[joint_key] = Dict.empty(types.int64, types.float64)
                    rows[joint_key][joint_action] = value
                    guard_steps += guarded or hit
                    error = acc_abs[0] / acc_weight[0]
                total += error
                error_sum += total / 1
            else:
                for j in range(n_acting - 1, -1, -1):
                    s = pair_s[j]
                    a = pair_a[j]
                    if max_distance == 0 or j == n_acting - 1:
                        # environment_feedback(share, reached), weight influence_decay ** 0
                        chosen = 0.0
                        best = 0.0
                        if not reached:
                            after = headings[j + 1]
                            v0 = q[j, after, 0]
                            v1 = q[j, after, 1]
                            v2 = q[j, after, 2]
                            best = _max3(v0, v1, v2)
                            if sarsa_style:
                                chosen = (1.0 - epsilon) * best + epsilon * _mean3(v0, v1, v2)
                        if not acc_has[j]:
                            acc_value[j] = q[j, s, a]
                            acc_has[j] = True
                        here = 0.0
                        if peng and any_trace[j]:
                            here = _max3(q[j, s, 0], q[j, s, 1], q[j, s, 2])
                        (
                            acc_rate[j], acc_current[j], acc_trace[j], acc_abs[j], acc_weight[j],
                            range_low[j], range_high[j], slack[j],
                        ) = _receive(
                            acc_value[j], acc_rate[j], acc_current[j], acc_trace[j],
                            acc_abs[j], acc_weight[j], range_low[j], range_high[j], slack[j],
                            share, chosen if sarsa_style else best, 1.0, alpha, gamma,
                            any_trace[j], peng, here,
                        )  # fmt: skip
                    # TDLearner.learn
                    error = 0.0
                    if acc_weight[j] != 0.0:
                        trace_here = ef[j, s * 3 + a] if any_trace[j] else 0.0
                        current_step, trace_step, guarded = _gain_guard(
                            acc_rate[j], trace_here, acc_current[j], acc_trace[j]
                        )
                        low = range_low[j] - slack[j]
                        high = range_high[j] + slack[j]
                        if trace_step != 0.0:
                            # Q += step · E, kept in range. Outside the span E = 0, and
                            # Q + step·0 = Q (Q never holds -0.0 and the step is finite), which
                            # lies in range already.
                            values = qf[j, span_low[j] : span_high[j]]
                            eligible = ef[j, span_low[j] : span_high[j]]
                            for i in range(values.shape[0]):
                                values[i], hit = _in_range(
                                    values[i] + trace_step * eligible[i], low, high
                                )
                                guarded |= hit
                        q[j, s, a], hit = _in_range(q[j, s, a] + current_step, low, high)
                        guard_steps += guarded or hit
                        error = acc_abs[j] / acc_weight[j]
                    total += error
                    # feedback(reward) to the learners upstream, nearest first
                    if max_distance != 0 and j > 0:
                        if sarsa_style:
                            next_value = q[j, s, a]
                        else:
                            next_value = _max3(q[j, s, 0], q[j, s, 1], q[j, s, 2])
                        lowest = 0 if max_distance < 0 else max(0, j - max_distance)
                        for i in range(j - 1, lowest - 1, -1):
                            si = pair_s[i]
                            ai = pair_a[i]
                            if not acc_has[i]:
                                acc_value[i] = q[i, si, ai]
                                acc_has[i] = True
                            here = 0.0
                            if peng and any_trace[i]:
                                here = _max3(q[i, si, 0], q[i, si, 1], q[i, si, 2])
                            (
                                acc_rate[i], acc_current[i], acc_trace[i], acc_abs[i],
                                acc_weight[i], range_low[i], range_high[i], slack[i],
                            ) = _receive(
                                acc_value[i], acc_rate[i], acc_current[i], acc_trace[i],
                                acc_abs[i], acc_weight[i], range_low[i], range_high[i],
                                slack[i], reward, next_value, weights[j - i], alpha, gamma,
                                any_trace[i], peng, here,
                            )  # fmt: skip
                error_sum += total / n_acting

            steps += 1
            final_distance = distance
            path_length += _distance(previous_x, previous_y, tip_x, tip_y)
            trail_x[n_pushed % window] = tip_x
            trail_y[n_pushed % window] = tip_y
            n_pushed += 1
            if reached or steps >= max_episode_steps:
                break

        # ------------------------------------------------------------- _finish_episode
        deadlock = not reached and _is_deadlock(trail_x, trail_y, n_pushed, cell_size)
        ints, floats = _grow(ints, floats, episode - 1)
        row = episode - 1
        ints[row, _I_STEPS] = steps
        ints[row, _I_SUCCESS] = reached
        ints[row, _I_DEADLOCK] = deadlock
        ints[row, _I_GUARD] = guard_steps
        mean_error = error_sum / steps
        floats[row, _F_ERROR] = mean_error
        floats[row, _F_FINAL] = final_distance
        floats[row, _F_PATH] = path_length
        floats[row, _F_STRAIGHT] = _distance(start_x, start_y, tip_x, tip_y)
        floats[row, _F_ROOT] = root_rotation
        # activation.end_episode: traces cleared, no current pair, the range widened by slack
        for i in range(n_learners):
            range_low[i] -= slack[i]
            range_high[i] += slack[i]
            slack[i] = 0.0
        if joint:
            traces.clear()
            joint_has_pair = False
        else:
            for j in range(n_acting):
                if any_trace[j]:
                    ef[j, span_low[j] : span_high[j]] = 0.0
                    span_low[j] = n_cells
                    span_high[j] = 0
                    any_trace[j] = False
                has_pair[j] = False
        if use_limit and mean_error < limit:
            max_episodes = episode  # running = False; the next episode still starts
        episode += 1
    return 0, max_episodes, ints, floats, q, rows


# ------------------------------------------------------------------------------ the Python API
def _refuse(parameter: str, value: Any, reason: str) -> ValueError:
    return ValueError(
        f"{parameter}={value!r}: {reason}; the compiled engine does not implement it, "
        f"use the Mesa model (MultiJointRobot) instead"
    )


def _check_seed(seed: Any) -> int:
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise _refuse("rng", seed, "the engine needs an integer seed")
    # A numpy integer seeds default_rng as the int does (Mesa's Model takes only the int).
    return int(seed)


def _check_supported(params: dict[str, Any], model: MultiJointRobot) -> None:
    if model.policy_name != "epsilon-greedy":
        raise _refuse("policy", model.policy_name, "only 'epsilon-greedy' is compiled")
    encoder = params.get("state_encoder")
    if encoder is not None and type(encoder) is not LinkOrientation:
        raise _refuse("state_encoder", encoder, "only the default LinkOrientation is compiled")
    reward = params.get("reward")
    if reward is not None and type(reward) is not GrandPrixReward:
        raise _refuse("reward", reward, "only GrandPrixReward is compiled")
    if model.segment_class is not Segment:
        raise _refuse("segment_class", model.segment_class, "only Segment's feedback is compiled")
    if model.learner_class is not None:
        raise _refuse("learner_class", model.learner_class, "only the shipped rules are compiled")
    if params.get("segment_reporters", False):
        raise _refuse("segment_reporters", True, "the engine gives the model's rows only")
    spec = ALGORITHMS[model.algorithm]
    if spec.family not in _FAMILIES:
        raise _refuse("algorithm", model.algorithm, f"its family {spec.family!r} is not compiled")
    if spec.rule is None and model.joint_rule not in _RULES:
        raise _refuse("joint_rule", model.joint_rule, f"compiled rules are {sorted(_RULES)}")
    if spec.rule is not None and spec.rule not in _RULES:
        raise _refuse("algorithm", model.algorithm, "its rule is not compiled")
    if spec.family == "joint" and model.n_segments > MAX_JOINT_SEGMENTS:
        raise _refuse(
            "n_segments",
            model.n_segments,
            f"the engine packs a joint state for at most {MAX_JOINT_SEGMENTS} segments",
        )
    if len(ROTATIONS) != 3 or TURN != 72 or model.state_encoder.n_states != TURN:
        raise _refuse("state_encoder", model.state_encoder, "the engine assumes 72 × 3 tables")


def check_supported(**model_params: Any) -> None:
    """Check, without running, that the engine can run these parameters.

    Raises:
        ValueError: For a parameter the model refuses, or one the engine does not implement.
    """
    _check_supported(model_params, MultiJointRobot(rng=0, **model_params))


def _joint_table(rows: Any, n_acting: int) -> JointTable:
    words, actions, values = _joint_entries(rows)
    states = np.empty((len(actions), n_acting), np.int64)
    for m in range(n_acting):
        word, place = divmod(m, _STATES_PER_WORD)
        states[:, m] = words[:, 1 - word] // 72**place % 72
    return JointTable(states, actions, values)


def run_compiled(rng: int, **model_params: Any) -> EngineResult:
    """Run a whole training run of the arm compiled: the model's rows and Q-tables exactly.

    Args:
        rng: The integer seed, as ``MultiJointRobot(rng=seed)`` takes it (a numpy integer is
            taken as the same int).
        **model_params: Any parameters of :class:`~models.mjr.model.MultiJointRobot`; they are
            checked by building the model once (without running it).

    Returns:
        The per-episode rows, final Q-tables and generator state of the run
        (:class:`EngineResult`).

    Raises:
        ValueError: For a parameter the model refuses, or one the engine does not implement
            (it names the parameter and says to use the Mesa model).
    """
    seed = _check_seed(rng)
    model = MultiJointRobot(rng=seed, **model_params)
    _check_supported(model_params, model)
    spec = ALGORITHMS[model.algorithm]
    rule = spec.rule or model.joint_rule
    joint = spec.family == "joint"
    if spec.family == "rtd":
        max_distance = -1 if model.max_influence_distance is None else model.max_influence_distance
    else:
        max_distance = 0
    n = model.n_segments
    # influence_weight(d) = influence_decay ** (d - 1), with Python's float power.
    weights = np.array([1.0] + [model.influence_decay ** (d - 1) for d in range(1, n)])
    start_cell = np.array(model.grid.cell_of(*model.tip), np.int64)
    fixed_target = np.array((0, 0) if model.random_target else model.target, np.int64)
    reward = model.reward_function
    # SparseTraces drops traces below the learner's trace_cutoff (DenseTraces keeps them all).
    cutoff = model.learners[0].learner.trace_cutoff
    # The last deadlock_window tips of an episode; it never has more than max_episode_steps + 1.
    window = min(model.deadlock_window, model.max_episode_steps + 1)
    generator = np.random.default_rng(seed)
    status, n_episodes, ints, floats, q, rows = _run(
        generator,
        np.array(model._initial_headings, np.int64),
        joint,
        spec.family == "local-joint",
        spec.family == "local-joint",
        max_distance,
        _RULES[rule],
        model.traces == "replacing",
        model.alpha,
        model.gamma,
        model.trace_decay,
        model.epsilon,
        weights,
        model.state_encoder.n_states,
        np.array(ROTATIONS, np.int64),
        np.array(_COS),
        np.array(_SIN),
        float(model.base[0]),
        float(model.base[1]),
        model.segment_length,
        model.grid.cell_size,
        STEP_DEGREES,
        model.random_target,
        fixed_target,
        start_cell,
        reward.grand_prix,
        reward.scale,
        model.max_episode_steps,
        model.max_episodes,
        model.rtd_error_limit is not None,
        0.0 if model.rtd_error_limit is None else model.rtd_error_limit,
        window,
        cutoff,
    )
    if status:
        raise RuntimeError("could not draw a random target away from the start cell")
    ints, floats = ints[:n_episodes], floats[:n_episodes]
    columns = {
        "Episode": np.arange(1, n_episodes + 1, dtype=np.int64),
        "Steps": ints[:, _I_STEPS].copy(),
        "Success": ints[:, _I_SUCCESS].astype(bool),
        "Deadlock": ints[:, _I_DEADLOCK].astype(bool),
        "MeanRTDError": floats[:, _F_ERROR].copy(),
        "FinalDistance": floats[:, _F_FINAL].copy(),
        "PathLength": floats[:, _F_PATH].copy(),
        "StraightDistance": floats[:, _F_STRAIGHT].copy(),
        "RootRotation": floats[:, _F_ROOT].copy(),
        "GuardSteps": ints[:, _I_GUARD].copy(),
    }
    assert list(columns) == list(EPISODE_COLUMNS)
    tables: list[Any] = [_joint_table(rows, n - 1)] if joint else [table.copy() for table in q]
    return EngineResult(pd.DataFrame(columns), tables, generator.bit_generator.state)
