"""Where a sweep's runs execute: local processes, a Dask cluster, or Ray.

Holds :class:`LocalProcesses` (and its :class:`WorkerLostError`), :class:`DaskCluster`,
:class:`RayPool` and :func:`make_executor`.
An executor only maps a function over run specifications and yields results as they finish, in
any order; storing them, resuming and sorting stay with :func:`mesa_rtd_batch.runner.run_sweep`, so
the results are the same whatever executes them. No scheduler is built here: Dask and Ray do that.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import concurrent.futures.process
import contextlib
import copy
import multiprocessing
import os
import signal
import socket
import threading
from collections.abc import Callable, Iterable, Iterator, Sized
from typing import Any, Protocol

from mesa_rtd.validation import check_choice, check_int

#: Executor names ``make_executor`` and ``mesa-rtd sweep --executor`` accept.
EXECUTORS = ("local", "dask", "ray")
#: The most workers an executor starts on this machine: more would exhaust its memory long
#: before they helped (each worker is a Python process with the model loaded).
MAX_WORKERS = 1024
#: Seconds to wait for a cluster's scheduler before the sweep is refused.
CONNECT_TIMEOUT = 5.0


class Executor(Protocol):
    """Maps a function over items, yielding results as they finish.

    An executor may also define ``capped(runs)``, returning one that starts no more workers
    than there are runs, and ``check()``, which raises ``ValueError`` if the cluster it names
    cannot be reached; :func:`mesa_rtd_batch.runner.run_sweep` calls both before the output folder
    is made.
    """

    def map_unordered(self, function: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:
        """Results of ``function(item)`` for every item, in any order, each exactly once."""


def _capped(executor: Any, attribute: str, runs: int) -> Any:
    """A copy of ``executor`` with at most ``runs`` (≥ 1) workers, marked as capped."""
    workers = getattr(executor, attribute)
    runs = max(int(runs), 1)
    if runs >= workers:
        return executor
    smaller = copy.copy(executor)
    setattr(smaller, attribute, runs)
    smaller.capped_from = workers
    return smaller


def _cap_note(executor: Any, workers: int) -> str:
    if getattr(executor, "capped_from", None) is None:
        return ""
    return f" (capped at {workers} run{'s' if workers > 1 else ''})"


class LocalProcesses:
    """Runs on this machine: in this process, or in a pool of spawned worker processes.

    Args:
        processes: Worker processes; 1 runs everything in this process.
    """

    capped_from: int | None = None

    def __init__(self, processes: int = 1) -> None:
        self.processes = check_int("processes", processes, low=1, high=MAX_WORKERS)

    def __repr__(self) -> str:
        plural = "es" if self.processes > 1 else ""
        return f"{self.processes} local process{plural}{_cap_note(self, self.processes)}"

    def capped(self, runs: int) -> LocalProcesses:
        """A copy with no more processes than ``runs`` (or itself, if it has no more)."""
        return _capped(self, "processes", runs)

    def map_unordered(self, function: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:  # noqa: D102
        processes = self.processes
        if isinstance(items, Sized):
            processes = min(processes, len(items))  # a pool larger than the work only costs
        if processes <= 1:
            yield from map(function, items)
            return
        # A process pool that watches its workers: one that dies breaks the pool at once,
        # where multiprocessing.Pool could hang in terminate (CPython gh-96995). Spawned, as
        # mesa.batch_run does: workers start clean whatever the parent imported.
        pool = _start_pool(processes)
        todo = iter(items)
        running: set[concurrent.futures.Future] = set()
        finished = False
        try:
            # the pool starts a worker at each of its first submits: under the ignored Ctrl-C
            with _ignoring_interrupts():
                _submit(pool, function, todo, running, 2 * processes)
                # CPython 3.12's submit wakes the pool's manager before it spawns a worker, so
                # the manager may not watch the last one spawned: if that one died, nothing
                # would notice until another run finished. One more submit wakes it once every
                # worker exists.
                pool.submit(int)
            while running:
                done, running = concurrent.futures.wait(
                    running, return_when=concurrent.futures.FIRST_COMPLETED
                )
                # the finished runs first: a failed one raises, and they would be lost
                for future in sorted(done, key=lambda f: f.exception() is not None):
                    yield future.result()
                _submit(pool, function, todo, running, 2 * processes)
            finished = True
        except concurrent.futures.process.BrokenProcessPool as error:
            cause = f": {error.__cause__}" if error.__cause__ is not None else ""
            raise WorkerLostError(
                "a worker process ended abruptly (killed by a signal or out of memory, or it "
                f"could not load its run: a function defined in __main__ cannot be sent){cause}"
            ) from error
        finally:
            _stop(pool, finished)


class WorkerLostError(OSError):
    """A local worker process died mid-run; the runs it had not returned are lost."""


def _start_pool(processes: int) -> concurrent.futures.Executor:
    """A pool of ``processes`` spawned workers that leave signals to this process."""
    return concurrent.futures.ProcessPoolExecutor(
        processes,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_leave_signals_to_the_parent,
    )


def _submit(
    pool: concurrent.futures.Executor,
    function: Callable[[Any], Any],
    todo: Iterator[Any],
    running: set[concurrent.futures.Future],
    window: int,
) -> None:
    """Submit items until ``window`` are running: the rest wait here, not pickled in a queue."""
    while len(running) < window:
        item = next(todo, _END)
        if item is _END:
            return
        running.add(pool.submit(function, item))


_END = object()


def _stop(pool: concurrent.futures.Executor, finished: bool) -> None:
    """Shut the pool down; if the work did not finish (an error, Ctrl-C), end its workers now.

    A failed run or an interrupt must not wait for the runs still going: their workers are
    terminated. (Python 3.14's ``terminate_workers`` does this; before it, the pool's
    processes are only in its ``_processes``.)
    """
    if finished:
        pool.shutdown(wait=True)
        return
    workers = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for worker in workers:
        if worker.is_alive():
            worker.terminate()
    for worker in workers:
        worker.join()


@contextlib.contextmanager
def _ignoring_interrupts() -> Iterator[None]:
    """Ignore Ctrl-C while worker processes are started, so that they start ignoring it.

    An ignored signal stays ignored across exec, and Python then installs no handler of its
    own: a worker still importing when Ctrl-C comes does not print a traceback. (A Ctrl-C while
    the workers start, some milliseconds per worker, is lost.) Only the main thread may change a
    handler.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        if previous is not None:  # None: a handler not set from Python, left as it was
            signal.signal(signal.SIGINT, previous)


def _leave_signals_to_the_parent() -> None:
    """In a pool worker: leave Ctrl-C and a SIGTERM sent to the whole job to the parent.

    A terminal's Ctrl-C (and ``kill -TERM -PGID``) reaches every process of the job. The
    parent alone stops the sweep, by terminating the pool's workers. A worker that raised
    KeyboardInterrupt too would print its own traceback and a broken pipe, and one that died of
    the job's SIGTERM would break the pool before the parent had stored what finished. So the
    worker leaves the job's process group (the parent's own SIGTERM still ends it, with the
    default action, whatever it is doing) and ignores Ctrl-C.
    """
    os.setpgid(0, 0)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # mesa.batch_run makes a tqdm bar, shown or not, and tqdm's first bar a cross-process lock:
    # a named semaphore that a worker killed (by the OOM killer, say) leaves to the resource
    # tracker, which then warns at exit. A worker shows no bar of its own: a thread lock does.
    from tqdm.std import tqdm

    tqdm.set_lock(threading.RLock())
    # Out of the job's process group, a worker would outlive a parent killed outright
    # (SIGKILL), waiting for work forever: it ends when the parent does.
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_end_with, args=(parent,), daemon=True).start()


def _end_with(parent: Any) -> None:
    parent.join()  # returns once the parent process has ended
    os._exit(1)


class DaskCluster:
    """Runs on a ``dask.distributed`` cluster.

    A task whose worker dies is run again on another worker by Dask itself; since a run is
    deterministic and stored once under its number, nothing is lost or duplicated.

    Args:
        address: A running scheduler (``tcp://host:8786``), or ``None`` for a
            ``LocalCluster`` on this machine, listening on 127.0.0.1 only.
        workers: Worker processes of the ``LocalCluster`` (ignored with ``address``).
        client: An existing ``distributed.Client`` to use instead (not closed here).
    """

    capped_from: int | None = None

    def __init__(self, address: str | None = None, workers: int = 2, client: Any = None) -> None:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ValueError(
                "--executor dask needs the dask extra: pip install 'mesa-rtd[dask]'"
            ) from None
        self.address = address
        self.workers = check_int("workers", workers, low=1, high=MAX_WORKERS)
        self.client = client

    def __repr__(self) -> str:
        where = self.address or (
            "a given client"
            if self.client
            else f"{self.workers} local workers{_cap_note(self, self.workers)}"
        )
        return f"Dask ({where})"

    def capped(self, runs: int) -> DaskCluster:
        """A copy whose ``LocalCluster`` has no more workers than ``runs``.

        A running cluster (``address`` or ``client``) is not this executor's to size.
        """
        if self.address is not None or self.client is not None:
            return self
        return _capped(self, "workers", runs)

    def check(self, timeout: float | None = None) -> None:
        """Connect to the scheduler once, so that an unreachable one is refused at once.

        Raises:
            ValueError: If no scheduler answers at ``address`` within ``timeout`` seconds
                (default :data:`CONNECT_TIMEOUT`).
        """
        if self.address is None or self.client is not None:
            return
        timeout = CONNECT_TIMEOUT if timeout is None else timeout
        scheme, _, _ = self.address.rpartition("://")
        if scheme in ("", "tcp", "tls", "ws", "wss"):
            check_reachable(self.address, timeout)  # a plain socket: quick, a clear reason
        # Then ask it who it is, under one deadline: a Client would wait forever on a port
        # that accepts but never answers, and a refused Client spoils distributed's event loop
        # for the rest of the process.
        probe = asyncio.wait_for(_dask_identity(self.address), timeout)
        try:
            # In a thread of its own: the caller may be running an event loop (a notebook).
            with concurrent.futures.ThreadPoolExecutor(1) as thread:
                identity = thread.submit(asyncio.run, probe).result()
        except TimeoutError:
            reason = f"no answer within {timeout:g} s"
        except (OSError, ValueError, TypeError) as error:
            reason = " ".join(str(error).split()) or type(error).__name__
        else:
            if isinstance(identity, dict) and identity.get("type") == "Scheduler":
                return
            reason = "what answers is not a Dask scheduler"
        raise ValueError(f"--scheduler {self.address}: no Dask scheduler answers there ({reason})")

    def map_unordered(self, function: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:  # noqa: D102
        from distributed import Client, LocalCluster, as_completed

        items = list(items)  # Dask submits every task at once
        if not items:
            return
        if self.client is not None:
            yield from self._map(self.client, function, items, as_completed)
            return
        if self.address is not None:
            with Client(self.address) as client:
                yield from self._map(client, function, items, as_completed)
            return
        with (
            LocalCluster(
                n_workers=min(self.workers, len(items)),
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            ) as cluster,
            Client(cluster) as client,
        ):
            yield from self._map(client, function, items, as_completed)

    @staticmethod
    def _map(client: Any, function: Callable, items: list[Any], as_completed: Callable):
        # pure=False: every item is its own task even if two look alike; retries cover a task
        # that raised (a worker that died is rescheduled by Dask regardless).
        futures = client.map(function, items, pure=False, retries=2)
        for future in as_completed(futures):
            yield future.result()
            future.release()


async def _dask_identity(address: str) -> Any:
    from distributed.comm import connect

    comm = await connect(address)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


class RayPool:
    """Runs on Ray through ``ray.util.multiprocessing.Pool``, a drop-in process pool.

    Args:
        address: A running Ray cluster, or ``None`` to start one on this machine, bound to
            127.0.0.1 and without its dashboard, for the sweep's duration.
        workers: Pool processes.
    """

    capped_from: int | None = None

    def __init__(self, address: str | None = None, workers: int = 2) -> None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError("--executor ray needs Ray: pip install 'mesa-rtd[ray]'") from None
        self.address = address
        self.workers = check_int("workers", workers, low=1, high=MAX_WORKERS)

    def __repr__(self) -> str:
        workers = f"{self.workers} workers{_cap_note(self, self.workers)}"
        return f"Ray ({f'{self.address}, {workers}' if self.address else f'{workers}, local'})"

    def capped(self, runs: int) -> RayPool:
        """A copy whose pool has no more processes than ``runs``."""
        return _capped(self, "workers", runs)

    def check(self, timeout: float | None = None) -> None:
        """Open a TCP connection to ``address`` (``host:port``), so that a dead one is refused.

        Raises:
            ValueError: If nothing listens there within ``timeout`` seconds.
        """
        if self.address is not None:
            check_reachable(self.address, CONNECT_TIMEOUT if timeout is None else timeout)

    def map_unordered(self, function: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[Any]:  # noqa: D102
        import ray
        from ray.util.multiprocessing import Pool

        started = False
        if not ray.is_initialized():
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no usage report home
            if self.address is None:
                ray.init(
                    num_cpus=self.workers,
                    include_dashboard=False,
                    _node_ip_address="127.0.0.1",
                    log_to_driver=False,
                )
            else:
                ray.init(address=self.address, log_to_driver=False)
            started = True
        try:
            with Pool(self.workers) as pool:
                yield from pool.imap_unordered(function, items)
        finally:
            if started:
                ray.shutdown()


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Refuse a ``[scheme://]host:port`` address that accepts no TCP connection in time.

    ``auto`` (Ray's "the cluster this machine belongs to") is left to the cluster's client.

    Raises:
        ValueError: Naming the address and why it cannot be reached.
    """
    if address == "auto":
        return
    _, _, rest = address.rpartition("://")
    host, sep, port = rest.rstrip("/").rpartition(":")
    if not (sep and host and port.isascii() and port.isdigit()) or int(port) > 65535:
        raise ValueError(
            f"--scheduler {address}: expected [scheme://]host:port (dask: tcp://host:8786, "
            "ray: host:6379)"
        )
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except TimeoutError:
        raise ValueError(
            f"--scheduler {address}: cannot connect (no answer within {timeout:g} s)"
        ) from None
    except OSError as error:
        reason = error.strerror or str(error) or type(error).__name__
        raise ValueError(f"--scheduler {address}: cannot connect ({reason})") from None


def make_executor(
    name: str = "local", *, processes: int = 1, address: str | None = None
) -> Executor:
    """An executor by name: ``local`` (``processes`` workers), ``dask`` or ``ray``.

    Args:
        name: One of :data:`EXECUTORS`.
        processes: Local worker processes, or the workers of a cluster started here.
        address: A running cluster's scheduler address (dask or ray).

    Raises:
        ValueError: For an unknown name, or an executor whose package is not installed.
    """
    check_choice("executor", name, EXECUTORS)
    if name == "local":
        if address is not None:
            raise ValueError("--scheduler is for --executor dask or ray, not local")
        return LocalProcesses(processes)
    if name == "dask":
        return DaskCluster(address, workers=processes)
    return RayPool(address, workers=processes)
