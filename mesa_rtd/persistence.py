"""Saving and loading learners: a safe file format for trained policies.

Holds :func:`save_learners` and :func:`load_learners`. A policy file is one ``.npz`` archive
read with ``allow_pickle=False``: plain numeric arrays for each learner's action values and
eligibility traces, and a JSON document (stored as bytes) with the format version, the package
version, each learner's rule and parameters, and whatever the caller adds (model parameters, the
influence graph). Nothing in it is executed on load.

Saving is atomic: the archive is written under a temporary name in the target folder and then
renamed over the target, so a crash mid-save leaves any older file intact.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mesa_rtd import __version__
from mesa_rtd.td import TDLearner
from mesa_rtd.values import DenseQTable, SparseQTable

FORMAT = "mesa-rtd-policy"
FORMAT_VERSION = 1


_LEARNER_KEYS = {"class", "store", "n_actions", "initial_value", "current"}


class PolicyFileError(ValueError):
    """A policy file that cannot be used: unreadable, of another version, or for another model."""


def _learner_state(learner: TDLearner) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    values = learner.values
    info: dict[str, Any] = {
        "rule": type(learner).name,
        "class": f"{type(learner).__module__}.{type(learner).__qualname__}",
        "alpha": learner.alpha,
        "gamma": learner.gamma,
        "trace_decay": learner.trace_decay,
        "traces": learner.traces,
        "trace_cutoff": learner.trace_cutoff,
        "n_actions": values.n_actions,
        "initial_value": values.initial_value,
    }
    arrays: dict[str, np.ndarray] = {}
    traces = learner.eligibility
    if isinstance(values, DenseQTable):
        info["store"] = "dense"
        arrays["values"] = values.array
        trace_array = np.zeros_like(values.array)
        for (state, action), e in traces.items():
            trace_array[state, action] = e
        arrays["traces"] = trace_array
    elif isinstance(values, SparseQTable):
        info["store"] = "sparse"
        entries = list(values.items())
        info["state_width"] = width = _state_width([s for s, _, _ in entries] + list(traces))
        arrays["value_states"] = _states_array([s for s, _, _ in entries], width)
        arrays["value_actions"] = np.array([a for _, a, _ in entries], dtype=np.int64)
        arrays["value_values"] = np.array([v for _, _, v in entries], dtype=float)
        keys = list(traces)
        arrays["trace_states"] = _states_array([s for s, _ in keys], width)
        arrays["trace_actions"] = np.array([a for _, a in keys], dtype=np.int64)
        arrays["trace_values"] = np.array([traces[k] for k in keys], dtype=float)
    else:
        raise TypeError(f"cannot save a learner whose values are a {type(values).__name__}")
    info["current"] = (
        None
        if learner.state is None
        else {"state": _jsonable(learner.state), "action": learner.action, "greedy": learner.greedy}
    )
    return info, arrays


def _state_width(states: Sequence[Any]) -> int:
    widths = {len(s) if isinstance(s, tuple) else 0 for s in states}
    if len(widths) > 1:
        raise TypeError("sparse states must all be integers or tuples of one length")
    return widths.pop() if widths else 0


def _states_array(states: Sequence[Any], width: int) -> np.ndarray:
    if width == 0:
        return np.array(states, dtype=np.int64).reshape(len(states))
    return np.array(states, dtype=np.int64).reshape(len(states), width)


def _jsonable(state: Any) -> Any:
    return list(state) if isinstance(state, tuple) else int(state)


def _state_from_json(state: Any) -> Any:
    return tuple(state) if isinstance(state, list) else state


def save_learners(
    path: str | os.PathLike, learners: Sequence[TDLearner], metadata: dict[str, Any]
) -> Path:
    """Write ``learners`` and ``metadata`` to ``path`` atomically.

    Args:
        path: Target file (``.npz`` is appended if missing).
        learners: The learners, in a fixed order the loader relies on.
        metadata: JSON-ready facts about the owner (model class, parameters, graph).

    Returns:
        The path written.
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz")
    document = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "mesa_rtd": __version__,
        "metadata": metadata,
        "learners": [],
    }
    arrays: dict[str, np.ndarray] = {}
    for index, learner in enumerate(learners):
        info, learner_arrays = _learner_state(learner)
        document["learners"].append(info)
        arrays.update({f"learner{index}/{name}": a for name, a in learner_arrays.items()})
    arrays["document"] = np.frombuffer(json.dumps(document).encode(), dtype=np.uint8)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as stream:
            np.savez_compressed(stream, **arrays)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def read_document(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a policy file's JSON document and arrays, checking format and version.

    Raises:
        PolicyFileError: If the file is missing, truncated, corrupted or of another format.
    """
    path = Path(path)
    if not path.is_file():
        raise PolicyFileError(f"policy file {path} does not exist")
    try:
        archive = np.load(path, allow_pickle=False)
        if not isinstance(archive, np.lib.npyio.NpzFile):
            raise PolicyFileError(f"policy file {path} is not an .npz archive")
        with archive:
            arrays = {name: archive[name] for name in archive.files}
        document = json.loads(arrays.pop("document").tobytes().decode())
    except (zipfile.BadZipFile, OSError, EOFError, KeyError, UnicodeDecodeError) as error:
        raise PolicyFileError(
            f"policy file {path} is truncated or corrupted ({type(error).__name__}: {error})"
        ) from None
    except ValueError as error:
        raise PolicyFileError(f"policy file {path} is not a mesa-rtd policy ({error})") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise PolicyFileError(f"policy file {path} is not a mesa-rtd policy file")
    version = document.get("format_version")
    if version != FORMAT_VERSION:
        raise PolicyFileError(
            f"policy file {path} has format version {version!r}; this mesa-rtd "
            f"({__version__}) reads version {FORMAT_VERSION}"
        )
    learners = document.get("learners")
    if (
        not isinstance(document.get("metadata"), dict)
        or not isinstance(learners, list)
        or not all(isinstance(info, dict) and set(info) >= _LEARNER_KEYS for info in learners)
    ):
        raise PolicyFileError(f"policy file {path} is damaged: its description is incomplete")
    return document, arrays


def load_learners(path: str | os.PathLike, learners: Sequence[TDLearner]) -> dict[str, Any]:
    """Restore ``learners`` (values, traces, current pair) from a policy file.

    The learners must be of the same rules, stores and shapes as those saved; nothing is
    changed unless every learner matches.

    Returns:
        The metadata saved with them.

    Raises:
        PolicyFileError: If the file cannot be read or does not match ``learners``.
    """
    return restore_learners(*read_document(path), learners, path)


def restore_learners(
    document: dict[str, Any],
    arrays: dict[str, np.ndarray],
    learners: Sequence[TDLearner],
    path: str | os.PathLike = "(in memory)",
) -> dict[str, Any]:
    """Restore ``learners`` from what :func:`read_document` read; see :func:`load_learners`."""
    saved = document["learners"]
    if len(saved) != len(learners):
        raise PolicyFileError(
            f"policy file {path} holds {len(saved)} learners; this model has {len(learners)}"
        )
    restored = []
    for index, (info, learner) in enumerate(zip(saved, learners, strict=True)):
        where = f"policy file {path}, learner {index}"
        mine = f"{type(learner).__module__}.{type(learner).__qualname__}"
        if info["class"] != mine:
            raise PolicyFileError(
                f"{where}: saved from a {info['class']}, this learner is a {mine}"
            )
        if info["n_actions"] != learner.values.n_actions:
            raise PolicyFileError(
                f"{where}: saved with {info['n_actions']} actions, this learner has "
                f"{learner.values.n_actions}"
            )
        try:
            restored.append(_restore(info, arrays, f"learner{index}/", learner))
        except (KeyError, ValueError, TypeError, AttributeError, IndexError) as error:
            raise PolicyFileError(f"{where}: {error}") from None
    # Only now that every learner matched is anything changed.
    for learner, state in zip(learners, restored, strict=True):
        learner.restore(*state)
    return document["metadata"]


def _restore(
    info: dict[str, Any], arrays: dict[str, np.ndarray], prefix: str, learner: TDLearner
) -> tuple[Any, dict[tuple[Any, int], float], tuple[Any, int, bool] | None]:
    for name, value in arrays.items():
        if not name.startswith(prefix):
            continue
        if value.dtype.kind not in "fiu":
            raise ValueError(f"{name} holds {value.dtype} numbers, not real ones")
        if not np.isfinite(value).all():
            raise ValueError(f"{name} holds non-finite numbers")
    store = info["store"]
    if store == "dense":
        if not isinstance(learner.values, DenseQTable):
            raise ValueError("saved with a dense table, this learner has a sparse one")
        array, trace_array = arrays[prefix + "values"], arrays[prefix + "traces"]
        if array.shape != learner.values.array.shape or trace_array.shape != array.shape:
            raise ValueError(
                f"saved table has shape {array.shape}, this learner's is "
                f"{learner.values.array.shape}"
            )
        values = DenseQTable(*array.shape, initial_value=info["initial_value"])
        values.array[:] = array
        states, actions = np.nonzero(trace_array)
        eligibility = {
            (s, a): float(trace_array[s, a])
            for s, a in zip(states.tolist(), actions.tolist(), strict=True)
        }
    elif store == "sparse":
        if not isinstance(learner.values, SparseQTable):
            raise ValueError("saved with a sparse table, this learner has a dense one")
        n_actions = info["n_actions"]
        for name in ("value_actions", "trace_actions"):
            actions = arrays[prefix + name]
            if actions.size and (actions.min() < 0 or actions.max() >= n_actions):
                raise ValueError(f"{name} holds actions outside [0, {n_actions})")
        values = SparseQTable(info["n_actions"], initial_value=info["initial_value"])
        for state, action, value in zip(
            _states(arrays[prefix + "value_states"]),
            arrays[prefix + "value_actions"].tolist(),
            arrays[prefix + "value_values"].tolist(),
            strict=True,
        ):
            values.set(state, action, value)
        eligibility = dict(
            zip(
                zip(
                    _states(arrays[prefix + "trace_states"]),
                    arrays[prefix + "trace_actions"].tolist(),
                    strict=True,
                ),
                arrays[prefix + "trace_values"].tolist(),
                strict=True,
            )
        )
    else:
        raise ValueError(f"unknown store {store!r}")
    current = info["current"]
    if current is not None:
        current = (_state_from_json(current["state"]), current["action"], current["greedy"])
        if not (isinstance(current[1], int) and 0 <= current[1] < info["n_actions"]):
            raise ValueError(f"the current action {current[1]!r} is out of range")
    return values, eligibility, current


def _states(array: np.ndarray) -> list[Any]:
    if array.ndim == 1:
        return array.tolist()
    return [tuple(row) for row in array.tolist()]
