"""Local worker processes: a failed or dead worker ends the map at once; no worker outlives it."""

import multiprocessing
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mesa_rtd_batch.executors import LocalProcesses, WorkerLostError

#: A run that lasts until the test lets it go (``exec`` pickles by name, so spawned workers
#: can run it without importing this module).
WAIT_FOR = (
    "import os, time\nend = time.time() + 3600\n"
    "while not os.path.exists({path!r}) and time.time() < end: time.sleep(0.02)"
)
#: Seconds after which a test lets its waiting runs go anyway, so that a pool that waits for
#: them fails the test instead of hanging it; far longer than the pool takes to stop them.
SAFETY = 300


def _release_later(flag, fired):
    def release():
        fired.set()
        flag.touch()

    timer = threading.Timer(SAFETY, release)
    timer.daemon = True
    timer.start()
    return timer


def _no_workers_left() -> bool:
    """Whether every worker has ended, waiting for them to be reaped (not for a run to end).

    A worker the pool's own thread terminated can still be exiting when the map returns
    (found under load: exitcode -SIGTERM 50 ms later): so the test waits on its state, far
    shorter than the waiting runs would take to end by themselves (``SAFETY``).
    """
    end = time.monotonic() + SAFETY / 5
    while multiprocessing.active_children() and time.monotonic() < end:
        time.sleep(0.05)
    return multiprocessing.active_children() == []


def test_results_are_every_items_once_in_any_order():
    assert sorted(LocalProcesses(2).map_unordered(abs, range(-9, 0))) == list(range(1, 10))


def test_a_failed_run_stops_the_runs_still_going(tmp_path):
    flag, fired = tmp_path / "go", threading.Event()
    timer = _release_later(flag, fired)
    items = [WAIT_FOR.format(path=str(flag)), "1 / 0"]
    try:
        with pytest.raises(ZeroDivisionError):
            list(LocalProcesses(2).map_unordered(exec, items))
        assert not fired.is_set(), "the pool waited for the running run to finish"
        assert _no_workers_left()
    finally:
        timer.cancel()
        flag.touch()


def test_a_worker_that_dies_breaks_the_map_instead_of_hanging(tmp_path):
    flag, fired = tmp_path / "go", threading.Event()
    timer = _release_later(flag, fired)
    items = [WAIT_FOR.format(path=str(flag)), "import os\nos._exit(3)"]
    try:
        with pytest.raises(WorkerLostError, match="a worker process ended abruptly"):
            list(LocalProcesses(2).map_unordered(exec, items))
        assert not fired.is_set()
        assert _no_workers_left()
    finally:
        timer.cancel()
        flag.touch()


def test_closing_the_results_early_ends_the_workers(tmp_path):
    flag = tmp_path / "go"
    items = ["0", *[WAIT_FOR.format(path=str(flag))] * 3]
    results = LocalProcesses(2).map_unordered(exec, items)
    try:
        assert next(results) is None  # the first run finished; the others wait on the flag
        results.close()
        assert _no_workers_left()
        assert os.path.exists(flag) is False  # nothing let them go: they were ended
    finally:
        flag.touch()


CHILD = """
import sys
from mesa_rtd_batch.executors import LocalProcesses
if __name__ == "__main__":
    list(LocalProcesses(2).map_unordered(exec, [sys.argv[1]] * 2))
"""


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads children from /proc")
def test_workers_end_when_their_parent_is_killed_outright(tmp_path):
    flag = tmp_path / "go"
    script = tmp_path / "parent.py"
    script.write_text(CHILD)
    parent = subprocess.Popen([sys.executable, str(script), WAIT_FOR.format(path=str(flag))])
    try:
        workers = []
        deadline = time.monotonic() + SAFETY
        while len(workers) < 2:  # both started their run
            assert parent.poll() is None and time.monotonic() < deadline
            workers = _workers(parent.pid)
            time.sleep(0.05)
        parent.kill()
        parent.wait()
        while any(Path(f"/proc/{pid}").exists() and not _zombie(pid) for pid in workers):
            assert time.monotonic() < deadline, "a worker outlived its parent"
            time.sleep(0.05)
    finally:
        flag.touch()
        if parent.poll() is None:
            parent.kill()


def _workers(pid):
    children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    return [int(c) for c in children if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()]


def _zombie(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[1].startswith("Z")
    except FileNotFoundError:
        return True
