"""Tables, figures and REPRODUCTION.md from a saved sweep.

Holds :func:`write_report`, which ``mesa-rtd report`` and ``mesa-rtd compare`` call,
:func:`read_sweep`, which reads a sweep folder and checks it before any analysis, and
:func:`markdown_table`.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import numbers
import os
import re
import shlex
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa

from mesa_rtd.wirings import ALGORITHMS
from mesa_rtd_batch import analysis, long_arms, sections, variants
from mesa_rtd_batch.figures import make_figures, save_figures
from mesa_rtd_batch.model_report import write_model_report
from mesa_rtd_batch.protocol import DEFAULT_MODEL
from mesa_rtd_batch.store import RESULT_FILES, _make_folders, _reason, _remove_folders
from mesa_rtd_batch.sweep import _plugin_names, load_plugins

_VERDICT_MARK = {
    "reproduced": "✅ reproduced",
    "partly": "🟡 partly",
    "not reproduced": "❌ not reproduced",
    "inconclusive": "❔ inconclusive",
    "not tested": "– not tested",
}

#: Columns of a sweep's rows that the analysis reads, by kind. Models may record more columns
#: (a new episode reporter, say); only these are required.
_IDENTITY_COLUMNS = ("run", "algorithm", "n_segments", "seed")
_NUMBER_COLUMNS = ("Episode", "Steps", "MeanRTDError", "PathLength", "StraightDistance")
_NUMBER_COLUMNS += ("RootRotation",)
_FLAG_COLUMNS = ("Success", "Deadlock")
#: Algorithms that learn nothing (``random``): their MeanRTDError is NaN, no error being measured.
_NOT_LEARNING = tuple(name for name, spec in ALGORITHMS.items() if not spec.wiring.learns)
#: Keys of sweep.json's "sweep" and the JSON type each must have.
_SWEEP_KEYS = {
    "algorithms": list,
    "n_segments": list,
    "seeds": list,
    "episodes": int,
    "parameters": dict,
}
#: Keys a finished sweep adds to sweep.json, which REPRODUCTION.md quotes.
_FINAL_KEYS = {
    "runs": int,
    "rows": int,
    "wall_seconds": numbers.Real,
    "mesa_rtd": str,
    "mesa": str,
}


def markdown_table(frame: pd.DataFrame) -> str:
    """A GitHub-flavoured Markdown table of ``frame``."""
    header = "| " + " | ".join(map(str, frame.columns)) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    rows = ["| " + " | ".join(map(_cell, row)) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *rows])


def _cell(value: Any) -> str:
    # A parameter swept over None comes back from Parquet as NaN: show what the sweep was given.
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "None"
    return str(value)


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


def _is_type(value: Any, kind: type) -> bool:
    # JSON's true/false are Python bools, which are ints too: a count must not be a bool.
    return isinstance(value, kind) and not isinstance(value, bool)


def _comparable(value: Any) -> Any:
    """A value as sweep.json and Parquet both hold it, to compare the two.

    None for None and NaN, floats for numbers (an int parameter comes back from Parquet as a
    float beside a None), the text itself or its JSON for anything else.
    """
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if value is None or (isinstance(value, numbers.Real) and math.isnan(value)):
        return None
    if isinstance(value, numbers.Real):
        return float(value)
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True, default=str)


def _shown(values: Any) -> str:
    shown = sorted({_cell(v.item() if isinstance(v, np.generic) else v) for v in values})
    text = ", ".join(shown)
    return f"[{text[:200]}…]" if len(text) > 200 else f"[{text}]"


def read_sweep(
    data: Path, *, reproduction: bool = False, plugins: Sequence[str] = ()
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """Read a sweep folder's ``results.parquet`` and ``sweep.json``, and check them together.

    A sweep folder is data: the plugins its ``sweep.json`` lists are imported only when the
    user names them (``plugins``), never of themselves, and neither the folder nor the working
    directory is put on the import path for them.

    Args:
        data: A sweep's output folder.
        reproduction: Also require the keys a finished sweep writes, which REPRODUCTION.md
            quotes.
        plugins: Modules to import (``mesa-rtd report --plugin``); they must include every
            plugin the sweep used, whose rules the report reads from the registry.

    Returns:
        The rows and the contents of ``sweep.json``.

    Raises:
        ValueError: Naming the file and what is wrong with it: missing or unreadable, not
            Parquet or not JSON, missing columns or keys, or the two files describe different
            sweeps.
    """
    data = Path(data)
    table, described = data / "results.parquet", data / "sweep.json"
    if not table.is_file():
        raise ValueError(f"{data} holds no results.parquet: is it the --out of a finished sweep?")
    if not described.is_file():
        raise ValueError(f"{data} holds no sweep.json: is it the --out of a finished sweep?")
    try:
        frame = pd.read_parquet(table)
    except (OSError, ValueError, NotImplementedError, pa.ArrowException) as error:
        raise ValueError(f"{table}: cannot read it as Parquet ({_one_line(error)})") from None
    try:
        meta = json.loads(described.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as error:
        raise ValueError(f"{described}: cannot read it as JSON ({_one_line(error)})") from None
    _check_meta(meta, described, reproduction=reproduction)
    _check_frame(frame, meta, table, described)
    used = meta["sweep"].get("plugins", [])
    if not isinstance(used, list) or not all(isinstance(name, str) for name in used):
        raise ValueError(f"{described}: sweep.plugins must be a list of module names")
    plugins = _plugin_names(plugins)
    unnamed = [name for name in used if name not in plugins]
    if unnamed:
        flags = " ".join(f"--plugin {name}" for name in unnamed)
        raise ValueError(
            f"{described}: the sweep used the plugins {', '.join(used)}, which the report "
            f"imports only when named (a data folder's code is never run of itself): add "
            f"{flags} if you trust them (found on sys.path: install them, or set PYTHONPATH)"
        )
    # Its rules' wirings (who sends messages, who splits the reward) are read from the registry.
    load_plugins(plugins, working_directory=False)
    return frame, meta


def _check_meta(meta: Any, path: Path, *, reproduction: bool) -> None:
    sweep = meta.get("sweep") if isinstance(meta, dict) else None
    if not isinstance(sweep, dict):
        raise ValueError(f'{path} holds no sweep description (a "sweep" object)')
    missing = [key for key in _SWEEP_KEYS if key not in sweep]
    if missing:
        raise ValueError(f"{path}: the sweep lacks the keys {', '.join(missing)}")
    for key, kind in _SWEEP_KEYS.items():
        if not _is_type(sweep[key], kind):
            raise ValueError(f"{path}: sweep.{key} must be a {kind.__name__}, got {sweep[key]!r}")
    for key in ("algorithms", "n_segments", "seeds"):
        if not sweep[key]:
            raise ValueError(f"{path}: sweep.{key} is empty")
    for name, values in sweep["parameters"].items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"{path}: sweep.parameters.{name} must be a non-empty list")
    grids = sweep.get("grids", [])
    if not isinstance(grids, list) or not all(
        isinstance(grid, dict)
        and all(isinstance(grid.get(key, []), list) for key in ("algorithms", "n_segments"))
        and isinstance(grid.get("parameters", {}), dict)
        and all(
            name in sweep["parameters"] and isinstance(values, list) and values
            for name, values in grid.get("parameters", {}).items()
        )
        for grid in grids
    ):
        raise ValueError(f"{path}: sweep.grids must be a list of grids of the sweep's keys")
    if reproduction:
        missing = [key for key in _FINAL_KEYS if key not in meta]
        if missing:
            raise ValueError(
                f"{path} lacks {', '.join(missing)}, which --reproduction needs: the sweep "
                "did not finish (finish it with mesa-rtd sweep --resume)"
            )
    for key, kind in _FINAL_KEYS.items():
        if key in meta and not _is_type(meta[key], kind):
            raise ValueError(f"{path}: {key} must be a {kind.__name__}, got {meta[key]!r}")
    if not isinstance(meta.get("ran_on", ""), str):
        raise ValueError(f"{path}: ran_on must be text, got {meta['ran_on']!r}")


def _check_frame(frame: pd.DataFrame, meta: dict[str, Any], table: Path, described: Path) -> None:
    sweep = meta["sweep"]
    parameters = list(sweep["parameters"])
    required = [*_IDENTITY_COLUMNS, *parameters, *_NUMBER_COLUMNS, *_FLAG_COLUMNS]
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise ValueError(f"{table} lacks the columns {', '.join(missing)}, which the report needs")
    for column in (*_IDENTITY_COLUMNS[:1], *_IDENTITY_COLUMNS[2:], *_NUMBER_COLUMNS):
        if pd.api.types.is_bool_dtype(frame[column]) or not pd.api.types.is_numeric_dtype(
            frame[column]
        ):
            raise ValueError(f"{table}: column {column} must hold numbers ({frame[column].dtype})")
    for column in _FLAG_COLUMNS:
        if not pd.api.types.is_bool_dtype(frame[column]):
            raise ValueError(
                f"{table}: column {column} must hold true/false ({frame[column].dtype})"
            )
    if frame.empty:
        raise ValueError(f"{table} holds no rows")
    _check_values(frame, table)
    mismatch = f"{table} and {described} come from different sweeps"
    # A lower-case column is a run's parameter (the reporters are capitalised): each must be
    # one sweep.json lists, or runs of different settings would be pooled.
    unlisted = [
        c for c in frame.columns if c[:1].islower() and c not in {*_IDENTITY_COLUMNS, *parameters}
    ]
    if unlisted:
        raise ValueError(f"{mismatch}: the data vary {', '.join(unlisted)}, sweep.json does not")
    grids = _grids_of(sweep)
    for column, key in [
        ("algorithm", "algorithms"),
        ("n_segments", "n_segments"),
        *[(name, name) for name in parameters],
    ]:
        values = [v for grid in grids for v in grid[key]]
        held = frame[column].unique()
        if {_comparable(v) for v in held} != {_comparable(v) for v in values}:
            raise ValueError(
                f"{mismatch}: {column} is {_shown(held)} in the data, {_shown(values)} in "
                "sweep.json"
            )
    held = frame["seed"].unique()
    if {_comparable(v) for v in held} != {_comparable(v) for v in sweep["seeds"]}:
        raise ValueError(
            f"{mismatch}: seed is {_shown(held)} in the data, {_shown(sweep['seeds'])} in "
            "sweep.json"
        )
    expected = len(sweep["seeds"]) * sum(math.prod(map(len, grid.values())) for grid in grids)
    if meta.get("runs", expected) != expected:
        raise ValueError(
            f"{described}: runs is {meta['runs']}, but its sweep's grid has {expected} runs"
        )
    runs = set(frame["run"].unique())
    if runs != set(range(expected)):
        raise ValueError(
            f"{mismatch}: the data hold {len(runs)} runs numbered {min(runs)}…{max(runs)}, "
            f"sweep.json's grid has {expected} runs (0…{expected - 1})"
        )
    lengths = frame.groupby("run").size()
    if (lengths != sweep["episodes"]).any():
        odd = int(lengths[lengths != sweep["episodes"]].index[0])
        raise ValueError(
            f"{mismatch}: run {odd} has {lengths[odd]} episodes in the data, sweep.json says "
            f"{sweep['episodes']}"
        )
    if meta.get("rows", len(frame)) != len(frame):
        raise ValueError(f"{mismatch}: the data hold {len(frame)} rows, sweep.json {meta['rows']}")


def _grids_of(sweep: dict[str, Any]) -> list[dict[str, list]]:
    """Each grid of a sweep's description as {algorithms, n_segments, each parameter: values}."""
    first = {
        "algorithms": sweep["algorithms"],
        "n_segments": sweep["n_segments"],
        **sweep["parameters"],
    }
    return [
        first,
        *(
            {
                **first,
                **{k: grid[k] for k in ("algorithms", "n_segments") if k in grid},
                **grid.get("parameters", {}),
            }
            for grid in sweep.get("grids", [])
        ),
    ]


def _check_values(frame: pd.DataFrame, table: Path) -> None:
    """Refuse values no sweep writes: they would give a report of nonsense, or warnings.

    Counts (run, n_segments, seed, Episode, Steps) are whole numbers ≥ 0 (Episode ≥ 1),
    numbers finite, measures and flags present (MeanRTDError may be missing only in an episode
    of no steps, or of an algorithm that learns nothing, as the model records it). Each run
    has each episode once.
    """
    for column in ("run", "n_segments", "seed", "Episode", "Steps"):
        values = frame[column]
        low = 1 if column == "Episode" else 0
        whole = values.notna().all() and bool((values == np.floor(values)).all())
        if not whole or (values < low).any() or np.isinf(values).any():
            odd = values[~(values.notna() & (values >= low) & (values == np.floor(values)))]
            shown = odd.iloc[0] if len(odd) else values[np.isinf(values)].iloc[0]
            shown = shown.item() if isinstance(shown, np.generic) else shown
            raise ValueError(
                f"{table}: column {column} must hold whole numbers ≥ {low}, got {shown!r}"
            )
    for column in frame.columns:
        values = frame[column]
        if pd.api.types.is_bool_dtype(values) or not pd.api.types.is_numeric_dtype(values):
            if column in _FLAG_COLUMNS and values.isna().any():
                raise ValueError(f"{table}: column {column} has missing values")
            continue
        if np.isinf(values.astype(float)).any():
            raise ValueError(f"{table}: column {column} holds infinite values")
        missing = values.isna()
        if column == "MeanRTDError":
            missing &= frame["Steps"] > 0  # only an episode of no steps has no mean error,
            missing &= ~frame["algorithm"].isin(_NOT_LEARNING)  # or one of no learner
        if column in _NUMBER_COLUMNS and missing.any():
            raise ValueError(f"{table}: column {column} has missing values (NaN)")
    twice = frame.duplicated(["run", "Episode"])
    if twice.any():
        first = frame[twice].iloc[0]
        raise ValueError(
            f"{table}: run {first['run']} has episode {first['Episode']} more than once "
            "(columns run, Episode)"
        )


def write_report(
    data: Path,
    out: Path | None = None,
    *,
    reproduction: Path | None = None,
    section: str | None = None,
    plugins: Sequence[str] = (),
) -> dict[str, Any]:
    """Analyse the sweep saved in ``data`` and write its tables and figures.

    Everything is read, checked and drawn before the first file is written.

    Args:
        data: A sweep's output folder (``results.parquet`` and ``sweep.json``).
        out: Where to write (default: ``data`` itself).
        reproduction: Also write REPRODUCTION.md here. Sections other studies wrote into it
            (:mod:`mesa_rtd_batch.sections`) are kept.
        section: Write the report as this section of ``reproduction`` instead (its headings
            one level down), keeping the rest of the file.
        plugins: Modules to import, which must include the plugins the sweep used
            (:func:`read_sweep`).

    Returns:
        ``{"summary": DataFrame, "runs": DataFrame, "claims": [...], "files": [...]}``.

    Raises:
        ValueError: If ``data`` holds no readable sweep, its two files do not agree, or the
            report cannot be written where asked.
    """
    data = Path(data)
    if data.exists() and not data.is_dir():
        raise ValueError(f"DATA {data} is a file, not a sweep folder")
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        raise ValueError(f"--out {out} is a file, not a folder")
    out = Path(data if out is None else out)
    if section is not None:
        section = sections.check_name(section)
        if reproduction is None:
            raise ValueError("--section names a section of --reproduction: give both")
    old_text = ""
    if reproduction is not None:
        reproduction = Path(reproduction)
        # Its regeneration commands name these three.
        for flag, path in (("DATA", data), ("--out", out), ("--reproduction", reproduction)):
            sections.check_path(path, flag)
        _check_not_ours(reproduction, data, out)
        # A link (whose target would be replaced), a read-only file, broken markers: refused
        # before anything is read or drawn.
        old_text = sections.read_file(reproduction, "--reproduction")
    if _sweep_model(data) != DEFAULT_MODEL:
        # Another model's sweep: its own questions, not the paper's claims about the arm.
        return write_model_report(
            data, out, reproduction=reproduction, section=section, plugins=plugins
        )
    frame, meta = read_sweep(data, reproduction=reproduction is not None, plugins=plugins)
    runs = analysis.per_run(frame)
    table = analysis.summary(runs)
    tasks = variants.tasks(runs)
    if len(tasks) > 1:
        # Claims pooled over different tasks would mix them: one set per task, read with the
        # paper's rule (no limit on the influence distance).
        claims = {task: analysis.claims(subset) for task, subset in tasks.items()}
    else:
        claims = analysis.claims(runs)
    applies = variants.applies(runs)
    link = sections.linker(out, reproduction)
    study = variants.markdown(runs, markdown_table, link) if applies else None
    # Every comparison of the study, its per-cell tables and its verdicts per task, as files
    # beside the report (REPRODUCTION.md shows the verdicts and the decisive cells, and links
    # these).
    meta_tables = (
        {**variants.tables(runs), "verdicts.csv": variants.verdicts(runs)} if applies else {}
    )
    if isinstance(claims, dict):
        meta_tables[CLAIMS_FILE] = claims_table(claims)
    figures = make_figures(frame, runs)
    # Issue 16's study of modular influence traces, where the sweep holds it.
    long = long_arms.markdown(runs, markdown_table, link) if long_arms.applies(runs) else None
    if long is not None:
        figures["long_arms"] = long_arms.figure(runs)
        meta_tables.update(long_arms.tables(runs))
    # The commands that regenerate the file name the folders this report was made from.
    command = f"mesa-rtd report {sections.quoted(data)} --out {sections.quoted(out)}"
    command += " --reproduction "
    flag = "" if section is None else f" --section {shlex.quote(section)}"
    meta = {**meta, "_report": (sections.quoted(data), command), "_section_flag": flag}
    meta["_reproduction_text"] = old_text
    meta["_long_arms"] = long
    meta["_tables"] = meta_tables
    files = _write_files(out, figures, runs, table, meta, (claims, study), reproduction, section)
    return {"summary": table, "runs": runs, "claims": claims, "study": study, "files": files}


#: The file beside a report of several tasks that holds every line of each claim's evidence.
CLAIMS_FILE = "claims.csv"


def claims_table(claims: dict[str, list]) -> pd.DataFrame:
    """Every line of each task's claims, one row each: what REPRODUCTION.md sums up per task.

    Columns ``task``, ``claim`` (its key), ``statement``, ``verdict``, ``line`` (a line of the
    evidence, in order: the rule, then one per pair or n).
    """
    rows = [
        (task, claim.key, claim.statement, claim.verdict, line)
        for task, task_claims in claims.items()
        for claim in task_claims
        for line in claim.evidence.splitlines()
        if line.strip()
    ]
    return pd.DataFrame(rows, columns=["task", "claim", "statement", "verdict", "line"])


def _sweep_model(data: Path) -> str:
    """The model ``data``'s sweep.json names (the arm when it names none or is unreadable)."""
    try:
        model = json.loads((data / "sweep.json").read_text(encoding="utf-8"))["sweep"]["model"]
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        return DEFAULT_MODEL
    return model if isinstance(model, str) else DEFAULT_MODEL


#: Files of a report's --out folder (besides the figures, *.png and *.svg).
_REPORT_FILES = ("runs.csv", "summary.csv", "summary.md")


def _check_not_ours(reproduction: Path, data: Path, out: Path) -> None:
    """Refuse a --reproduction path that is one of the sweep's or the report's own files."""
    where = reproduction.resolve().parent
    if data.resolve() in (where, *where.parents) and (
        where != data.resolve() or reproduction.name in (*RESULT_FILES, "sweep.json")
    ):
        raise ValueError(
            f"--reproduction {reproduction} is a file of the sweep in {data}; name another"
        )
    if where == out.resolve() and (
        reproduction.name in _REPORT_FILES or reproduction.suffix in (".png", ".svg")
    ):
        raise ValueError(f"--reproduction {reproduction} is a file the report writes; name another")


def _not_regular(path: Path) -> bool:
    """Whether ``path`` exists (or a link there points) as something other than a file."""
    return (path.exists() or path.is_symlink()) and not path.is_file()


def _write_files(
    out: Path,
    figures: dict[str, Any],
    runs: pd.DataFrame,
    table: pd.DataFrame,
    meta: dict[str, Any],
    claims: tuple[list | dict[str, list], str | None],
    reproduction: Path | None,
    section: str | None = None,
) -> list[Path]:
    """Write the report all or nothing: into a hidden folder in ``out``, then renamed in place.

    A report that fails midway (a full disk) thus leaves no mix of new and old files; only
    the renames at the end, each atomic, could be cut short.
    """
    try:
        made = _make_folders(out)
    except OSError as error:
        raise ValueError(f"--out {out}: cannot create it ({_reason(error)})") from None
    staged: list[Path] = []
    staging: Path | None = None
    try:
        try:
            staging = Path(tempfile.mkdtemp(dir=out, prefix=".report-"))
            staged = save_figures(figures, staging)
            runs.to_csv(staging / "runs.csv", index=False)
            # Numbers (estimate, low, high) for pandas; the text form is summary.md's.
            analysis.summary_values(runs).to_csv(staging / "summary.csv", index=False)
            (staging / "summary.md").write_text(markdown_table(table) + "\n")
            staged += [staging / "runs.csv", staging / "summary.csv", staging / "summary.md"]
            for name, frame in meta.get("_tables", {}).items():
                frame.to_csv(staging / name, index=False)
                staged.append(staging / name)
        except OSError as error:
            raise ValueError(f"--out {out}: cannot write the report ({_reason(error)})") from None
        files = [out / path.name for path in staged]
        for target in files:
            if target.is_dir() or _not_regular(target):
                raise ValueError(f"--out {out}: {target} is not a regular file; move it away")
        if reproduction is not None:
            text = _reproduction(meta, table, *claims, files, reproduction)
            old = meta["_reproduction_text"]  # as read and checked before any work
            if section is None:
                text = sections.keep_sections(old, text)
            else:
                text = sections.with_section(old, section, sections.demote(text, section))
            # Its mode is kept: replacing it must not make a private file readable by others.
            staged.append(sections.stage_file(reproduction, text, "--reproduction"))
            files.append(reproduction)
        try:
            for source, target in zip(staged, files, strict=True):
                os.replace(source, target)
        except OSError as error:
            raise ValueError(f"--out {out}: cannot write the report ({_reason(error)})") from None
    except BaseException:
        for path in staged:
            with contextlib.suppress(OSError):
                path.unlink(missing_ok=True)
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
        _remove_folders(made)
        raise
    if staging is not None:
        shutil.rmtree(staging, ignore_errors=True)
    return files


def _grid_text(grid: dict[str, Any]) -> str:
    parts = [
        f"{k}: {', '.join(map(str, grid[k]))}" for k in ("algorithms", "n_segments") if k in grid
    ]
    parts += [f"{n} = {json.dumps(v)}" for n, v in grid.get("parameters", {}).items()]
    return "; ".join(parts)


def _toml_value(value: Any) -> str:
    if value is None:
        return '"none"'  # TOML has no null; the CLI reads "none" as None
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    return json.dumps(str(value), ensure_ascii=False)


def _toml_list(values: list) -> str:
    return "[" + ", ".join(map(_toml_value, values)) + "]"


def sweep_toml(sweep: dict[str, Any]) -> str:
    """A sweep's description as the TOML file ``mesa-rtd sweep --config`` reads."""
    lines = [
        f"algorithms = {_toml_list(sweep['algorithms'])}",
        f"n_segments = {_toml_list(sweep['n_segments'])}",
        # A count where the seeds are 0…n−1, as the CLI takes them.
        f"seeds = {len(sweep['seeds'])}"
        if list(sweep["seeds"]) == list(range(len(sweep["seeds"])))
        else f"seeds = {_toml_list(sweep['seeds'])}",
        f"episodes = {sweep['episodes']}",
    ]
    if sweep.get("plugins"):
        lines.append(f"plugins = {_toml_list(sweep['plugins'])}")
    if sweep["parameters"]:
        lines += ["", "[parameters]"]
        lines += [f"{name} = {_toml_list(v)}" for name, v in sweep["parameters"].items()]
    for grid in sweep.get("grids", []):
        lines += ["", "[[grids]]"]
        lines += [f"{k} = {_toml_list(grid[k])}" for k in ("algorithms", "n_segments") if k in grid]
        if grid.get("parameters"):
            lines += ["[grids.parameters]"]
            lines += [f"{name} = {_toml_list(v)}" for name, v in grid["parameters"].items()]
    return "\n".join(lines)


def _sweep_command(sweep: dict[str, Any], engine: str | None, data: str) -> str:
    if sweep.get("grids"):
        # Further grids have no flags: the sweep is rerun from its TOML (given beside).
        parts = ["mesa-rtd sweep", "--config sweep.toml"]
        if engine:
            parts.append(f"--engine {engine} --processes 2")
        parts.append(f"--out {data}")
        return " \\\n    ".join(parts)
    parts = [
        "mesa-rtd sweep",
        "--algorithms " + " ".join(sweep["algorithms"]),
        "--segments " + " ".join(map(str, sweep["n_segments"])),
        *(f"--plugin {module}" for module in sweep.get("plugins", [])),
    ]
    seeds = list(sweep["seeds"])
    if seeds == list(range(len(seeds))):
        parts.append(f"--seeds {len(seeds)}")
    else:  # --seeds counts from 0; other seeds go in a TOML file
        parts.append(f"--config seeds.toml  # seeds = {seeds}")
    parts.append(f"--episodes {sweep['episodes']}")
    for name, values in sweep["parameters"].items():
        parts.append(f"--param {name}={','.join(map(str, values))}")
    if engine:
        parts.append(f"--engine {engine} --processes 2")
    parts.append(f"--out {data}")
    return " \\\n    ".join(parts)


def _criterion_lines(table: pd.DataFrame, sweep: dict[str, Any]) -> list[str]:
    """The step bound of the convergence criterion at each n of the sweep's first task."""
    from mesa_rtd_batch import criterion

    parameters = {k: v[0] for k, v in sweep["parameters"].items() if v}
    cell_size = parameters.get("cell_size")
    grid_size = None if cell_size is not None else parameters.get("grid_size") or 20
    lines = [
        "### The convergence criterion",
        "",
        "Each step every joint turns by at most 5°, so the poses reachable in t steps are those "
        "with every joint within t steps of the start; the fewest steps is the smallest t "
        "whose box holds a pose with the tip in the target cell (searched box by box, "
        "exhaustively where the box has at most 20 million poses, else by 400,000 samples, "
        "an upper bound marked ≤). The step bound is the 95th percentile of the mean steps "
        "over 20-episode windows of an oracle that turns every joint straight towards such "
        "a pose and explores as ε-greedy does: a learner acting greedily on a learnt "
        "shortest path meets it in 19 windows of 20, at every n, while a fixed 10% of "
        "`max_episode_steps` could not be met at all at n = 3 (20 steps against 19 needed, "
        "before exploration). From a random start pose the fewest steps vary by episode "
        f"and never exceed {criterion.HALF_TURN} (half a turn per joint): the bound is then "
        f"{2 * criterion.HALF_TURN} steps, reachable but weak, so there the criterion rests "
        "on success.",
        "",
        "| n_segments | fewest steps from the straight pose | step bound (straight pose) |",
        "|---|---|---|",
    ]
    budget = parameters.get("torque_budget")
    target = parameters.get("target")
    # The first task's fixed target cell, if it sets one (a pair; "random" draws them).
    target = tuple(int(v) for v in target) if isinstance(target, list | tuple) else None
    length = float(parameters.get("segment_length", 1.0))
    for n in sweep["n_segments"]:
        shortest = criterion.fewest_steps(n, cell_size, grid_size, target, length)
        bound = criterion.step_bound(
            n, cell_size, grid_size, float(parameters.get("epsilon", 0.1)),
            int(parameters.get("max_episode_steps", 1000)), "straight",
            None if budget in (None, "none") else int(budget), target=target,
            segment_length=length,
        )  # fmt: skip
        steps = f"{shortest.steps}" if shortest.exact else f"≤ {shortest.steps}"
        lines.append(f"| {n} | {steps} | {bound:g} |")
    return [*lines, ""]


def _claim_lines(claims: list, level: str = "###") -> list[str]:
    lines = []
    for claim in claims:
        lines += [
            f"{level} ({claim.key}) {claim.statement}",
            "",
            f"**Verdict: {_VERDICT_MARK.get(claim.verdict, claim.verdict)}**",
            "",
            claim.evidence,
            "",
        ]
    return lines


def summary_links(link) -> str:
    """What stands for the summary table: links to the files that hold it (``link(name)``)."""
    # summary.md is named, not linked: the docs would read a link to it as one to a page.
    return (
        "Every learner at every n, each measure with its 95% interval: "
        f"{link('summary.csv')} (estimate, low, high as numbers; as text, `summary.md` beside "
        f"it); one row per run: {link('runs.csv')}."
    )


def _table_after(text: str, heading: str) -> tuple[int, int] | None:
    """Where the table right under the heading ``heading`` (any level) lies in ``text``."""
    match = re.search(rf"^#+ {re.escape(heading)}\n\n((?:\|.*\n)+)", text, re.M)
    return None if match is None else match.span(1)


def relink(reproduction: Path, section: str | None, study: Path) -> list[str]:
    """Put a section's long tables in files beside it, from the study's stored files.

    For a section whose sweep is not at hand (its rows are not kept): the tables the report
    now writes beside the file are rebuilt from the study's stored ``runs.csv`` and
    ``summary.md``, and each replaces its table in the section only where it is the section's
    table character for character, so no number changes; a table that differs is left in
    place and named. ``section`` ``None`` is the part of the file outside every section (the
    paper's sweep).

    Returns:
        What was done, a line per table.

    Raises:
        ValueError: If the file or the study's files cannot be read.
    """
    reproduction, study = Path(reproduction), Path(study)
    text = sections.read_file(reproduction, "--markdown")
    spans = {name: (start, end) for name, start, end in sections._spans(text)}
    if section is None:
        # The paper's sweep: the longest stretch between sections (the verdicts are above it).
        bounds = sorted([(0, 0), *spans.values(), (len(text), len(text))])
        start, end = max(
            ((a[1], b[0]) for a, b in itertools.pairwise(bounds)),
            key=lambda gap: gap[1] - gap[0],
        )
    elif section in spans:
        start, end = spans[section]
    else:
        raise ValueError(f"--markdown {reproduction} holds no section {section!r}")
    part = text[start:end]
    link = sections.linker(study, reproduction)
    done: list[str] = []
    # (heading, its table as the study's stored files give it, the files to write, the text)
    wanted = []
    stored = study / "summary.md"
    if stored.is_file():
        wanted.append(("Summary table", stored.read_text().strip(), {}, summary_links(link)))
    runs = pd.read_csv(study / "runs.csv") if (study / "runs.csv").is_file() else None
    if runs is not None and long_arms.applies(runs):
        for heading, name, frame, shown in long_arms.stored_tables(runs, markdown_table):
            wanted.append((heading, shown, {name: frame}, long_arms.linked(name, link)))
    for heading, table, files, replacement in wanted:
        where = _table_after(part, heading)
        if where is None:
            done.append(f"{heading}: no table under it (already linked?)")
            continue
        if part[where[0] : where[1]].strip() != table:
            done.append(f"{heading}: the section's table differs from the study's; left in place")
            continue
        for name, frame in files.items():
            frame.to_csv(study / name, index=False)
        part = part[: where[0]] + replacement + "\n" + part[where[1] :]
        done.append(f"{heading}: linked")
    sections.write_file(reproduction, text[:start] + part + text[end:], "--markdown")
    return done


def _file_link(files: list[Path], name: str, base: Path) -> str:
    """A Markdown link to the report's file ``name``, relative to ``base`` (REPRODUCTION.md's)."""
    (path,) = [f for f in files if f.name == name]
    shown = Path(os.path.relpath(path.resolve(), base.resolve()))
    return f"[`{name}`]({shown.as_posix()})"


def _reproduction(
    meta: dict[str, Any],
    table: pd.DataFrame,
    claims: list | dict[str, list],
    study: str | None,
    files: list[Path],
    reproduction: Path,
) -> str:
    sweep = meta["sweep"]
    base = reproduction.parent
    data, command = meta["_report"]
    figures = [f for f in files if f.suffix == ".png"]
    other = json.dumps(sweep["parameters"]) if sweep["parameters"] else "model defaults"
    from mesa_rtd_batch import summary

    lines = [
        "# Reproduction of the paper's claims",
        "",
        # The verdicts first, one screen (python -m mesa_rtd_batch.summary refreshes them);
        # a section of the file (--section) leaves them to the file's top.
        *(
            [sections.with_section("", summary.SECTION, summary.verdict_screen(base)), ""]
            if not meta.get("_section_flag")
            else []
        ),
        "Generated by `mesa-rtd report` from a real run; do not edit by hand. Regenerate with the",
        "commands below. The paper: *Supporting Coherence in Multi-Agent System: Related Temporal",
        "Difference with Influence Trace* (§4.2).",
        "",
        *(
            ["`sweep.toml`:", "", "```toml", sweep_toml(sweep), "```", ""]
            if sweep.get("grids")
            else []
        ),
        "```bash",
        _sweep_command(sweep, (meta.get("ran_on") or "").split(" engine")[0] or None, data),
        command + sections.quoted(reproduction) + meta.get("_section_flag", ""),
        "```",
        "",
        "## What was run",
        "",
        f"- algorithms: {', '.join(sweep['algorithms'])}",
        f"- n_segments: {', '.join(map(str, sweep['n_segments']))}",
        *(f"- and the grid of {_grid_text(grid)}" for grid in sweep.get("grids", [])),
        f"- seeds: {len(sweep['seeds'])} ({sweep['seeds'][0]}…{sweep['seeds'][-1]})",
        f"- episodes per run: {sweep['episodes']}",
        f"- other parameters: {other}",
        f"- runs: {meta['runs']}, rows: {meta['rows']}, wall time: {meta['wall_seconds']:.0f} s"
        f"{' on the ' + meta['ran_on'] if meta.get('ran_on') else ''}, "
        f"mesa-rtd {meta['mesa_rtd']}, Mesa {meta['mesa']}",
        "",
        "Every parameter not listed above has the model's default (the docs' *The model's",
        "parameters*): α 0.1, γ 0.7, λ 0.9, influence decay 0.6, ε 0.1, fixed target at 0.7 of",
        "the reach, reward = decrease of tip–target distance + grand prix 10, segment state =",
        "orientation of the link it rotates (72 bins), 1000-step episodes.",
        "",
        "Measures are defined in `batch/analysis.py`: the final window is the last "
        f"{analysis.final_window(sweep['episodes'])} episodes; a run converges at the first "
        "episode from which 20 episodes succeed in ≥ 95% and take on average at most the "
        "task's step bound (`batch/criterion.py`: what an ε-greedy learner on a shortest path "
        "meets in 19 windows of 20, derived from the fewest steps from the start pose; see "
        "*The convergence criterion* below); a deadlocked run never converges and has ≥ 50% "
        "deadlocked episodes in its final window. Episodes to convergence are read as a "
        "censored time to an event (Kaplan–Meier medians, log-rank tests; scipy.stats). "
        "Intervals are 95% (t over seeds; Wilson for shares of runs).",
        "",
        *_criterion_lines(table, sweep),
        "",
        "## The claims",
        "",
    ]
    if meta.get("_long_arms"):
        # Before the paper's claims: the sweep was made for this study.
        at = lines.index("## The claims")
        lines[at:at] = [
            "## Long arms: modular influence traces against flat RTD",
            "",
            meta["_long_arms"],
            "",
        ]
    if isinstance(claims, dict):
        from mesa_rtd_batch import summary

        # One row per task and claim: the per-pair lines would make the file thousands of
        # lines long; they are in claims.csv, and each claim's rule is as for the paper's sweep.
        lines += [
            "Each task variant separately, with the paper's rule (no limit on the influence "
            "distance), each claim judged as for the paper's own sweep. Every line of the "
            f"evidence (each pair, each n) is in {_file_link(files, CLAIMS_FILE, base)}.",
            "",
            "| task | claim | verdict | numbers |",
            "|---|---|---|---|",
            *(
                f"| {task} | ({claim.key}) {claim.statement} | "
                f"{_VERDICT_MARK.get(claim.verdict, claim.verdict)} | "
                f"{summary.claim_numbers(claim)} |"
                for task, task_claims in claims.items()
                for claim in task_claims
            ),
            "",
        ]
    else:
        lines += _claim_lines(claims)
    if study is not None:
        lines += [
            "## Does coordination matter, and does RTD beat the learners without messages?",
            "",
            variants.METHOD,
            "",
            study,
            "",
        ]
    lines += [
        "## Summary table",
        "",
        # Hundreds of rows (every learner at every n of every task): beside the file, not in it.
        summary_links(lambda name: _file_link(files, name, base)),
        "",
        "## Figures",
        "",
    ]
    for figure in figures:
        try:
            shown = figure.resolve().relative_to(base.resolve())
        except ValueError:
            shown = figure
        lines.append(f"![{figure.stem}]({shown.as_posix()})")
    return "\n".join(lines) + "\n"


def build_parser():
    """The parser of ``python -m mesa_rtd_batch.report`` (read by the CLI reference)."""
    parser = sections._OneLineParser(
        prog="python -m mesa_rtd_batch.report",
        description="Replace a REPRODUCTION.md section's long tables by links to the files of "
        "its study folder that hold them (rebuilt from the folder's runs.csv and summary.md), "
        "only where they are the same tables; for a section whose sweep is not at hand.",
    )
    parser.add_argument("study", type=Path, help="the section's study folder (its --out)")
    parser.add_argument(
        "--section", help="the section (default: the paper's sweep, outside every section)"
    )
    parser.add_argument(
        "--markdown", type=Path, default=Path("REPRODUCTION.md"),
        help="the file (default: REPRODUCTION.md)",
    )  # fmt: skip
    parser.add_argument(
        "--redraw", action="store_true",
        help="also redraw the study's figures from its runs.csv (all but the per-episode "
        "fig8_rtd_error)",
    )  # fmt: skip
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mesa_rtd_batch.report STUDY [--section NAME] [--redraw]``: :func:`relink`."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        for line in relink(args.markdown, args.section, args.study):
            print(line)
        if args.redraw:
            from mesa_rtd_batch.figures import redraw

            print(f"redrawn: {', '.join(path.name for path in redraw(args.study))}")
    except (OSError, ValueError) as error:
        parser.error(str(error))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
