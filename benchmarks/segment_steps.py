"""Segment-steps per second of the Mesa arm model (median of several runs).

A segment-step is one segment's share of one time step: steps × n_segments.
Usage: python benchmarks/segment_steps.py [--segments 8] [--algorithm rtd-sarsa-lambda]
"""

from __future__ import annotations

import argparse
import statistics
import time

from models.mjr import MultiJointRobot


def measure(n_segments: int, algorithm: str, steps: int, seed: int) -> float:
    model = MultiJointRobot(
        n_segments=n_segments, algorithm=algorithm, rng=seed, max_episodes=10**6
    )
    start = time.perf_counter()
    for _ in range(steps):
        model.step()
    elapsed = time.perf_counter() - start
    return steps * n_segments / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, nargs="+", default=[8])
    parser.add_argument("--algorithm", nargs="+", default=["rtd-sarsa-lambda"])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    header = ("algorithm", "n_segments", "segment-steps/s (median)", "min", "max")
    print(f"{header[0]:<22} {header[1]:>10} {header[2]:>26} {header[3]:>10} {header[4]:>10}")
    for algorithm in args.algorithm:
        for n in args.segments:
            rates = [measure(n, algorithm, args.steps, seed) for seed in range(args.repeats)]
            print(
                f"{algorithm:<22} {n:>10} {statistics.median(rates):>26,.0f} "
                f"{min(rates):>10,.0f} {max(rates):>10,.0f}"
            )


if __name__ == "__main__":
    main()
