"""The compiled pieces of the arm's engine loop: physics, state layout, steps written once.

Holds the arm's physics compiled (:data:`COMPILED_PHYSICS`), the layout of the learners' state in
plain arrays, the rules' kernels as the loop inlines them, and the loop's pieces: states that
need the geometry, the cooperative rules' part of a message, the joint learner's keys, act and
learning, a dense learner's bootstrap value, message and learning, the deferred feedback of
``bootstrap="next-decision"``, an episode's start and end. :mod:`mesa_rtd_models.mjr.engine`
holds the loop, with the pieces of its step spliced in (:func:`mesa_rtd.compiled.splice`);
nothing here imports the model.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, types
from numba.typed import Dict

from mesa_rtd import compiled, kernels
from mesa_rtd.compiled import (
    RULE_KERNELS,
    cache_folder,
    cached,
    compile_function,
    compile_functions,
    tables,
)
from mesa_rtd_models.mjr import physics
from mesa_rtd_models.mjr.episodes import EPISODE_COLUMNS
from mesa_rtd_models.mjr.physics import N_ACTIONS, ROTATIONS

__all__ = ["COMPILED_PHYSICS"]

# ------------------------------------------------------------------ the physics, compiled
#: The functions of :mod:`mesa_rtd_models.mjr.physics` as the kernels run them (numba dispatchers).
COMPILED_PHYSICS = compile_functions(
    physics,
    (
        "point_distance", "forward_kinematics", "tip_position", "rotate", "turn_link",
        "rotate_all", "cell_of", "random_pose", "draw_pose", "draw_target", "pivot_frame",
        "link_orientation", "pose_state", "bearing_sector", "target_relative_state",
        "encode_state", "grand_prix_reward", "sparse_reward", "step_cost_reward", "step_reward",
        "is_deadlock", "slip_action", "predecessor_action_state", "draw_listed_target",
        "over_torque_budget", "torque_penalised",
    ),
)  # fmt: skip
point_distance = COMPILED_PHYSICS.point_distance
forward_kinematics = COMPILED_PHYSICS.forward_kinematics
tip_position = COMPILED_PHYSICS.tip_position
rotate = COMPILED_PHYSICS.rotate
rotate_all = COMPILED_PHYSICS.rotate_all
turn_link = COMPILED_PHYSICS.turn_link
cell_of = COMPILED_PHYSICS.cell_of
draw_pose = COMPILED_PHYSICS.draw_pose
draw_target = COMPILED_PHYSICS.draw_target
pivot_frame = COMPILED_PHYSICS.pivot_frame
encode_state = COMPILED_PHYSICS.encode_state
link_orientation = COMPILED_PHYSICS.link_orientation
step_reward = COMPILED_PHYSICS.step_reward
is_deadlock = COMPILED_PHYSICS.is_deadlock
slip_action = COMPILED_PHYSICS.slip_action
draw_listed_target = COMPILED_PHYSICS.draw_listed_target
over_torque_budget = COMPILED_PHYSICS.over_torque_budget
torque_penalised = COMPILED_PHYSICS.torque_penalised

# The kernels inline the physics, the rules' kernels, the tables' functions and this module's:
# numba stamps a cache with the source of its own file only, so the folder is named after theirs.
# mesa_rtd.compiled splices the engine's loop (splice): a change to it changes the kernels too.
_CACHE_DIR = cache_folder("engine-physics", physics, kernels, tables, compiled, __file__)


def _cached(**options: Any) -> Any:
    """``njit(cache=True)`` with the cache in the engine's folder."""
    return cached(_CACHE_DIR, **options)


# ------------------------------------------------------------------------ derived codes
#: How a rule's update is applied (its Rule.update, Params.update): TD's, lenient-q's (a draw
#: forgives a negative error, temperatures), distributed-q's (a max and a stored policy). The
#: last two run on independent learners only (one environment message a step).
_UPDATES = {"td": 0, "lenient": 1, "distributed": 2}
_PLAIN, _LENIENT, _DISTRIBUTED = _UPDATES.values()

#: The kernel's per-episode outputs: integer and float columns of EPISODE_COLUMNS.
_INT_COLUMNS = ("Steps", "Success", "Deadlock", "GuardSteps")
_FLOAT_COLUMNS = ("MeanRTDError", "FinalDistance", "PathLength", "StraightDistance", "RootRotation")
_I_STEPS, _I_SUCCESS, _I_DEADLOCK, _I_GUARD = (_INT_COLUMNS.index(c) for c in _INT_COLUMNS)
_F_ERROR, _F_FINAL, _F_PATH, _F_STRAIGHT, _F_ROOT = (
    _FLOAT_COLUMNS.index(c) for c in _FLOAT_COLUMNS
)
assert {"Episode", *_INT_COLUMNS, *_FLOAT_COLUMNS} == set(EPISODE_COLUMNS)

_JOINT_KEY = tables.JOINT_KEY
_JOINT_ROW = tables.JOINT_ROW
_TRACE_KEY = tables.TRACE_KEY

#: Dense learners' integers (learner, field): how many trace entries were marked since the last
#: clear (0: none, DenseTraces' ``_any`` false), the span from the lowest of them to past the
#: highest, the current pair and whether there is one; from column :data:`_LISTED` on, the
#: entries marked, each once. Every trace outside them is 0 and stays 0 when faded, so a step
#: fades and applies either the span or the list (:func:`_short_span`), the same numbers: the
#: span's contiguous walk is the faster on a small table (link orientation: 216 entries), the
#: list (at most one entry a step) on a large one, where the span covered thousands of
#: target-relative states. Their Q-tables are q (learner, state, action) and the traces ef
#: (learner, state·N_ACTIONS + action).
_DENSE_FIELDS = ("count", "span_low", "span_high", "pair_s", "pair_a", "has_pair")
_COUNT, _SPAN_LOW, _SPAN_HIGH, _PAIR_S, _PAIR_A, _HAS_PAIR = range(len(_DENSE_FIELDS))
_LISTED = len(_DENSE_FIELDS)
#: The span is walked while it is at most this many times as long as the list (a contiguous
#: walk costs a fraction of an indexed one).
_SPAN_FACTOR = 4
#: Every learner's step accumulators (TDLearner._reset_step) and its value range
#: [low − slack, high + slack] (the tables' initial value is 0.0), as (learner, field).
_STEP_FIELDS = ("value", "has", "rate", "current", "trace", "abs", "weight", "low", "high", "slack")
_VALUE, _HAS, _RATE, _CURRENT, _TRACE, _ABS, _WEIGHT, _LOW, _HIGH, _SLACK = range(len(_STEP_FIELDS))
# The joint learner: rows {state: {action: value}}, traces {(state, action): e}, and its current
# pair (state words, action, whether it has one) in a 4-array.


# ------------------------------------------------------------------ the rules' arithmetic
td_error = RULE_KERNELS.td_error
accumulate = RULE_KERNELS.accumulate
gain_guard = RULE_KERNELS.gain_guard
clamp = RULE_KERNELS.clamp
trace_discount = RULE_KERNELS.trace_discount
expected_value = RULE_KERNELS.expected_value
decayed = RULE_KERNELS.decayed
lenient_forgiveness = RULE_KERNELS.lenient_forgiveness
lenient_cooled = RULE_KERNELS.lenient_cooled
compensated_mean = tables.dense_mean
_sparse_get = tables.sparse_get
_sparse_best = tables.sparse_best
_sparse_mean = tables.sparse_mean
_sparse_greedy = tables.sparse_greedy
_start_joint = tables.sparse_start
_apply_joint = tables.sparse_apply
_joint_entries = tables.sparse_entries
#: The step size of the run's rule (``step_size(error, alpha, *parameters)``): a kernel's copy
#: of _run holds its rule's own (:func:`_kernel`); this one is the plain rules'.
_STEP_SIZE = compile_function(kernels.alpha_rate)


def _message_py(
    value, rate, current, trace, abs_sum, weight_sum, low, high, slack, reward, next_value,
    weight, alpha, gamma, has_traces, peng, best, parameters,
):  # fmt: skip
    """``TDLearner.receive`` on a learner's step sums and range; returns them updated.

    ``value`` is Q(s_t, a_t) before learning, ``best`` max Q(s_t, ·) (Peng's trace error),
    ``parameters`` the step size's own. Scalars in and out: it runs once per message, and every
    array argument of a compiled call costs an atomic incref and decref.
    """
    error = td_error(reward, gamma, next_value, value)
    trace_step = math.nan
    if has_traces and peng:
        trace_error = td_error(reward, gamma, next_value, best)
        trace_step = weight * _STEP_SIZE(trace_error, alpha, *parameters) * trace_error
    return accumulate(
        value, rate, current, trace, abs_sum, weight_sum, low, high, slack, reward, error, weight,
        _STEP_SIZE(error, alpha, *parameters), has_traces, trace_step,
    )  # fmt: skip


_receive = njit(inline="always")(_message_py)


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


# ------------------------------------------------------------ states that need the geometry
@_cached()
def _state_at(p, headings, index, cos_t, sin_t, target_x, target_y, predecessor_turn=0):
    """``Segment.observe`` by an encoder that needs the segment's pivot (not link orientation).

    Called, not inlined, and only for those encoders: link orientation, called for every
    segment every step, keeps today's code, while this function's array arguments cost
    reference counting and its body, inlined at each of its call sites, made the kernel slower
    for every encoder (JAL about 7% at 4 segments).
    """
    pivot_x, pivot_y, cos_h, sin_h = pivot_frame(
        headings, index, p.base_x, p.base_y, p.segment_length, cos_t, sin_t
    )
    return encode_state(
        p.encoder, headings, index, pivot_x, pivot_y, cos_h, sin_h, target_x, target_y,
        p.cell_size, p.grid_size, p.segment_length, predecessor_turn,
    )  # fmt: skip


@_cached()
def _reward_without(
    p, j, headings, turns, without, previous_distance, center_x, center_y, target_c, target_r,
    cos_t, sin_t, reward_params,
):  # fmt: skip
    """r_−j: the step's reward on the pose without segment j's turn.

    ``MultiJointRobot.reward_without(j)``, by :func:`mesa_rtd_models.mjr.physics.step_reward`;
    ``without`` is work space for the pose.
    """
    for k in range(without.shape[0]):
        without[k] = headings[k]
    rotate(without, j, -turns[j], p.turn)
    x, y = tip_position(without, p.base_x, p.base_y, p.segment_length, cos_t, sin_t)
    column, row = cell_of(x, y, p.cell_size)
    distance = point_distance(x, y, center_x, center_y)
    reached_without = column == target_c and row == target_r
    return step_reward(p.reward, reward_params, previous_distance, distance, reached_without)


@_cached()
def _cooperative_feedback(
    rng, p, j, reached, share, next_value, acc, headings, turns, without, temps, targets, after,
    previous_distance, center_x, center_y, target_c, target_r, cos_t, sin_t, reward_params, s, a,
    alpha,
):  # fmt: skip
    """What a cooperative rule adds to learner ``j``'s environment feedback; (reward, rate).

    Mirrors ``Segment.environment_feedback`` with difference rewards (the reward is
    r − r_−j, r_−j by :func:`mesa_rtd_models.mjr.physics.step_reward` on the pose without segment
    j's turn, as ``MultiJointRobot.reward_without`` takes it), then the rule's part of
    ``TDLearner.receive`` for the one message: distributed-q's target r + γ·max Q(s′);
    hysteretic-q's rate β for δ < 0; lenient-q's draw for δ < 0 and its temperature update
    (``LenientQLearning.learn``: T(s, a) does not enter the update, so it may cool here).
    Called, not inlined, and only in the general kernel: its array arguments cost reference
    counts, as :func:`_state_at`'s do.
    """
    heard = share
    if p.difference:
        heard = share - _reward_without(
            p, j, headings, turns, without, previous_distance, center_x, center_y, target_c,
            target_r, cos_t, sin_t, reward_params,
        )  # fmt: skip
    rate = alpha  # the learners' α now (it may decay per episode)
    if p.update == _DISTRIBUTED:
        targets[j] = heard + p.gamma * next_value
    elif p.update == _LENIENT:
        # A negative error is applied only if the draw falls below the forgiveness threshold.
        if td_error(heard, p.gamma, next_value, acc[j, _VALUE]) < 0.0 and not (
            rng.random() < lenient_forgiveness(p.moderation, temps[j, s, a])
        ):
            rate = 0.0
        t = temps[j, s, a]
        if reached:
            temps[j, s, a] = p.temperature_decay * t
        else:
            total = 0.0
            for b in range(N_ACTIONS):
                total += temps[j, after, b]
            temps[j, s, a] = lenient_cooled(t, total / N_ACTIONS, p.temperature_decay, p.diffusion)
    return heard, rate


# ----------------------------------------------------------- the joint learner (SparseQTable)
@njit(cache=True, inline="always")
def _joint_key(p, headings):
    """The joint state (the members' states, member 0 first) packed base ``n_states``.

    For link orientation (:func:`_joint_key_at` for the others): each member's state is
    :func:`mesa_rtd_models.mjr.physics.link_orientation` itself, not ``encode_state``'s branch on
    the encoder's code. Returns (high word, low word), ``states_per_word`` states to a word.
    """
    k = headings.shape[0] - 1
    low = 0
    for m in range(min(k, p.states_per_word) - 1, -1, -1):
        low = low * p.n_states + link_orientation(headings, m)
    high = 0
    for m in range(k - 1, p.states_per_word - 1, -1):
        high = high * p.n_states + link_orientation(headings, m)
    return (high, low)


@_cached()
def _joint_key_at(p, headings, cos_t, sin_t, target_x, target_y):
    """:func:`_joint_key` by an encoder that needs the members' pivots (:func:`_state_at`).

    The same packing written apart and called, not inlined: with the tables as arguments and
    this branch in it, link orientation's key cost JAL about a tenth of its speed.
    """
    k = headings.shape[0] - 1
    low = 0
    for m in range(min(k, p.states_per_word) - 1, -1, -1):
        low = low * p.n_states + _state_at(p, headings, m, cos_t, sin_t, target_x, target_y)
    high = 0
    for m in range(k - 1, p.states_per_word - 1, -1):
        high = high * p.n_states + _state_at(p, headings, m, cos_t, sin_t, target_x, target_y)
    return (high, low)


# ---------------------------------------------------- a dense learner's message and learning
# The engine's loop holds these spliced (mesa_rtd.compiled.splice: a compiled call there costs
# the step loop its array arguments); the deferred feedback below calls them compiled.
@_cached()
def _dense_next(p, q, j, after, epsilon):
    """The value dense learner ``j`` bootstraps on from state ``after``.

    max Q(after, ·), or for a rule that bootstraps on the chosen action the ε-greedy policy's
    expectation, (1 − ε)·max + ε·mean (``EpsilonGreedy.expected_value``).
    """
    next_value = q[j, after, 0]
    for b in range(1, N_ACTIONS):
        if q[j, after, b] > next_value:
            next_value = q[j, after, b]
    if p.sarsa_style:
        mean = compensated_mean(q[j, after])
        next_value = (1.0 - epsilon) * next_value + epsilon * mean
    return next_value


@_cached()
def _hold_value(q, di, acc, i):
    """The step's first message to learner ``i`` holds Q(s_t, a_t) of its pair (``_deliver``)."""
    if acc[i, _HAS] == 0.0:
        acc[i, _VALUE] = q[i, di[i, _PAIR_S], di[i, _PAIR_A]]
        acc[i, _HAS] = 1.0


@_cached()
def _deliver(p, q, di, acc, i, carried, next_value, weight, rate, parameters):
    """``TDLearner.receive`` of one message to dense learner ``i``, into its step sums.

    The message carries the reward ``carried`` and the value ``next_value``, with ``weight``
    (its influence decay) and step rate ``rate``; ``parameters`` are the step size's own.
    """
    si = di[i, _PAIR_S]
    traced = di[i, _COUNT] != 0
    _hold_value(q, di, acc, i)  # after the loads above, which it repeats (no store between)
    best = 0.0  # max Q(s_t, ·), for Peng's trace error
    if p.peng and traced:
        best = q[i, si, 0]
        for b in range(1, N_ACTIONS):
            if q[i, si, b] > best:
                best = q[i, si, b]
    (
        acc[i, _RATE], acc[i, _CURRENT], acc[i, _TRACE], acc[i, _ABS], acc[i, _WEIGHT],
        acc[i, _LOW], acc[i, _HIGH], acc[i, _SLACK],
    ) = _receive(
        acc[i, _VALUE], acc[i, _RATE], acc[i, _CURRENT], acc[i, _TRACE], acc[i, _ABS],
        acc[i, _WEIGHT], acc[i, _LOW], acc[i, _HIGH], acc[i, _SLACK], carried, next_value,
        weight, rate, p.gamma, traced, p.peng, best, parameters,
    )  # fmt: skip


@_cached()
def _dense_learn(q, qf, ef, di, acc, j):
    """``TDLearner.learn`` of dense learner ``j`` with both guards: (error, guarded).

    Its step sums applied to its pair, and along its traces: Q += step · E, kept in range.
    Where no entry is listed E = 0, and Q + step·0 = Q (Q never holds -0.0 and the step is
    finite), which lies in range already.
    """
    s = di[j, _PAIR_S]
    a = di[j, _PAIR_A]
    trace_here = ef[j, s * N_ACTIONS + a] if di[j, _COUNT] else 0.0
    current_step, trace_step, guarded = gain_guard(
        acc[j, _RATE], trace_here, acc[j, _CURRENT], acc[j, _TRACE]
    )
    low = acc[j, _LOW] - acc[j, _SLACK]
    high = acc[j, _HIGH] + acc[j, _SLACK]
    if trace_step != 0.0:
        if _short_span(di, j):
            values = qf[j, di[j, _SPAN_LOW] : di[j, _SPAN_HIGH]]
            eligible = ef[j, di[j, _SPAN_LOW] : di[j, _SPAN_HIGH]]
            for i in range(values.shape[0]):
                values[i], hit = clamp(values[i] + trace_step * eligible[i], low, high)
                guarded |= hit
        else:
            for listing in range(_LISTED, _LISTED + di[j, _COUNT]):
                cell = di[j, listing]
                qf[j, cell], hit = clamp(qf[j, cell] + trace_step * ef[j, cell], low, high)
                guarded |= hit
    q[j, s, a], hit = clamp(q[j, s, a] + current_step, low, high)
    guarded |= hit
    return acc[j, _ABS] / acc[j, _WEIGHT], guarded


# ------------------------------------------------- deferred environment feedback (next-decision)
# bootstrap="next-decision" delivers a step's environment feedback in the next step's act, just
# before the learner chooses: the loop's own message and learning, called (general kernel only).
@_cached()
def _deferred_dense(p, j, after, share, q, qf, ef, di, acc, alpha, epsilon):
    """Dense learner ``j`` learns the pending ``share`` bootstrapping on its state ``after``.

    ``environment_feedback(share, False)`` received with weight 1, then ``TDLearner.learn``
    with both guards, on the current pair (the step's before): returns (error, guarded). The
    step sums are reset first, as ``learn`` reset them after the messages of the step before.
    """
    for field in range(_HAS, _WEIGHT + 1):
        acc[j, field] = 0.0
    _deliver(p, q, di, acc, j, share, _dense_next(p, q, j, after, epsilon), 1.0, alpha, ())
    return _dense_learn(q, qf, ef, di, acc, j)


@_cached()
def _deferred_joint(p, after, share, rows, traces, acc, pair, n_joint, alpha, epsilon):
    """:func:`_deferred_dense` for the joint learner: ``after`` is its decision state's key.

    The step sums reset, then the step's learning of the joint learner (:func:`_joint_learn`)
    on the pending share, bootstrapping on ``after``.
    """
    for field in range(_HAS, _WEIGHT + 1):
        acc[0, field] = 0.0
    return _joint_learn(
        p, after, False, share, rows, traces, pair, acc, n_joint, alpha, epsilon, ()
    )


# ---------------------------------------------------------------- an episode's start and end
@njit(cache=True, inline="always")
def _short_span(di, j):
    """Whether dense learner ``j``'s traces are walked over their span rather than their list."""
    return di[j, _SPAN_HIGH] - di[j, _SPAN_LOW] <= _SPAN_FACTOR * di[j, _COUNT]


@njit(cache=True, inline="always")
def _clear_traces(ef, di, j):
    """``DenseTraces.clear`` of dense learner ``j``: its marked entries back to 0, none marked."""
    if _short_span(di, j):
        ef[j, di[j, _SPAN_LOW] : di[j, _SPAN_HIGH]] = 0.0
    else:
        for k in range(_LISTED, _LISTED + di[j, _COUNT]):
            ef[j, di[j, k]] = 0.0
    di[j, _COUNT] = 0
    di[j, _SPAN_LOW] = ef.shape[1]
    di[j, _SPAN_HIGH] = 0


@njit(cache=True, inline="always")
def _end_episode(p, ef, di, acc, traces, pair):
    """``activation.end_episode``: traces cleared, no current pair, the range widened by slack."""
    for i in range(acc.shape[0]):
        acc[i, _LOW] -= acc[i, _SLACK]
        acc[i, _HIGH] += acc[i, _SLACK]
        acc[i, _SLACK] = 0.0
    if p.joint:
        traces.clear()
        pair[3] = 0
        return
    for j in range(di.shape[0]):
        _clear_traces(ef, di, j)
        di[j, _HAS_PAIR] = 0


@njit(cache=True, inline="always")
def _draw(rng, p, initial_headings, cos_t, sin_t, xs, ys, target_cells):
    """``MultiJointRobot._draw_target``: (ok, column, row)."""
    if p.listed_targets:
        column, row = draw_listed_target(rng, target_cells)
        return True, column, row
    return draw_target(
        rng, initial_headings, p.base_x, p.base_y, p.segment_length, p.cell_size, cos_t, sin_t,
        p.turn, xs, ys,
    )  # fmt: skip


@njit(cache=True, inline="always")
def _flags(p):
    """The general kernel's step flags, read from the run's numbers (see ``_episode``)."""
    return (
        p.joint, p.simultaneous, p.encoder == physics.LINK_ORIENTATION, p.action_noise > 0.0,
        p.learns, p.update != _PLAIN or p.difference or p.credit, p.next_decision,
        p.torque_budget > 0,
    )  # fmt: skip


@_cached()
def _allocate(p, n_segments, joint, extended):
    """A run's learner state, per-episode rows and work arrays, as ``_run`` starts them.

    The dense learners' Q-tables q (learner, state, action), its flat view qf, traces ef and
    integers di (:data:`_DENSE_FIELDS`), every learner's step sums acc (:data:`_STEP_FIELDS`),
    the joint learner's rows, traces and pair, the cooperative rules' state (empty unless the
    run's rule needs it: lenient-q's temperatures T(s, a), distributed-q's stored policy, -1
    for none yet, and each learner's target of the step, r + γ·max Q(s′)), and the pose without
    one segment's turn (difference rewards).
    """
    n_acting = n_segments - 1
    n_dense = 0 if joint else n_acting
    n_cells = p.n_states * N_ACTIONS
    q = np.zeros((n_dense, p.n_states, N_ACTIONS))
    ef = np.zeros((n_dense, n_cells))
    # An episode marks at most one entry a step (the pair before the step's), each listed once.
    listed = min(n_cells, p.max_episode_steps + 1)
    di = np.zeros((n_dense, _LISTED + listed), np.int64)
    di[:, _SPAN_LOW] = n_cells
    acc = np.zeros((1 if joint else n_acting, len(_STEP_FIELDS)))
    if p.initial_value != 0.0:
        q[:] = p.initial_value
        acc[:, _LOW] = p.initial_value  # TDLearner._reset_range starts at the initial value
        acc[:, _HIGH] = p.initial_value
    lenient = extended and p.update == _LENIENT
    distributed = extended and p.update == _DISTRIBUTED
    temps = np.full((n_dense if lenient else 0, p.n_states, N_ACTIONS), p.max_temperature)
    stored = np.full((n_dense if distributed else 0, p.n_states), -1, np.int64)
    rows_allocated = min(p.max_episodes, 1024)
    return (
        q, q.reshape((n_dense, n_cells)), ef, di, acc, Dict.empty(_JOINT_KEY, _JOINT_ROW),
        Dict.empty(_TRACE_KEY, types.float64), np.zeros(4, np.int64), np.zeros(n_acting, np.int64),
        np.zeros(n_acting, np.int64), np.zeros((rows_allocated, len(_INT_COLUMNS)), np.int64),
        np.zeros((rows_allocated, len(_FLOAT_COLUMNS))), np.zeros(p.window), np.zeros(p.window),
        np.zeros(n_segments + 1), np.zeros(n_segments + 1), np.zeros(n_segments, np.int64),
        temps, stored, np.zeros(n_dense if distributed else 0), np.zeros(n_segments, np.int64),
    )  # fmt: skip


@_cached()
def _joint_act(rng, p, key, headings, turns, rows, traces, pair, acc, n_joint, epsilon, noisy):
    """``JointAgent.act()``: one ε-greedy composite action from ``key``, each member's turn.

    The engine's loop holds it spliced (:func:`mesa_rtd.compiled.splice`).
    """
    if rng.random() < epsilon:
        a = rng.integers(0, n_joint)
        greedy = _sparse_get(rows, key, a) == _sparse_best(rows, key, n_joint)
    else:
        a = _sparse_greedy(rng, rows, key, n_joint)
        greedy = True
    if p.learns:  # TDLearner.start; an evaluation (or random) starts no pair
        discount = trace_discount(p.trace_mode, p.gamma, p.trace_decay, greedy)
        previous = (pair[0], pair[1], pair[2])
        _start_joint(key, a, discount, previous, pair[3] != 0, p.replacing, p.cutoff, traces)
        pair[0], pair[1], pair[2], pair[3] = key[0], key[1], a, 1
        for field in range(_HAS, _WEIGHT + 1):  # _reset_step
            acc[0, field] = 0.0
    composite = a
    for m in range(turns.shape[0]):
        member = composite % N_ACTIONS
        if noisy:  # each member's share slips as it is performed
            member = slip_action(rng, member, p.action_noise, N_ACTIONS)
        turns[m] = ROTATIONS[member]
        composite //= N_ACTIONS
    rotate_all(headings, turns, p.turn)


@_cached()
def _joint_learn(
    p, after, reached, reward, rows, traces, pair, acc, n_joint, alpha, epsilon, parameters
):
    """``activation.feed_back`` of the joint learner: it hears the environment, learns.

    ``after`` is the key of the state the step reached (not read if ``reached``),
    ``parameters`` the step size's own. Returns (error, guarded). The engine's loop holds it
    spliced (:func:`mesa_rtd.compiled.splice`), with the ``_receive`` of the run's step size;
    ``_deferred_joint`` calls it compiled.
    """
    key = (pair[0], pair[1])
    action = pair[2]
    next_value = 0.0
    if not reached:
        next_value = _sparse_best(rows, after, n_joint)
        if p.sarsa_style:
            mean = _sparse_mean(rows, after, n_joint)
            next_value = (1.0 - epsilon) * next_value + epsilon * mean
    traced = len(traces) > 0
    best = _sparse_best(rows, key, n_joint) if p.peng and traced else 0.0
    if acc[0, _HAS] == 0.0:
        acc[0, _VALUE] = _sparse_get(rows, key, action)
        acc[0, _HAS] = 1.0
    (
        acc[0, _RATE], acc[0, _CURRENT], acc[0, _TRACE], acc[0, _ABS], acc[0, _WEIGHT],
        acc[0, _LOW], acc[0, _HIGH], acc[0, _SLACK],
    ) = _receive(
        acc[0, _VALUE], acc[0, _RATE], acc[0, _CURRENT], acc[0, _TRACE], acc[0, _ABS],
        acc[0, _WEIGHT], acc[0, _LOW], acc[0, _HIGH], acc[0, _SLACK], reward,
        next_value, 1.0, alpha, p.gamma, traced, p.peng, best, parameters,
    )  # fmt: skip
    error = 0.0
    guarded = False
    if acc[0, _WEIGHT] != 0.0:  # TDLearner.learn
        trace_here = traces.get((key[0], key[1], action), 0.0)
        current_step, trace_step, stopped = gain_guard(
            acc[0, _RATE], trace_here, acc[0, _CURRENT], acc[0, _TRACE]
        )
        low = acc[0, _LOW] - acc[0, _SLACK]
        high = acc[0, _HIGH] + acc[0, _SLACK]
        if trace_step != 0.0:
            stopped |= _apply_joint(rows, traces, trace_step, low, high)
        value, hit = clamp(_sparse_get(rows, key, action) + current_step, low, high)
        if key not in rows:
            rows[key] = Dict.empty(types.int64, types.float64)
        rows[key][action] = value
        guarded = stopped or hit
        error = acc[0, _ABS] / acc[0, _WEIGHT]
    return error, guarded


@_cached()
def _distributed_learn(q, stored, targets, di, acc, j):
    """``DistributedQLearning.learn`` of learner ``j``: Q only rises; π(s) moves on improvement.

    Returns the step's error.
    """
    s = di[j, _PAIR_S]
    a = di[j, _PAIR_A]
    target = targets[j]
    if target > q[j, s, a]:
        best = q[j, s, 0]
        for b in range(1, N_ACTIONS):
            if q[j, s, b] > best:
                best = q[j, s, b]
        q[j, s, a] = target
        if target > best:
            stored[j, s] = a
    return acc[j, _ABS] / acc[j, _WEIGHT]


@_cached()
def _finish_episode(p, row, ints, floats, outcome, trail_x, trail_y, ef, di, acc, traces, pair):
    """``MultiJointRobot._finish_episode``: the episode's row, then ``activation.end_episode``.

    ``outcome`` is what ``_episode`` returns. Returns the rows, grown if they were full. The
    engine's loop holds it spliced (:func:`mesa_rtd.compiled.splice`).
    """
    (
        steps, reached, guard_steps, error_sum, final_distance, path_length, root_rotation,
        n_pushed, start_x, start_y, tip_x, tip_y,
    ) = outcome  # fmt: skip
    count = min(n_pushed, p.window)
    deadlock = not reached and is_deadlock(trail_x, trail_y, n_pushed - count, count, p.cell_size)
    if row >= ints.shape[0]:
        ints, floats = _grow(ints, floats, row)
    ints[row, _I_STEPS] = steps
    ints[row, _I_SUCCESS] = reached
    ints[row, _I_DEADLOCK] = deadlock
    ints[row, _I_GUARD] = guard_steps
    floats[row, _F_ERROR] = error_sum / steps
    floats[row, _F_FINAL] = final_distance
    floats[row, _F_PATH] = path_length
    floats[row, _F_STRAIGHT] = point_distance(start_x, start_y, tip_x, tip_y)
    floats[row, _F_ROOT] = root_rotation
    _end_episode(p, ef, di, acc, traces, pair)
    return ints, floats
