"""Fixtures shared by the tests of :mod:`batch`."""

import pandas as pd
import pytest


@pytest.fixture
def easy_episodes():
    """A factory of a sweep's rows in which every run succeeds in every episode, straight on.

    ``easy_episodes(seeds=10, algorithms=("rtd-q", "rtd-sarsa-lambda", "jal"), episodes=30)``
    gives one row per run and episode, for arms of 3 and 4 segments.
    """
    return episode_rows


def episode_rows(seeds=10, algorithms=("rtd-q", "rtd-sarsa-lambda", "jal"), episodes=30):
    rows = []
    run = 0
    for algorithm in algorithms:
        for n in (3, 4):
            for seed in range(seeds):
                for episode in range(1, episodes + 1):
                    rows.append(
                        {
                            "run": run,
                            "algorithm": algorithm,
                            "n_segments": n,
                            "seed": seed,
                            "Episode": episode,
                            "Steps": 5,
                            "Success": True,
                            "Deadlock": False,
                            "MeanRTDError": 0.5 / episode,
                            "FinalDistance": 0.0,
                            # straight to the target, up to rounding on either side of 1
                            "PathLength": 0.3 * 3 if seed % 2 else 0.9,
                            "StraightDistance": 0.9,
                            "RootRotation": 10.0,
                        }
                    )
                run += 1
    return pd.DataFrame(rows)
