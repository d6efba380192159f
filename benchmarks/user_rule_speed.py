"""A user's rule on both engines: acting-segment-steps per second, side by side.

The rule is the README's hysteretic plugin (``tests/plugins/hysteretic.py``, registered as
``rtd-hysteretic-sarsa-lambda``), which declares itself (:class:`mesa_rtd.rules.Rule`, with a
step-size function of its own) and so runs on the compiled engine. An acting-segment-step is
one acting segment's share of one time step: steps × (n_segments − 1). The Mesa model runs
``--steps`` model steps; the engine whole training runs of ``--episodes`` episodes, after one
warm-up run that compiles or loads the numba cache (not timed). Each is timed in CPU time, the
two taking turns ``--repeats`` times so that both see the same machine load; the table has the
medians and their ratio. ``--segment-class DifferenceRewardSegment`` measures notebook 02's
rule (every message r − r_−i) instead, on ``--algorithm rtd-sarsa-lambda`` say.

Usage: python benchmarks/user_rule_speed.py [--segments 8] [--steps 3000] [--episodes 300]
       [--repeats 5] [--algorithm rtd-hysteretic-sarsa-lambda]
       [--segment-class Segment|DifferenceRewardSegment]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import tests.plugins.hysteretic  # noqa: F401 — registers the user's rule
from mesa_rtd_models.mjr import DifferenceRewardSegment, MultiJointRobot, Segment
from mesa_rtd_models.mjr.engine import run_compiled

SEGMENT_CLASSES = {cls.__name__: cls for cls in (Segment, DifferenceRewardSegment)}


def measure_mesa(n_segments: int, algorithm: str, steps: int, seed: int, **params) -> float:
    """Acting-segment-steps per CPU second of ``steps`` Mesa model steps from a fresh arm."""
    model = MultiJointRobot(
        n_segments=n_segments, algorithm=algorithm, rng=seed, max_episodes=10**6, **params
    )
    start = time.process_time()
    for _ in range(steps):
        model.step()
    return steps * (n_segments - 1) / (time.process_time() - start)


def measure_engine(n_segments: int, algorithm: str, episodes: int, seed: int, **params) -> float:
    """Acting-segment-steps per CPU second of one whole compiled training run."""
    start = time.process_time()
    result = run_compiled(
        seed, n_segments=n_segments, algorithm=algorithm, max_episodes=episodes, **params
    )
    elapsed = time.process_time() - start
    return int(result.episodes.Steps.sum()) * (n_segments - 1) / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, nargs="+", default=[8])
    parser.add_argument("--algorithm", default="rtd-hysteretic-sarsa-lambda")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--segment-class", choices=SEGMENT_CLASSES, default="Segment")
    args = parser.parse_args()
    params = {"segment_class": SEGMENT_CLASSES[args.segment_class]}
    if any(n < 2 for n in args.segments):
        parser.error("--segments: each must be an integer >= 2")
    if min(args.steps, args.episodes, args.repeats) < 1:
        parser.error("--steps, --episodes and --repeats must be >= 1")
    print(
        f"{args.algorithm}, {args.segment_class}: acting-segment-steps per CPU second, "
        f"median of {args.repeats}"
    )
    print(f"{'n':>3} {'Mesa model':>14} {'compiled engine':>16} {'ratio':>8}")
    for n in args.segments:
        run_compiled(0, n_segments=n, algorithm=args.algorithm, max_episodes=1, **params)
        mesa, engine = [], []
        for seed in range(args.repeats):
            mesa.append(measure_mesa(n, args.algorithm, args.steps, seed, **params))
            engine.append(measure_engine(n, args.algorithm, args.episodes, seed, **params))
        m, e = statistics.median(mesa), statistics.median(engine)
        print(f"{n:>3} {m:>14,.0f} {e:>16,.0f} {e / m:>7.0f}×")


if __name__ == "__main__":
    main()
