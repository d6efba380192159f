"""Sweeps on a Dask cluster (and Ray): the same rows as local processes, even when a worker dies."""

import os
import signal

import pandas as pd
import pytest

from batch.executors import DaskCluster, make_executor
from batch.runner import run_sweep
from batch.store import SweepFolder
from batch.sweep import Sweep

distributed = pytest.importorskip("distributed")

SWEEP = Sweep.create(
    algorithms=["rtd-q", "rtd-sarsa-lambda", "jal"],
    n_segments=[3, 4],
    seeds=3,
    episodes=12,
    parameters={"max_episode_steps": [200]},
)


@pytest.fixture(scope="module")
def local_frame():
    return run_sweep(SWEEP, processes=1, progress=False)


@pytest.fixture(scope="module")
def client():
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        yield client


def test_dask_gives_the_local_rows(client, local_frame):
    addresses = {worker for worker in client.scheduler_info()["workers"]}
    assert len(addresses) == 2 and all(a.startswith("tcp://127.0.0.1:") for a in addresses)
    frame = run_sweep(SWEEP, executor=DaskCluster(client=client), progress=False)
    pd.testing.assert_frame_equal(frame, local_frame, check_exact=True)


class KillOneWorker(DaskCluster):
    """Kills, with SIGKILL, a worker that is busy with a run, as soon as a first run is back."""

    lost: int = 0

    def map_unordered(self, function, items):
        for index, result in enumerate(super().map_unordered(function, items)):
            if index == 0:
                processing = self.client.processing()
                busy = sorted(address for address, keys in processing.items() if keys)
                if busy:
                    os.kill(self.client.run(os.getpid)[busy[0]], signal.SIGKILL)
                    self.lost = len(processing[busy[0]])  # runs the dead worker was on
            yield result


def test_a_worker_killed_mid_sweep_loses_and_duplicates_nothing(client, local_frame, tmp_path):
    executor = KillOneWorker(client=client)
    frame = run_sweep(SWEEP, executor=executor, out=tmp_path / "out", progress=False)
    assert executor.lost >= 1, "no worker was killed while running a run"
    assert not frame.duplicated(["run", "Episode"]).any()
    pd.testing.assert_frame_equal(frame, local_frame, check_exact=True)
    client.wait_for_workers(2, timeout=60)  # the nanny brought the worker back


def test_resuming_on_dask_finishes_a_local_start(client, local_frame, tmp_path):
    out = tmp_path / "out"
    with SweepFolder(out, SWEEP) as folder:  # a sweep that stored a third of its runs, then died
        for run, rows in local_frame.groupby("run"):
            if run % 3 == 0:
                folder.write_run(int(run), rows.reset_index(drop=True))
    frame = run_sweep(
        SWEEP, executor=DaskCluster(client=client), out=out, resume=True, progress=False
    )
    pd.testing.assert_frame_equal(frame, local_frame, check_exact=True)


def test_executor_choices_are_checked():
    with pytest.raises(ValueError, match="executor must be one of 'local', 'dask', 'ray'"):
        make_executor("slurm")
    with pytest.raises(ValueError, match="--scheduler is for --executor dask or ray"):
        make_executor("local", address="tcp://127.0.0.1:8786")
    assert isinstance(make_executor("dask", processes=2), DaskCluster)


def test_ray_gives_the_local_rows(local_frame):
    # Ray is an optional extra (mesa-rtd[ray]), not installed for the test suite: a local Ray
    # binds some agents to the host's address rather than loopback only.
    pytest.importorskip("ray")
    from batch.executors import RayPool

    frame = run_sweep(SWEEP, executor=RayPool(workers=2), progress=False)
    pd.testing.assert_frame_equal(frame, local_frame, check_exact=True)
