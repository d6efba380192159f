"""The output folder: unwritable, full, shared with other files; modes of what is written.

The tests run as root, who ignores file permissions, so a read-only folder and a full disk are
simulated by making the system calls fail as they would (EACCES, ENOSPC).
"""

import errno
import os
import stat

import pandas as pd
import pytest

from mesa_rtd_batch import store
from mesa_rtd_batch.cli import main

ONE = ["--algorithms", "rtd-q", "--segments", "3", "--seeds", "2", "--episodes", "2"]
QUIET = ["--quiet", "--processes", "1"]


def sweep(out, capsys, *extra):
    code = main(["sweep", *ONE, *QUIET, *extra, "--out", str(out)])
    stdout, err = capsys.readouterr()
    return code, stdout, err


def one_line(err):
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    return err


def no_temporaries(folder):
    return not [p for p in folder.rglob("*") if p.name.endswith(".tmp")]


def test_out_below_a_file(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    code, _, err = sweep(tmp_path / "file" / "sub" / "out", capsys)
    assert code == 2
    assert f"lies below {tmp_path / 'file'}, which is a file" in one_line(err)
    assert (tmp_path / "file").read_text() == "x"


def test_out_in_a_read_only_folder(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    real_mkdir = os.mkdir

    def mkdir(path, *args, **kwargs):
        if str(path).startswith(str(locked)):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_mkdir(path, *args, **kwargs)

    monkeypatch.setattr(os, "mkdir", mkdir)
    out = locked / "deep" / "out"
    code, _, err = sweep(out, capsys)
    assert code == 2
    assert f"cannot create --out {out}" in one_line(err) and "Permission denied" in err
    assert list(locked.iterdir()) == []


def test_out_a_read_only_existing_folder(tmp_path, capsys, monkeypatch):
    # the folder exists and is empty, but no file can be created in it
    out = tmp_path / "out"
    out.mkdir()

    def mkstemp(*args, dir=None, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", str(dir))

    monkeypatch.setattr(store.tempfile, "mkstemp", mkstemp)
    code, _, err = sweep(out, capsys)
    assert code == 2
    assert f"cannot write {out / 'sweep.json'} (Permission denied)" in one_line(err)
    assert list(out.iterdir()) == []  # not even the runs folder is left


def full_disk_at(monkeypatch, failing):
    """Make the write of every file whose name passes ``failing(name)`` hit a full disk."""
    real_replace = os.replace

    def replace(source, destination, *args, **kwargs):
        if failing(os.path.basename(destination)):
            raise OSError(errno.ENOSPC, "No space left on device", str(source))
        return real_replace(source, destination, *args, **kwargs)

    monkeypatch.setattr(os, "replace", replace)
    return real_replace


@pytest.mark.parametrize("name", ["sweep.json", "run-000000.arrow"])
def test_a_full_disk_before_any_run_is_stored_leaves_nothing(name, tmp_path, capsys, monkeypatch):
    full_disk_at(monkeypatch, lambda base: base == name)
    out = tmp_path / "new" / "out"
    code, _, err = sweep(out, capsys)
    assert code == 2
    assert "No space left on device" in one_line(err) and name in err
    assert not (tmp_path / "new").exists()  # no stray sweep.json, runs/ or folders


@pytest.mark.parametrize("name", ["run-000001.arrow", "results.parquet", "results.csv"])
def test_a_full_disk_mid_sweep_keeps_the_stored_runs_for_resume(
    name, tmp_path, capsys, monkeypatch
):
    real_replace = full_disk_at(monkeypatch, lambda base: base == name)
    out = tmp_path / "out"
    code, _, err = sweep(out, capsys)
    assert code == 2
    assert f"cannot write {out}" in one_line(err) and name in err
    assert "No space left on device" in err and "--resume" in err
    assert no_temporaries(out)
    assert not (out / "results.parquet").exists() or name == "results.csv"
    assert not (out / "results.csv").exists()
    monkeypatch.setattr(os, "replace", real_replace)  # room again: finish it
    code, _, err = sweep(out, capsys, "--resume")
    assert code == 0, err
    assert len(pd.read_parquet(out / "results.parquet")) == 2 * 2


def test_a_full_disk_inside_a_writer_without_errno(tmp_path, capsys, monkeypatch):
    # pyarrow reports a full disk as an OSError with no errno, only a message; it writes the
    # final results.parquet (the runs' files are written as bytes)
    def to_parquet(self, path, *args, **kwargs):
        raise OSError("Error writing bytes to file. Detail: [errno 28] No space left on device")

    monkeypatch.setattr(pd.DataFrame, "to_parquet", to_parquet)
    out = tmp_path / "out"
    code, _, err = sweep(out, capsys)
    assert code == 2
    assert "results.parquet" in one_line(err) and "No space left on device" in err
    assert "2 of 2 runs are stored" in err and "--resume" in err
    assert no_temporaries(out)


def test_rows_without_arrow_columns_name_the_run_file(tmp_path):
    from mesa_rtd_batch.sweep import Sweep

    sweep_ = Sweep.create(algorithms=["rtd-q"], n_segments=[3], seeds=1, episodes=1)
    with store.SweepFolder(tmp_path / "out", sweep_) as folder:
        with pytest.raises(store.OutputError, match=r"cannot write .*run-000000\.arrow \("):
            folder.write_run(0, pd.DataFrame({"run": [0], "odd": [object()]}))
        assert folder.done() == set()


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077])
def test_files_are_written_with_the_users_umask(umask, tmp_path, capsys):
    previous = os.umask(umask)
    try:
        code, _, err = sweep(tmp_path / "out", capsys)
    finally:
        os.umask(previous)
    assert code == 0, err
    files = [p for p in (tmp_path / "out").rglob("*") if p.is_file()]
    assert {"sweep.json", "results.csv", "results.parquet", "run-000000.arrow"} <= {
        p.name for p in files
    }
    for path in files:
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask, path


def finished(tmp_path, capsys):
    out = tmp_path / "out"
    assert sweep(out, capsys)[0] == 0
    return out


def test_overwrite_refuses_a_runs_folder_holding_other_files(tmp_path, capsys):
    out = finished(tmp_path, capsys)
    (out / "runs" / "notes.txt").write_text("mine")
    (out / "runs" / "keep").mkdir()
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    code, _, err = sweep(out, capsys, "--overwrite")
    assert code == 2
    assert "holds files no sweep wrote (keep, notes.txt)" in one_line(err)
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before  # nothing deleted
    assert (out / "runs" / "notes.txt").read_text() == "mine"


def test_overwrite_deletes_only_what_a_sweep_wrote(tmp_path, capsys):
    out = finished(tmp_path, capsys)
    (out / "notes.md").write_text("mine")
    (out / ".hidden.tmp").write_text("mine too")  # not a sweep's temporary
    (out / "runs" / ".run-000003.arrow.abc.tmp").write_text("half a run")
    (out / ".results.csv.xyz.tmp").write_text("half a table")
    code, _, err = sweep(out, capsys, "--overwrite", "--seeds", "1")
    assert code == 0, err
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["run-000000.arrow"]
    assert (out / "notes.md").read_text() == "mine"
    assert (out / ".hidden.tmp").read_text() == "mine too"
    assert not (out / ".results.csv.xyz.tmp").exists()


def test_overwrite_refuses_a_folder_named_like_a_result(tmp_path, capsys):
    out = tmp_path / "out"
    (out / "results.csv").mkdir(parents=True)
    (out / "results.csv" / "mine").write_text("x")
    code, _, err = sweep(out, capsys, "--overwrite")
    assert code == 2
    assert "results.csv is a folder, not a sweep's file" in one_line(err)
    assert (out / "results.csv" / "mine").read_text() == "x"


def test_resume_into_a_missing_folder_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "never"
    code = main(["sweep", *ONE, *QUIET, "--resume", "--out", str(out)])
    assert code == 2
    assert "holds no sweep to resume" in one_line(capsys.readouterr().err)
    assert not out.exists()


def test_a_stray_file_named_like_a_run_does_not_break_resume(tmp_path, capsys):
    out = finished(tmp_path, capsys)
    (out / "runs" / "run-abc.parquet").write_text("not a run")
    (out / "runs" / "run-000001.arrow").unlink()
    code, _, err = sweep(out, capsys, "--resume")
    assert code == 0, err
    assert len(pd.read_parquet(out / "results.parquet")) == 2 * 2


def test_runs_of_different_schemas_read_at_once_as_one_by_one(tmp_path):
    from mesa_rtd_batch.store import _read_by_schema

    # A parameter None in one run is a null column there, an integer in another: the groups
    # must come back with the dtypes and values pd.concat of each file gives.
    frames = [
        pd.DataFrame({"run": [0, 0], "Episode": [1, 2], "max_influence_distance": [None, None]}),
        pd.DataFrame({"run": [1, 1], "Episode": [1, 2], "max_influence_distance": [1, 1]}),
        pd.DataFrame({"run": [2, 2], "Episode": [1, 2], "max_influence_distance": [None, None]}),
    ]
    paths = []
    for run, frame in enumerate(frames):
        paths.append(tmp_path / f"run-{run:06d}.arrow")
        paths[-1].write_bytes(store.encode_run({"run": run}, frame.drop(columns="run")))
    # and one stored as Parquet by an earlier mesa-rtd
    frames.append(pd.DataFrame({"run": [3], "Episode": [1], "max_influence_distance": [None]}))
    paths.append(tmp_path / "run-000003.parquet")
    frames[-1].to_parquet(paths[-1], index=False)
    one_by_one = pd.concat(frames, ignore_index=True)
    groups = _read_by_schema(paths)
    assert len(groups) == 3
    at_once = pd.concat(groups, ignore_index=True)
    order = ["run", "Episode"]
    pd.testing.assert_frame_equal(
        at_once.sort_values(order).reset_index(drop=True),
        one_by_one.sort_values(order).reset_index(drop=True),
        check_exact=True,
    )
    assert at_once["max_influence_distance"].dtype == object
