"""Where a sweep's runs execute: local processes, a Dask cluster, or Ray.

Holds :class:`LocalProcesses`, :class:`DaskCluster`, :class:`RayPool` and :func:`make_executor`.
An executor only maps a function over run specifications and yields results as they finish, in
any order; storing them, resuming and sorting stay with :func:`batch.runner.run_sweep`, so the
results are the same whatever executes them. No scheduler is built here: Dask and Ray do that.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator
from typing import Any, Protocol

from mesa_rtd._validation import check_choice, check_int

#: Executor names ``make_executor`` and ``mesa-rtd sweep --executor`` accept.
EXECUTORS = ("local", "dask", "ray")


class Executor(Protocol):
    """Maps a function over items, yielding results as they finish."""

    def map_unordered(self, function: Callable[[Any], Any], items: list[Any]) -> Iterator[Any]:
        """Results of ``function(item)`` for every item, in any order, each exactly once."""


class LocalProcesses:
    """Runs on this machine: in this process, or in a pool of spawned worker processes.

    Args:
        processes: Worker processes; 1 runs everything in this process.
    """

    def __init__(self, processes: int = 1) -> None:
        self.processes = check_int("processes", processes, low=1)

    def __repr__(self) -> str:
        return f"{self.processes} local process{'es' if self.processes > 1 else ''}"

    def map_unordered(self, function: Callable[[Any], Any], items: list[Any]) -> Iterator[Any]:  # noqa: D102
        if self.processes == 1 or len(items) <= 1:
            yield from map(function, items)
            return
        # spawn, as mesa.batch_run does: workers start clean whatever the parent imported.
        with multiprocessing.get_context("spawn").Pool(self.processes) as pool:
            yield from pool.imap_unordered(function, items)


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

    def __init__(self, address: str | None = None, workers: int = 2, client: Any = None) -> None:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ValueError(
                "--executor dask needs the dask extra: pip install 'mesa-rtd[dask]'"
            ) from None
        self.address = address
        self.workers = check_int("workers", workers, low=1)
        self.client = client

    def __repr__(self) -> str:
        where = self.address or (
            "a given client" if self.client else f"{self.workers} local workers"
        )
        return f"Dask ({where})"

    def map_unordered(self, function: Callable[[Any], Any], items: list[Any]) -> Iterator[Any]:  # noqa: D102
        from distributed import Client, LocalCluster, as_completed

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
                n_workers=self.workers,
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


class RayPool:
    """Runs on Ray through ``ray.util.multiprocessing.Pool``, a drop-in process pool.

    Args:
        address: A running Ray cluster, or ``None`` to start one on this machine, bound to
            127.0.0.1 and without its dashboard, for the sweep's duration.
        workers: Pool processes.
    """

    def __init__(self, address: str | None = None, workers: int = 2) -> None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError("--executor ray needs Ray: pip install 'mesa-rtd[ray]'") from None
        self.address = address
        self.workers = check_int("workers", workers, low=1)

    def __repr__(self) -> str:
        return f"Ray ({self.address or f'{self.workers} local workers'})"

    def map_unordered(self, function: Callable[[Any], Any], items: list[Any]) -> Iterator[Any]:  # noqa: D102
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
