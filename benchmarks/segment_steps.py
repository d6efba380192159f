"""Acting-segment-steps per second of the Mesa arm model (median of several runs).

An acting-segment-step is one acting segment's share of one time step: steps × (n_segments − 1),
since the terminal segment does not act or learn.

Usage:
    python benchmarks/segment_steps.py [--segments 8] [--algorithm rtd-sarsa-lambda]
    python benchmarks/segment_steps.py --tree base=/tmp/base --tree new=.

With ``--tree`` (twice or more) each measurement runs in a fresh interpreter that imports
``mesa_rtd`` and the arm from that source tree (a tree from before the installed names too),
the trees taking turns (A, B, A, B, …) so that both see the same machine load; the table then
has one column per tree and the ratio of the last to the first.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

from trees import parse_tree, run_in_tree

#: Runs one measurement: argv[1] (the tree) goes first on sys.path, ahead of the editable
#: install's finder; measure() comes from this file (argv[2]), not from the tree under test, whose
#: benchmark may differ. Prints the rate and where mesa_rtd was imported from.
_CHILD = """
import importlib, importlib.util, json, sys
sys.path.insert(0, sys.argv[1])
sys.path.append(sys.argv[2].rsplit("/", 1)[0])  # the benchmark imports trees.py beside it
import mesa_rtd
arm = importlib.import_module(sys.argv[7])
spec = importlib.util.spec_from_file_location("segment_steps", sys.argv[2])
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)
rate = bench.measure(int(sys.argv[3]), sys.argv[4], int(sys.argv[5]), int(sys.argv[6]), arm)
print(json.dumps({"rate": rate, "modules": [mesa_rtd.__file__, arm.__file__]}))
"""


def _arm_package(tree: Path) -> str:
    """The arm's import name in ``tree``: ``models.mjr`` before the wheel's installed names."""
    pyproject = Path(tree, "pyproject.toml").read_text(encoding="utf-8")
    return "mesa_rtd_models.mjr" if "mesa_rtd_models" in pyproject else "models.mjr"


def measure(n_segments: int, algorithm: str, steps: int, seed: int, arm: Any = None) -> float:
    """Acting-segment-steps per second of ``steps`` model steps from a fresh arm.

    ``arm`` is the arm's package (:mod:`mesa_rtd_models.mjr` if None).
    """
    if arm is None:
        import mesa_rtd_models.mjr as arm

    model = arm.MultiJointRobot(
        n_segments=n_segments, algorithm=algorithm, rng=seed, max_episodes=10**6
    )
    start = time.perf_counter()
    for _ in range(steps):
        model.step()
    elapsed = time.perf_counter() - start
    return steps * (n_segments - 1) / elapsed


def measure_in(tree: Path, n_segments: int, algorithm: str, steps: int, seed: int) -> float:
    """:func:`measure` in a fresh interpreter importing the library from ``tree``."""
    numbers = (n_segments, algorithm, steps, seed, _arm_package(tree))
    return run_in_tree(_CHILD, tree, __file__, *numbers)["rate"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, nargs="+", default=[8])
    parser.add_argument("--algorithm", nargs="+", default=["rtd-sarsa-lambda"])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--tree", type=parse_tree, action="append", default=[], metavar="NAME=PATH")
    args = parser.parse_args()
    if any(n < 2 for n in args.segments):
        parser.error("--segments: each must be an integer >= 2")
    if args.steps < 1 or args.repeats < 1:
        parser.error("--steps and --repeats must be >= 1")
    if not args.tree:
        header = ("algorithm", "n_segments", "acting-segment-steps/s (median)", "min", "max")
        print(f"{header[0]:<22} {header[1]:>10} {header[2]:>32} {header[3]:>10} {header[4]:>10}")
        for algorithm in args.algorithm:
            for n in args.segments:
                rates = [measure(n, algorithm, args.steps, seed) for seed in range(args.repeats)]
                print(
                    f"{algorithm:<22} {n:>10} {statistics.median(rates):>32,.0f} "
                    f"{min(rates):>10,.0f} {max(rates):>10,.0f}"
                )
        return
    names = [name for name, _ in args.tree]
    print("acting-segment-steps/s, median of", args.repeats, "interleaved runs (min–max)")
    print(f"{'algorithm':<22} {'n':>3} " + " ".join(f"{n:>26}" for n in names) + "   ratio")
    for algorithm in args.algorithm:
        for n in args.segments:
            rates: dict[str, list[float]] = {name: [] for name in names}
            for seed in range(args.repeats):
                for name, tree in args.tree:
                    rates[name].append(measure_in(tree, n, algorithm, args.steps, seed))
            medians = [statistics.median(rates[name]) for name in names]
            cells = " ".join(
                f"{m:>10,.0f} ({min(rates[name]):,.0f}–{max(rates[name]):,.0f})".rjust(26)
                for m, name in zip(medians, names, strict=True)
            )
            print(f"{algorithm:<22} {n:>3} {cells}   {medians[-1] / medians[0]:.2f}×")


if __name__ == "__main__":
    main()
