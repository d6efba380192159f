"""Segment-steps per second of the compiled engine and of the Mesa model, side by side.

A segment-step is one segment's share of one time step: steps × n_segments. Both run the same
whole training runs (same parameters and seeds, ``max_episodes`` episodes each) and their rows
are checked to be equal; the rate is the median over the seeds. Compilation (or loading the
numba cache) happens once before timing and is reported on its own.

``--sweep`` also estimates the wall time of the paper's full sweep (batch/paper.toml: every
algorithm × n_segments, 20 seeds, 300 episodes) with the engine on ``--processes`` processes:
it times all algorithm × n_segments runs for ``--sweep-seeds`` seeds, serially and on a pool,
and scales to the sweep's seeds.

Usage: python benchmarks/engine_speed.py [--segments 4 8 12] [--algorithm rtd-sarsa-lambda]
       [--episodes 300] [--seeds 5] [--sweep] [--processes 2]
"""

from __future__ import annotations

import argparse
import statistics
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pandas as pd

from models.mjr import MultiJointRobot
from models.mjr.engine import run_compiled

PAPER = Path(__file__).resolve().parent.parent / "batch" / "paper.toml"


def time_engine(seed: int, **params) -> tuple[float, pd.DataFrame]:
    start = time.perf_counter()
    result = run_compiled(seed, **params)
    return time.perf_counter() - start, result.episodes


def time_model(seed: int, **params) -> tuple[float, pd.DataFrame]:
    start = time.perf_counter()
    model = MultiJointRobot(rng=seed, **params)
    model.run_model()
    elapsed = time.perf_counter() - start
    return elapsed, model.datacollector.get_model_vars_dataframe()


def side_by_side(args: argparse.Namespace) -> None:
    start = time.perf_counter()
    run_compiled(0, n_segments=3, max_episodes=1, max_episode_steps=1)
    print(f"compile or cache load: {time.perf_counter() - start:.2f} s (not in the rates)\n")
    header = ("algorithm", "n_segments", "engine seg-steps/s", "model seg-steps/s", "speed-up")
    print(f"{header[0]:<22} {header[1]:>10} {header[2]:>20} {header[3]:>18} {header[4]:>9}")
    for algorithm in args.algorithm:
        for n in args.segments:
            params = {"n_segments": n, "algorithm": algorithm, "max_episodes": args.episodes}
            engine_rates, model_rates = [], []
            for seed in range(args.seeds):
                engine_time, engine_rows = time_engine(seed, **params)
                model_time, model_rows = time_model(seed, **params)
                pd.testing.assert_frame_equal(engine_rows, model_rows, check_exact=True)
                segment_steps = int(engine_rows.Steps.sum()) * n
                engine_rates.append(segment_steps / engine_time)
                model_rates.append(segment_steps / model_time)
            engine, model = statistics.median(engine_rates), statistics.median(model_rates)
            print(
                f"{algorithm:<22} {n:>10} {engine:>20,.0f} {model:>18,.0f} {engine / model:>8.0f}×"
            )


def _sweep_run(job: tuple[str, int, int, int]) -> tuple[str, int, float, int]:
    algorithm, n, seed, episodes = job
    elapsed, rows = time_engine(seed, n_segments=n, algorithm=algorithm, max_episodes=episodes)
    return algorithm, n, elapsed, int(rows.Steps.sum())


def _warm(_: int) -> None:
    run_compiled(0, n_segments=3, max_episodes=1, max_episode_steps=1)


def sweep(args: argparse.Namespace) -> None:
    config = tomllib.loads(PAPER.read_text())
    algorithms, sizes = config["algorithms"], config["n_segments"]
    n_seeds, episodes = config["seeds"], config["episodes"]
    jobs = [
        (algorithm, n, seed, episodes)
        for algorithm in algorithms
        for n in sizes
        for seed in range(args.sweep_seeds)
    ]
    print(
        f"\nThe paper's sweep ({PAPER.name}): {len(algorithms)} algorithms × {len(sizes)} "
        f"n_segments × {n_seeds} seeds × {episodes} episodes = "
        f"{len(algorithms) * len(sizes) * n_seeds} runs"
    )
    _warm(0)
    start = time.perf_counter()
    results = [_sweep_run(job) for job in jobs]
    serial = time.perf_counter() - start
    by_algorithm: dict[str, float] = {}
    for algorithm, _n, elapsed, _steps in results:
        by_algorithm[algorithm] = by_algorithm.get(algorithm, 0.0) + elapsed
    slowest = max(results, key=lambda r: r[2])
    print(f"{len(jobs)} runs ({args.sweep_seeds} seed(s)) serially: {serial:.2f} s")
    for algorithm, total in by_algorithm.items():
        print(f"  {algorithm:<22} {total:7.2f} s")
    print(f"  slowest run: {slowest[0]} n_segments={slowest[1]}: {slowest[2]:.2f} s")
    with ProcessPoolExecutor(args.processes) as pool:
        list(pool.map(_warm, range(args.processes)))
        start = time.perf_counter()
        list(pool.map(_sweep_run, jobs, chunksize=1))
        pooled = time.perf_counter() - start
    print(f"the same runs on {args.processes} processes: {pooled:.2f} s wall")
    scale = n_seeds / args.sweep_seeds
    print(
        f"estimated full sweep: {serial * scale / args.processes:.0f} s from the serial time "
        f"÷ {args.processes}, {pooled * scale:.0f} s from the pooled wall time "
        f"(× {scale:.3g} for {n_seeds} seeds; the engine only, without writing results)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, nargs="+", default=[4, 8, 12])
    parser.add_argument("--algorithm", nargs="+", default=["rtd-sarsa-lambda"])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seeds", type=int, default=5, help="runs per row (median)")
    parser.add_argument("--sweep", action="store_true", help="estimate the paper's sweep")
    parser.add_argument("--sweep-seeds", type=int, default=1)
    parser.add_argument("--processes", type=int, default=2)
    args = parser.parse_args()
    side_by_side(args)
    if args.sweep:
        sweep(args)


if __name__ == "__main__":
    main()
