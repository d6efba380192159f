"""A compiled engine for whole training runs of the arm, equal to the Mesa model bit for bit.

:func:`run_compiled` runs one built-in algorithm of
:class:`~mesa_rtd_models.mjr.model.MultiJointRobot` from its first episode to its last in
numba-compiled kernels. For the same parameters and integer seed it returns the model's per-episode
rows and final Q-tables exactly::

    arm = MultiJointRobot(rng=seed, **params)
    arm.run_model()
    arm.datacollector.get_model_vars_dataframe()   # == run_compiled(seed, **params).episodes

What is shared and what is mirrored:

* The arm's physics is not here. Forward kinematics, rotations, the cell of a point, target
  draws, the reward, the deadlock test and the state encoder are the functions of
  :mod:`mesa_rtd_models.mjr.physics`, which the Mesa model calls as Python and this module compiles
  unchanged (:data:`COMPILED_PHYSICS`). A new encoder or reward there is one function and a
  code; both engines see it.
* The rules' arithmetic is not here either. The TD error, the step sizes (a user's rule's own
  function too), the message accumulation, the gain guard, the clamp, the trace discounts and
  the schedules are :mod:`mesa_rtd.kernels`, and the sparse table's queries and traces
  :mod:`mesa_rtd.compiled.tables`; which of them a rule takes is its declaration
  (:class:`mesa_rtd.rules.Rule`), and who hears whom the activation's
  :meth:`~mesa_rtd.activation.InfluenceActivation.schedule`, which the feedback loop walks.
  What is written here is the arm's loop (``_run`` over the episodes, ``_episode`` over
  their steps, ``_feed_back`` along the schedule) over dense learner state kept in plain arrays
  (ε-greedy, the trace spans, applying a step), with the kernels inlined; its pieces that run
  once an episode, the joint learner's steps and the layout of that state are
  :mod:`~mesa_rtd_models.mjr.engine_parts`, and what a model's parameters become
  :mod:`~mesa_rtd_models.mjr.engine_setup`. The equality tests
  (``tests/models/mjr/test_engine.py``: every algorithm and rule, rows, tables and generator
  state compared exactly) hold it to the Python learners.
* The codes are derived, not declared: the wiring flags from
  :attr:`~mesa_rtd_models.mjr.algorithms.Algorithm.wiring`, the rule behaviour from the rule
  class's :attr:`~mesa_rtd.TDLearner.rule`, the output columns from
  :data:`~mesa_rtd_models.mjr.episodes.EPISODE_COLUMNS`, the table shape from the state encoder's
  ``n_states`` and :data:`~mesa_rtd_models.mjr.physics.N_ACTIONS`.

Equal, not similar: the kernels repeat the model's floating-point operations in the model's
order (TD errors, the gain guard, traces faded and applied entry by entry, CPython's
compensated ``sum()`` in the ε-greedy mean as :meth:`mesa_rtd.DenseQTable.mean` takes it; the
physics is the same code), and they draw from a ``numpy.random.Generator`` seeded like Mesa's
``model.rng`` (``np.random.default_rng(seed)``; Mesa draws nothing from it at construction), in
the model's order. numba's ``Generator.random()`` and ``Generator.integers(low, high[, size])``
advance the same bit generator as NumPy's and give the same numbers, so every ε-greedy draw,
tie-break and random target matches; the generator's state after a run equals the model's too
(:attr:`~mesa_rtd_models.mjr.engine_setup.EngineResult.rng_state`).

Supported: every algorithm in :data:`~mesa_rtd_models.mjr.model.ALGORITHMS` (``random``: ε-greedy's
draws at ε = 1, no feedback, NaN errors; lenient-q, distributed-q and difference rewards on
independent learners, in the general kernel) and every registered rule that declares itself
(:func:`mesa_rtd.rules.rule_of`), every rule as ``joint_rule``, both trace kinds, ε-greedy,
``max_influence_distance``, ``feedback_reward``, ``environment_feedback`` (with ``"every-agent"``
each segment's environment message follows those from downstream, as in the model's inbox),
``bootstrap`` (``"next-decision"``, in the general kernel only), ``module_size`` and
``module_decay`` (through the schedule), ``action_noise`` (slips drawn where the model draws them),
every target and start pose, ``grid_size`` or ``cell_size``, the ε and α schedules, the state
encoders and rewards of :mod:`mesa_rtd_models.mjr.world` by name or as objects, and every numeric
parameter. JAL's sparse joint table is keyed by the joint state packed base ``n_states`` into two
int64 words: arms up to :data:`MAX_JOINT_SEGMENTS` segments fit with link orientation (72 states),
11 with target-relative states, 9 with pose states on a 20 × 20 grid. Anything else (softmax, a
custom state encoder or reward, ``segment_class``, ``learner_class``, a registered rule that
overrides a hook without declaring itself, ``segment_reporters``, a seed that is not an integer)
raises ``ValueError`` naming the parameter: use the Mesa model for those.

The kernel is compiled per plan (``_kernel``, ``Plan``): a run at link orientation,
without action noise, of an algorithm that learns takes a kernel specialised to its wiring
(joint, sequential or simultaneous), in which those flags are constants and the step holds one
code path; every other run (the task variants, action noise, ``random``) takes the general
kernel, which reads the flags at run time (so do runs with an ε or α schedule: in the
specialised kernels ε and α never change; and ``bootstrap="next-decision"``). So at most
four kernels are compiled, each once.

Compiled code is cached on disk (numba ``cache=True``). numba stamps a cache with the source
of the file a function is defined in only, so the kernels are cached in a folder named after a
hash of the physics, the rules' kernels, the tables and the engine's parts as well (a user's
step size: of its code too): editing any of them recompiles the kernels.
"""

from __future__ import annotations

import inspect
import math
from collections import namedtuple
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from numba import njit

from mesa_rtd import kernels
from mesa_rtd.compiled import cache_folder, cached, compile_function, rebound, splice, tables
from mesa_rtd.validation import check_int
from mesa_rtd_models.mjr import engine_parts as parts
from mesa_rtd_models.mjr import physics
from mesa_rtd_models.mjr.arguments import MAX_INT64
from mesa_rtd_models.mjr.engine_parts import (
    _CACHE_DIR,
    _COUNT,
    _DISTRIBUTED,
    _HAS,
    _HAS_PAIR,
    _LISTED,
    _PAIR_A,
    _PAIR_S,
    _PLAIN,
    _SPAN_HIGH,
    _SPAN_LOW,
    _WEIGHT,
    COMPILED_PHYSICS,
    _allocate,
    _clear_traces,
    _cooperative_feedback,
    _deferred_dense,
    _deferred_joint,
    _deliver,
    _dense_learn,
    _dense_next,
    _distributed_learn,
    _draw,
    _finish_episode,
    _flags,
    _hold_value,
    _joint_act,
    _joint_key,
    _joint_key_at,
    _joint_learn,
    _message_py,
    _reward_without,
    _short_span,
    _state_at,
    cell_of,
    compensated_mean,
    draw_pose,
    link_orientation,
    over_torque_budget,
    point_distance,
    rotate,
    slip_action,
    step_reward,
    tip_position,
    torque_penalised,
    trace_discount,
    turn_link,
)
from mesa_rtd_models.mjr.engine_setup import (
    MAX_JOINT_SEGMENTS,
    EngineResult,
    JointTable,
    Params,
    _check_seed,
    _check_supported,
    _episodes,
    _initial_tables,
    _joint_table,
    _params,
    _rule,
    _tables,
)
from mesa_rtd_models.mjr.evaluation import EVALUATION_SEED
from mesa_rtd_models.mjr.model import MultiJointRobot
from mesa_rtd_models.mjr.physics import N_ACTIONS, ROTATIONS, STEP_DEGREES

__all__ = [
    "COMPILED_PHYSICS",
    "MAX_JOINT_SEGMENTS",
    "EngineResult",
    "JointTable",
    "check_supported",
    "compensated_mean",
    "evaluate_compiled",
    "run_compiled",
]

#: The flags a specialised kernel is compiled for (:func:`_kernel`): the joint learner, the
#: simultaneous wiring, link-orientation states, action noise, learning, and a cooperative
#: rule's update or difference rewards (``extended``: never in a specialised kernel).
Plan = namedtuple("Plan", "joint simultaneous by_link noisy learns extended", defaults=(False,))
# The plan the loop's globals hold: _FIXED false reads the flags from p at run time (the general
# kernel); true takes them from _PLAN, a constant of the kernel's own globals.
_FIXED = False
_PLAN = Plan(False, False, False, False, False, False)


def _run(
    rng, p, initial_headings, cos_t, sin_t, reward_params, order, hears, start, senders,
    receivers, edge_weights, target_cells, initial_q, initial_rows,
):  # fmt: skip
    """Every episode of ``MultiJointRobot.run_model()``: its start, its steps, its end.

    Plain Python: :func:`_kernel` compiles it, generally or for one :class:`Plan`, with its
    pieces spliced in where it calls them (``_episode``, which calls ``_feed_back`` and the
    joint learner's ``_joint_act`` and ``_joint_learn``, and ``_finish_episode``;
    :func:`mesa_rtd.compiled.splice`).
    ``p`` holds the run's numbers (:class:`Params`), the other arguments its tables
    (:class:`Tables`, unpacked): numba increfs and decrefs an array taken out of a record at
    every use, while an array argument is borrowed, which made a step half as fast again.

    Returns ``(status, n_episodes, ints, floats, q, rows)``: status 0, or 1 where the model
    raises "could not draw a random target", 2 where it raises "could not draw a random start
    pose"; the per-episode integer and float columns; the dense Q-tables (learner, state,
    action); the joint learner's rows.
    """
    joint = _PLAN.joint if _FIXED else p.joint
    extended = _PLAN.extended if _FIXED else p.update != _PLAIN or p.difference or p.credit
    # Schedules take the general kernel (_plan): in a specialised one ε and α stay p's.
    scheduled = not _FIXED and (p.epsilon_decay != 1.0 or p.alpha_decay != 1.0)
    learns = _PLAN.learns if _FIXED else p.learns
    (
        q, qf, ef, di, acc, rows, traces, pair, turns, chosen, ints, floats, trail_x, trail_y, xs,
        ys, headings, temps, stored, targets, without,
    ) = _allocate(p, initial_headings.shape[0], joint, extended)  # fmt: skip
    if initial_q.shape[0] > 0:  # an evaluation starts from a trained run's tables
        q[:] = initial_q
    if len(initial_rows) > 0:
        rows = initial_rows
    start_pose = headings.copy()  # the step's start pose (torque_budget)
    target_c = p.target_c
    target_r = p.target_r
    if p.random_target:
        ok, target_c, target_r = _draw(rng, p, initial_headings, cos_t, sin_t, xs, ys, target_cells)
        if not ok:
            return 1, 0, ints, floats, q, rows
    max_episodes = p.max_episodes
    # ε and α in force: the schedules change them at each episode's end.
    epsilon = p.epsilon
    alpha = p.alpha
    episode = 1
    while True:
        # _start_episode: the target first, since a random start pose avoids its cell.
        if p.random_target and episode > 1:
            ok, target_c, target_r = _draw(
                rng, p, initial_headings, cos_t, sin_t, xs, ys, target_cells
            )
            if not ok:
                return 1, episode - 1, ints, floats, q, rows
        elif p.cycle_targets:  # Evaluation.evaluate: episode k aims at the k-th cell, cycling
            cycled = (episode - 1) % target_cells.shape[0]
            target_c = target_cells[cycled, 0]
            target_r = target_cells[cycled, 1]
        headings[:] = initial_headings
        if p.random_pose and not draw_pose(
            rng, headings, p.base_x, p.base_y, p.segment_length, p.cell_size, target_c,
            target_r, cos_t, sin_t, p.turn,
        ):  # fmt: skip
            return 2, episode - 1, ints, floats, q, rows
        if episode > max_episodes:
            break  # the model starts (and draws the target of) one episode past its last
        outcome = _episode(
            rng, p, headings, start_pose, cos_t, sin_t, reward_params, order, hears, start,
            senders, receivers, edge_weights, q, qf, ef, di, acc, rows, traces, pair, turns,
            chosen, trail_x, trail_y, temps, stored, targets, without, target_c, target_r,
            epsilon, alpha,
        )  # fmt: skip
        row = episode - 1
        ints, floats = _finish_episode(
            p, row, ints, floats, outcome, trail_x, trail_y, ef, di, acc, traces, pair
        )
        # MultiJointRobot._decay_schedules: ε, then α (mesa_rtd_models.mjr.episodes.decayed).
        if scheduled and learns:
            if p.epsilon_decay != 1.0:
                epsilon = epsilon * p.epsilon_decay
                if epsilon < p.epsilon_min:
                    epsilon = p.epsilon_min
            if p.alpha_decay != 1.0:
                alpha = alpha * p.alpha_decay
                if alpha < p.alpha_min:
                    alpha = p.alpha_min
        if p.use_limit and outcome[3] / outcome[0] < p.limit:  # the mean RTD error
            max_episodes = episode  # running = False; the next episode still starts
        episode += 1
    return 0, max_episodes, ints, floats, q, rows


def _episode(
    rng, p, headings, start_pose, cos_t, sin_t, reward_params, order, hears, start, senders,
    receivers, edge_weights, q, qf, ef, di, acc, rows, traces, pair, turns, chosen, trail_x,
    trail_y, temps, stored, targets, without, target_c, target_r, epsilon, alpha,
):  # fmt: skip
    """Every step of one episode, from the start pose in ``headings``; what its row needs.

    Spliced into :func:`_run`, as are the pieces it calls: a compiled call costs the step loop
    its array arguments. numba increfs and decrefs every array handed to an inlined function
    whose body branches and loops, once per call (perf: NRT atomics 12× as many, the engine
    half as slow again), and a plain call each step ran RTD at about half the engine's speed
    and JAL at 0.85 of it (measured side by side).

    Returns (steps, reached, guard steps, sum of errors, final distance, path length, root
    rotation, tips pushed, start tip x and y, final tip x and y).
    """
    # The flags that choose the step's code paths. In a specialised kernel they are constants,
    # so its step holds one path: with every variant's code in one loop, the registers spill
    # and local-joint ran at 0.87 of the engine before the variants (1.04–1.08 specialised).
    if _FIXED:
        joint, simultaneous, by_link = _PLAN.joint, _PLAN.simultaneous, _PLAN.by_link
        noisy, learns, extended = _PLAN.noisy, _PLAN.learns, _PLAN.extended
        next_decision = budgeted = False
    else:
        joint, simultaneous, by_link, noisy, learns, extended, next_decision, budgeted = _flags(p)
    # A sequential arm whose segments see only the link they rotate (link orientation) turns
    # the links lazily: link j + 1 catches up with the turns of the segments before j just
    # before segment j observes it, and each link takes the turn of the segment just before it
    # at the end. The pose is the same integers as rotating every following link after each
    # segment, in linear time.
    lazy = not simultaneous and by_link
    distributed = extended and p.update == _DISTRIBUTED
    n_segments = headings.shape[0]
    n_acting = n_segments - 1
    n_joint = N_ACTIONS**n_acting if joint else 1  # JAL's composite actions
    parameters = p.step_parameters  # the step size's own
    tip_x, tip_y = tip_position(headings, p.base_x, p.base_y, p.segment_length, cos_t, sin_t)
    center_x = (target_c + 0.5) * p.cell_size
    center_y = (target_r + 0.5) * p.cell_size
    final_distance = point_distance(tip_x, tip_y, center_x, center_y)
    start_x, start_y = tip_x, tip_y
    trail_x[0], trail_y[0] = tip_x, tip_y
    n_pushed = 1
    steps = guard_steps = 0
    error_sum = path_length = root_rotation = 0.0
    # bootstrap="next-decision": whether the step before left environment feedback to deliver
    # at this step's decisions, its share, and the errors those deliveries learn.
    pending = False
    pending_share = deferred_total = 0.0
    while True:
        previous_x, previous_y, previous_distance = tip_x, tip_y, final_distance
        if budgeted:
            start_pose[:] = headings
        if joint:
            if by_link:
                key = _joint_key(p, headings)
            else:
                key = _joint_key_at(p, headings, cos_t, sin_t, center_x, center_y)
            if next_decision and pending:  # the step before's feedback, on this state
                deferred, hit = _deferred_joint(
                    p, key, pending_share, rows, traces, acc, pair, n_joint, alpha, epsilon
                )
                deferred_total += deferred
                guard_steps += hit
            _joint_act(
                rng, p, key, headings, turns, rows, traces, pair, acc, n_joint, epsilon, noisy
            )
        else:
            # activation.act() of the segments' own learners. Per segment: observe,
            # EpsilonGreedy.select, TDLearner.start with DenseTraces, _reset_step, perform.
            if simultaneous:
                for j in range(n_acting):  # every segment observes before any acts
                    if by_link:
                        turns[j] = link_orientation(headings, j)
                    else:
                        turns[j] = _state_at(p, headings, j, cos_t, sin_t, center_x, center_y)
            offset = 0
            for j in range(n_acting):
                if lazy and offset != 0:
                    heading = headings[j + 1] + offset
                    if heading >= p.turn:
                        heading -= p.turn
                    headings[j + 1] = heading
                if simultaneous:
                    s = turns[j]
                elif lazy:
                    s = link_orientation(headings, j)
                else:  # the links before j hold this step's turns already (rotate below)
                    s = _state_at(
                        p, headings, j, cos_t, sin_t, center_x, center_y,
                        turns[j - 1] if j > 0 else 0,
                    )  # fmt: skip
                if next_decision and pending and hears[j]:
                    # The step before's environment feedback, on the state j chooses from.
                    deferred, hit = _deferred_dense(
                        p, j, s, pending_share, q, qf, ef, di, acc, alpha, epsilon
                    )
                    deferred_total += deferred
                    guard_steps += hit
                best = q[j, s, 0]
                for b in range(1, N_ACTIONS):
                    if q[j, s, b] > best:
                        best = q[j, s, b]
                if rng.random() < epsilon:
                    a = rng.integers(0, N_ACTIONS)
                    greedy = q[j, s, a] == best
                elif distributed and stored[j, s] >= 0:
                    a = stored[j, s]  # StoredPolicyTable.greedy_action: π(s), no draw
                    greedy = True
                else:
                    greedy = True
                    ties = 0
                    for b in range(N_ACTIONS):
                        ties += q[j, s, b] == best
                    k = rng.integers(0, ties) if ties > 1 else 0
                    a = 0
                    for b in range(N_ACTIONS):
                        if q[j, s, b] == best:
                            if k == 0:
                                a = b
                                break
                            k -= 1
                if learns:  # TDLearner.start; an evaluation (or random) starts no pair
                    discount = trace_discount(p.trace_mode, p.gamma, p.trace_decay, greedy)
                    if discount == 0.0:
                        _clear_traces(ef, di, j)
                    else:
                        count = di[j, _COUNT]
                        if di[j, _HAS_PAIR]:
                            marked = di[j, _PAIR_S] * N_ACTIONS + di[j, _PAIR_A]
                            # A listed entry is non-zero, unless a replacing trace or underflow
                            # zeroed it: only then look it up.
                            listed = ef[j, marked] != 0.0
                            if not listed:
                                for k in range(_LISTED, _LISTED + count):
                                    if di[j, k] == marked:
                                        listed = True
                                        break
                            if not listed:
                                di[j, _LISTED + count] = marked
                                count += 1
                                di[j, _COUNT] = count
                                di[j, _SPAN_LOW] = min(di[j, _SPAN_LOW], marked)
                                di[j, _SPAN_HIGH] = max(di[j, _SPAN_HIGH], marked + 1)
                            if p.replacing:
                                ef[j, marked] = 1.0
                            else:
                                ef[j, marked] += 1.0
                        if _short_span(di, j):
                            faded = ef[j, di[j, _SPAN_LOW] : di[j, _SPAN_HIGH]]
                            for i in range(faded.shape[0]):
                                faded[i] *= discount
                        else:
                            for k in range(_LISTED, _LISTED + count):
                                ef[j, di[j, k]] *= discount
                        if p.replacing:
                            ef[j, s * N_ACTIONS + a] = 0.0
                    di[j, _PAIR_S] = s
                    di[j, _PAIR_A] = a
                    di[j, _HAS_PAIR] = 1
                    for field in range(_HAS, _WEIGHT + 1):  # _reset_step (a slice view costs)
                        acc[j, field] = 0.0
                if noisy:
                    if simultaneous:
                        chosen[j] = a  # it slips when performed, once all have chosen
                    else:
                        a = slip_action(rng, a, p.action_noise, N_ACTIONS)
                turns[j] = ROTATIONS[a]
                if lazy:
                    offset += turns[j]
                    if offset < 0 or offset >= p.turn:
                        offset %= p.turn
                elif not simultaneous:
                    rotate(headings, j, turns[j], p.turn)
            if simultaneous:
                if noisy:  # each performs in chain order, and may slip
                    for j in range(n_acting):
                        turns[j] = ROTATIONS[slip_action(rng, chosen[j], p.action_noise, N_ACTIONS)]
                # rotate_all written out over its scalar step: as an inlined function with
                # array arguments and a loop it cost an atomic incref and decref per step
                # (perf: twice the atomics of the engine before, for local-joint).
                offset = 0
                for k in range(1, n_segments):
                    headings[k], offset = turn_link(headings[k], offset, turns[k - 1], p.turn)
            elif lazy:
                for k in range(1, n_segments):
                    heading = headings[k] + turns[k - 1]
                    if heading < 0 or heading >= p.turn:
                        heading %= p.turn
                    headings[k] = heading
        pending = False  # delivered at the decisions just made
        # MultiJointRobot._keep_torque_budget: over the budget, every turn fails.
        over = budgeted and over_torque_budget(turns, p.torque_budget)
        if over:
            headings[:] = start_pose
        if turns[0] != 0 and not over:
            root_rotation += abs(turns[0]) * STEP_DEGREES
        tip_x, tip_y = tip_position(headings, p.base_x, p.base_y, p.segment_length, cos_t, sin_t)
        distance = point_distance(tip_x, tip_y, center_x, center_y)
        column, row = cell_of(tip_x, tip_y, p.cell_size)
        reached = column == target_c and row == target_r
        reward = step_reward(p.reward, reward_params, previous_distance, distance, reached)
        if budgeted:
            reward = torque_penalised(reward, over, p.torque_penalty)
        # bootstrap="next-decision": the environment's feedback waits for the next step's
        # decisions unless the episode ends after this step.
        defer = next_decision and not (reached or steps + 1 >= p.max_episode_steps)
        if not learns:
            error = math.nan  # the "random" algorithm: no feedback, no RTD error
            guarded = 0
        elif joint and defer:  # activation.feed_back of the joint learner, deferring
            error = deferred_total
            guarded = 0
            pending = True
            pending_share = reward
            deferred_total = 0.0
        elif joint:
            after = (pair[0], pair[1])  # not read if reached
            if not reached:
                if by_link:
                    after = _joint_key(p, headings)
                else:
                    after = _joint_key_at(p, headings, cos_t, sin_t, center_x, center_y)
            error, guarded = _joint_learn(
                p, after, reached, reward, rows, traces, pair, acc, n_joint, alpha, epsilon,
                parameters,
            )  # fmt: skip
            if next_decision:  # the deliveries of this step's act come first
                error = deferred_total + error
                deferred_total = 0.0
        else:
            # activation.feed_back(reward, reached) along the chain (_feed_back).
            share = reward / p.n_environment if p.split_reward else reward
            total = 0.0
            if next_decision:  # the deliveries of this step's act come first
                total = deferred_total
                deferred_total = 0.0
            error, guarded = _feed_back(
                rng, p, by_link, extended, distributed, n_acting, reward, share, reached, defer,
                total, headings, turns, q, qf, ef, di, acc, temps, stored, targets, without, order,
                hears, start, senders, receivers, edge_weights, previous_distance, center_x,
                center_y, target_c, target_r, cos_t, sin_t, reward_params, alpha, epsilon,
                parameters,
            )  # fmt: skip
            if defer:
                pending = True
                pending_share = share
        error_sum += error
        guard_steps += guarded
        steps += 1
        final_distance = distance
        path_length += point_distance(previous_x, previous_y, tip_x, tip_y)
        trail_x[n_pushed % p.window] = tip_x
        trail_y[n_pushed % p.window] = tip_y
        n_pushed += 1
        if reached or steps >= p.max_episode_steps:
            break
    return (
        steps, reached, guard_steps, error_sum, final_distance, path_length, root_rotation,
        n_pushed, start_x, start_y, tip_x, tip_y,
    )  # fmt: skip


def _feed_back(
    rng, p, by_link, extended, distributed, n_acting, reward, share, reached, defer, total,
    headings, turns, q, qf, ef, di, acc, temps, stored, targets, without, order, hears, start,
    senders, receivers, edge_weights, previous_distance, center_x, center_y, target_c, target_r,
    cos_t, sin_t, reward_params, alpha, epsilon, parameters,
):  # fmt: skip
    """``activation.feed_back(reward, reached)`` of the dense learners, along the schedule.

    Terminal→root, each learner hears the environment (if no learner downstream feeds it
    back; ``share`` of the reward), learns (``TDLearner.learn`` with both guards) and sends
    feedback(reward) upstream. Spliced into ``_episode``. ``total`` is the step's errors so far
    (the deferred deliveries'). Returns (the step's mean error, guarded learners).
    """
    sent = 0.0 if p.terminal_feedback else reward  # what messages upstream carry
    guarded_steps = 0
    for k in range(order.shape[0]):
        j = order[k]
        # Deferring, a learner that hears only the environment learns nothing here
        # (weight 0: error 0, which adds nothing to total).
        if hears[j] and not defer:
            # environment_feedback(share, reached), weight influence_decay ** 0;
            # with every_agent after the messages from downstream (sent below)
            next_value = 0.0
            after = 0
            if not reached:
                if by_link:
                    after = link_orientation(headings, j)
                else:
                    after = _state_at(
                        p, headings, j, cos_t, sin_t, center_x, center_y,
                        turns[j - 1] if j > 0 else 0,
                    )  # fmt: skip
                next_value = _dense_next(p, q, j, after, epsilon)
            i = j
            carried = share
            weight = 1.0
            rate = alpha
            if extended:  # the cooperative rules' part: what j hears, its rate
                if p.credit:  # DifferenceRewardSegment.receive
                    carried = share - _reward_without(
                        p, j, headings, turns, without, previous_distance, center_x, center_y,
                        target_c, target_r, cos_t, sin_t, reward_params,
                    )  # fmt: skip
                _hold_value(q, di, acc, i)
                carried, rate = _cooperative_feedback(
                    rng, p, j, reached, carried, next_value, acc, headings, turns, without, temps,
                    targets, after, previous_distance, center_x, center_y, target_c, target_r,
                    cos_t, sin_t, reward_params, di[j, _PAIR_S], di[j, _PAIR_A], alpha,
                )  # fmt: skip
            _deliver(p, q, di, acc, i, carried, next_value, weight, rate, parameters)
        # TDLearner.learn
        error = 0.0
        guarded = False
        if distributed and acc[j, _WEIGHT] != 0.0:
            error = _distributed_learn(q, stored, targets, di, acc, j)
        elif acc[j, _WEIGHT] != 0.0:
            error, guarded = _dense_learn(q, qf, ef, di, acc, j)
        guarded_steps += guarded
        total += error
        # feedback(sent) along the schedule: the learners upstream, nearest first, then
        # a module's message to the modules upstream (activation.Schedule).
        sender = -1
        for e in range(start[k], start[k + 1]):
            if senders[e] != sender:
                sender = senders[e]
                s = di[sender, _PAIR_S]
                if p.sarsa_style:
                    next_value = q[sender, s, di[sender, _PAIR_A]]
                else:
                    next_value = q[sender, s, 0]
                    for b in range(1, N_ACTIONS):
                        if q[sender, s, b] > next_value:
                            next_value = q[sender, s, b]
            i = receivers[e]
            carried = sent
            if extended and p.credit:
                carried = sent - _reward_without(
                    p, i, headings, turns, without, previous_distance, center_x, center_y,
                    target_c, target_r, cos_t, sin_t, reward_params,
                )  # fmt: skip
            weight = edge_weights[e]
            rate = alpha
            _deliver(p, q, di, acc, i, carried, next_value, weight, rate, parameters)
    return total / n_acting, guarded_steps


#: The code that splices the loop, which a kernel's cache must follow too.
_SPLICER = inspect.getmodule(splice)
#: The compiled kernels by plan (None: the general kernel) and step size, made on first use.
_KERNELS: dict[tuple[Plan | None, Any], Any] = {}
#: _run with its pieces spliced in (mesa_rtd.compiled.splice), made on first use.
_SPLICED: dict[str, Any] = {}


def _kernel(plan: Plan | None, step_size: Any = kernels.alpha_rate) -> Any:
    """:func:`_run` compiled for ``plan``'s flags (or any, ``None``) and a rule's step size.

    A copy of ``_run`` with its pieces spliced in, over globals in which ``_PLAN`` is the plan
    and ``_receive`` takes the rule's step size compiled (:attr:`mesa_rtd.rules.Rule.step_size`, a
    user's plain function as well as a kernel of :mod:`mesa_rtd.kernels`): numba freezes
    globals as constants and drops the branches they decide. numba keys its disk cache by a
    function's qualified name, not its globals, so each copy has a name of its own; a user's
    step size is cached in a folder named after its code as well, since numba would not see it
    change.
    """
    kernel = _KERNELS.get((plan, step_size))
    if kernel is None:
        replace: dict[str, Any] = {
            "_FIXED": plan is not None,
            "_PLAN": _PLAN if plan is None else plan,
        }
        folder = _CACHE_DIR
        suffix = "" if plan is None else "_" + "".join("01"[flag] for flag in plan)
        if step_size is not kernels.alpha_rate:
            suffix += "_" + step_size.__name__
            if getattr(kernels, step_size.__name__, None) is not step_size:  # a user's
                sources = (physics, kernels, tables, parts, _SPLICER, step_size)
                folder = cache_folder("engine-rule", *sources)
            own = {**_message_py.__globals__, "_STEP_SIZE": compile_function(step_size)}
            replace["_receive"] = njit(inline="always")(rebound(_message_py, own))
        run = _SPLICED.get("_run")
        if run is None:
            pieces = (_episode, _finish_episode, _feed_back, _joint_act, _joint_learn)
            pieces += (_dense_next, _hold_value, _deliver, _dense_learn)
            run = _SPLICED["_run"] = splice(_run, pieces)
        copy = rebound(run, {**run.__globals__, **replace}, "_run" + suffix)
        kernel = _KERNELS[plan, step_size] = cached(folder)(copy)
    return kernel


def _plan(p: Params) -> Plan | None:
    """The specialised kernel's plan for a run: today's defaults, one per wiring, else None.

    Link-orientation states, no action noise, no schedule, the paper's environment feedback
    and learning get kernels of their own, one per wiring (joint, sequential, simultaneous);
    every other run (the cooperative rules and difference rewards too) takes the general
    kernel, so at most four are compiled.
    """
    scheduled = p.epsilon_decay != 1.0 or p.alpha_decay != 1.0
    # A rule's own step size (hysteretic-q's, a user's) takes the general kernel as well.
    extended = p.update != _PLAIN or p.difference or p.credit or not p.plain_step
    if (
        p.encoder == physics.LINK_ORIENTATION
        and p.action_noise == 0.0
        and p.learns
        and not scheduled
        and not p.every_agent
        and not extended
        and not p.next_decision
        and not p.modular  # modular chains take the general kernel
        and p.torque_budget == 0
    ):
        return Plan(bool(p.joint), bool(p.simultaneous), True, False, True, False)
    return None


def check_supported(**model_params: Any) -> None:
    """Check, without running, that the engine can run these parameters.

    Raises:
        ValueError: For a parameter the model refuses, or one the engine does not implement.
    """
    _check_supported(model_params, MultiJointRobot(rng=0, **model_params))


def run_compiled(rng: int, **model_params: Any) -> EngineResult:
    """Run a whole training run of the arm compiled: the model's rows and Q-tables exactly.

    Args:
        rng: The integer seed, as ``MultiJointRobot(rng=seed)`` takes it (a numpy integer is
            taken as the same int).
        **model_params: Any parameters of :class:`~mesa_rtd_models.mjr.model.MultiJointRobot`;
            they are checked by building the model once (without running it).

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
    p = _params(model)
    generator = np.random.default_rng(seed)
    run = _kernel(_plan(p), _rule(model).step_size)
    status, n_episodes, ints, floats, q, rows = run(generator, p, *_tables(model))
    if status == 1:
        raise RuntimeError("could not draw a random target away from the start cell")
    if status:
        raise RuntimeError("could not draw a random start pose outside the target cell")
    n_acting = model.n_segments - 1
    tables_: list[Any] = (
        [_joint_table(rows, n_acting, p.n_states, p.states_per_word)]
        if p.joint
        else [table.copy() for table in q]
    )
    episodes = _episodes(ints[:n_episodes], floats[:n_episodes])
    return EngineResult(episodes, tables_, generator.bit_generator.state)


def evaluate_compiled(
    tables: Sequence[Any],
    targets: Sequence[Sequence[int]] | None = None,
    episodes: int = 20,
    **model_params: Any,
) -> pd.DataFrame:
    """:meth:`~mesa_rtd_models.mjr.model.MultiJointRobot.evaluate`, compiled.

    Greedy episodes from ``tables`` (a run's final Q-tables,
    :attr:`~mesa_rtd_models.mjr.engine_setup.EngineResult.tables`) on
    the ``targets`` cells: the frame the Mesa model's ``evaluate(targets, episodes)`` returns
    when its learners hold those tables, exactly (the same draws from the same generator,
    seeded from :data:`~mesa_rtd_models.mjr.evaluation.EVALUATION_SEED`). It is the training
    kernel with nothing learning: ε = 0 (``random`` keeps acting at random), each episode from
    the initial pose, episode k aiming at ``targets[k % len(targets)]``, action noise and the
    torque budget as in training.

    Args:
        tables: One ``(n_states, 3)`` array per learner, root first, or one
            :class:`~mesa_rtd_models.mjr.engine_setup.JointTable` for ``jal`` (``random``'s are
            not read, but checked).
        targets: As ``evaluate`` takes them (``None``: its seeded draw of ``episodes`` cells).
        episodes: How many episodes (≥ 1).
        **model_params: The parameters the tables were trained with.

    Returns:
        One row per episode: ``target``, ``Steps`` (int) and ``Success`` (bool).

    Raises:
        ValueError: Naming the parameter, for a value the model or ``evaluate`` refuses, for
            ``tables`` that do not fit, and for ``algorithm="distributed-q"`` (its greedy
            action is the stored policy, which the tables do not hold).
    """
    episodes = check_int("episodes", episodes, low=1, high=MAX_INT64)
    # The training's seed, if given, changes nothing here: evaluate draws from its own generator.
    model = MultiJointRobot(**{"rng": 0} | model_params)
    _check_supported(model_params, model)
    p = _params(model)
    if p.update == _DISTRIBUTED:
        raise ValueError(
            f"algorithm={model.algorithm!r}: its greedy action is the stored policy, which "
            "the tables do not hold; evaluate the Mesa model"
        )
    cells = model._evaluation_targets(targets, episodes)
    initial_q, initial_rows = _initial_tables(model, tables)
    p = p._replace(
        learns=False,
        epsilon=0.0 if model.learns else p.epsilon,
        random_target=False,
        random_pose=False,
        cycle_targets=True,
        max_episodes=episodes,
        use_limit=False,
    )
    arrays = _tables(model)._replace(
        target_cells=np.array(cells, np.int64).reshape(-1, 2),
        initial_q=initial_q,
        initial_rows=initial_rows,
    )
    run = _kernel(None, _rule(model).step_size)
    generator = np.random.default_rng([EVALUATION_SEED, 1])
    _, n_episodes, ints, floats, _, _ = run(generator, p, *arrays)
    rows = _episodes(ints[:n_episodes], floats[:n_episodes])
    frame = pd.DataFrame(
        {
            "target": [cells[k % len(cells)] for k in range(n_episodes)],
            "Steps": rows["Steps"].to_numpy(np.int64),
            "Success": rows["Success"].to_numpy(bool),
        }
    )
    return frame
