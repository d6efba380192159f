"""The action-value tables' queries and traces, compiled: the mirrors of :mod:`mesa_rtd.values`.

:func:`dense_mean` is :meth:`~mesa_rtd.DenseQTable.mean` (CPython's compensated ``sum()`` of a
row); the ``sparse_*`` functions are :class:`~mesa_rtd.SparseQTable` and its traces over a numba
typed dict ``{state key: {action: value}}`` and one ``{(key words…, action): trace}``, keys of
two int64 words. The order of entries is the Python dicts' insertion order, kept.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.typed import Dict

from mesa_rtd import kernels
from mesa_rtd.compiled import RULE_KERNELS, cache_folder, cached

# Cached beside the sources they inline: numba would stamp them with this file's alone.
_CACHE = cache_folder("tables", kernels, __file__)

clamp = RULE_KERNELS.clamp
neumaier_add = RULE_KERNELS.neumaier_add
neumaier_end = RULE_KERNELS.neumaier_end

#: The key of a joint state (two int64 words), a row {action: value}, a trace's key.
JOINT_KEY = types.UniTuple(types.int64, 2)
JOINT_ROW = types.DictType(types.int64, types.float64)
TRACE_KEY = types.UniTuple(types.int64, 3)


@cached(_CACHE, inline="always")
def dense_mean(values):
    """``sum(values) / len(values)`` of a non-empty float array, with CPython's ``sum()``.

    The mirror of :meth:`mesa_rtd.DenseQTable.mean` (which sums a row with the builtin): the
    one place the kernels follow CPython's compensated summation rather than a plain loop.
    """
    total = 0.0 + values[0]  # sum() starts from the int 0
    compensation = 0.0
    for i in range(1, values.shape[0]):
        total, compensation = neumaier_add(total, compensation, values[i])
    return neumaier_end(total, compensation) / values.shape[0]


@cached(_CACHE)
def sparse_get(rows, key, a):
    """``SparseQTable.get`` (unwritten pairs are 0.0)."""
    if key in rows:
        return rows[key].get(a, 0.0)
    return 0.0


@cached(_CACHE)
def sparse_best(rows, key, n_actions):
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


@cached(_CACHE)
def sparse_mean(rows, key, n_actions):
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
            total, compensation = neumaier_add(total, compensation, v)
    total = neumaier_end(total, compensation)
    return (total + (n_actions - len(row)) * 0.0) / n_actions


@cached(_CACHE)
def sparse_greedy(rng, rows, key, n_actions):
    """``SparseQTable.greedy_action``: ties in ascending action order, one draw if several."""
    if key not in rows:
        return rng.integers(0, n_actions) if n_actions > 1 else 0
    row = rows[key]
    best = sparse_best(rows, key, n_actions)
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


@cached(_CACHE)
def sparse_add(rows, key, a, amount):
    """``SparseQTable.add``: a new state's row and a new action are appended in order."""
    if key not in rows:
        rows[key] = Dict.empty(types.int64, types.float64)
    row = rows[key]
    row[a] = row.get(a, 0.0) + amount


@cached(_CACHE)
def sparse_start(key, a, discount, previous, has_previous, replacing, cutoff, traces):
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


@cached(_CACHE)
def sparse_apply(rows, traces, trace_step, low, high):
    """``SparseTraces.apply``: Q(s, a) += step · e(s, a) in trace order, kept in [low, high].

    The model widens the range to the table's own values first; a table the learner alone
    wrote lies inside it already, so here that is a no-op.
    """
    stopped = False
    for k, e in traces.items():
        key = (k[0], k[1])
        value, hit = clamp(sparse_get(rows, key, k[2]) + trace_step * e, low, high)
        stopped |= hit
        if key not in rows:
            rows[key] = Dict.empty(types.int64, types.float64)
        rows[key][k[2]] = value
    return stopped


@cached(_CACHE)
def sparse_entries(rows):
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


@cached(_CACHE)
def sparse_rows(words, actions, values):
    """A joint table holding :func:`sparse_entries`' entries, written in their order."""
    rows = Dict.empty(JOINT_KEY, JOINT_ROW)
    for i in range(actions.shape[0]):
        key = (words[i, 0], words[i, 1])
        if key not in rows:
            rows[key] = Dict.empty(types.int64, types.float64)
        rows[key][actions[i]] = values[i]
    return rows


# ------------------------------------------------- deferred environment feedback (next-decision)
# bootstrap="next-decision" delivers a step's environment feedback in the next step's act, just
# before the learner chooses. These two helpers are that delivery and TDLearner.learn, for the
# general kernel only: the same learn arithmetic as the feed-back loop's, which stays written
# inline there (its comment says why: array arguments of a helper called every step cost
