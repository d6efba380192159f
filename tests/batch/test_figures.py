"""The comparison's figures: error bars that go up, drawn for sweeps where every run converged."""

import pandas as pd
from matplotlib.collections import LineCollection

from mesa_rtd_batch import analysis, figures


def test_figures_of_a_sweep_in_which_every_run_converged(easy_episodes):
    frame = easy_episodes()
    runs = analysis.per_run(frame)
    assert runs["converged"].all() and not runs["deadlocked"].any()
    assert (runs["straightness"] < 1).any()  # a rounding error below the measure's range
    variants = figures.with_variants(runs, runs)
    # each raised "'yerr' must not contain negative values"
    drawn = [
        figures.success_and_convergence(variants),
        figures.deadlock_rate(variants),
        figures.behaviour(variants),
        figures.rtd_error_per_episode(frame),
    ]
    bars = [
        segment
        for figure in drawn
        for ax in figure.axes
        for collection in ax.collections
        if isinstance(collection, LineCollection)
        for segment in collection.get_segments()
    ]
    # 2 arm sizes × (3 algorithms × 2 barred panels: success, Kaplan–Meier median; the share
    # converged is drawn without bars, and no episode or run deadlocked, so the deadlock figure
    # draws no line but says "none" + the 2 RTD variants × 2 behaviour panels)
    assert len(bars) == 2 * (3 * 2 + 2 * 2)
    (deadlock,) = drawn[1].axes
    assert not deadlock.lines and [t.get_text() for t in deadlock.texts] == ["none deadlocked"]
    for (_, low), (_, high) in bars:  # each error bar goes from its low end up to its high end
        assert low <= high
    assert set(figures.make_figures(frame, runs)) == {
        "fig8_rtd_error",
        "success_convergence",
        "deadlock",
        "behaviour",
        "convergence_km",  # the sweep holds no coordinating learner with its control
    }


def test_many_learners_are_drawn_as_heatmaps_that_label_each_cell(easy_episodes):
    from mesa_rtd_batch import palette

    algorithms = (
        "random", "independent-q", "local-joint", "hysteretic-q", "lenient-q", "distributed-q",
        "difference-rewards", "jal", "rtd-q", "rtd-hysteretic-q", "rtd-sarsa-lambda",
        "rtd-watkins-q-lambda", "rtd-peng-q-lambda",
    )  # fmt: skip
    assert len(algorithms) > figures.MAX_LINES  # 25 lines lay on each other in the variants
    runs = analysis.per_run(easy_episodes(seeds=4, algorithms=algorithms, episodes=30))
    never = runs["algorithm"] == "random"
    runs.loc[never, "success_rate"] = 0.25
    runs.loc[never, "converged"] = False
    runs.loc[runs["algorithm"] == "jal", "success_rate"] = 0.999
    drawn = figures.success_and_convergence(runs)
    success, median, share = drawn.axes
    learners = sorted(algorithms)
    for ax in drawn.axes:
        assert ax.images and not ax.lines  # a heatmap, no curves
        assert [t.get_text() for t in ax.get_xticklabels()] == ["3", "4"]
    ticks = success.get_yticklabels()
    assert [t.get_text() for t in ticks] == learners
    assert [t.get_color() for t in ticks] == [palette.colour(name) for name in learners]
    row = learners.index("random")

    def cells(ax):  # the labels of each row, by row (two sizes each)
        by_row = {}
        for text in ax.texts:
            by_row.setdefault(round(text.get_position()[1]), []).append(text.get_text())
        return by_row

    assert cells(success)[row] == [".25", ".25"]
    assert cells(median)[row] == ["—", "—"]  # never converged: the median is not reached
    assert cells(share)[row] == ["0", "0"]
    assert cells(success)[learners.index("jal")] == [".99", ".99"]  # "1" only where it is 1
    others = [k for k in range(len(learners)) if learners[k] not in ("random", "jal")]
    assert all(cells(success)[k] == ["1", "1"] for k in others)
    assert len(success.texts) == len(learners) * 2

    # A rate is drawn on 0…1 whatever a panel holds: every episode deadlocked is the top
    # colour, not the bottom of a panel's own range (the tester's all-deadlocked sweep).
    runs["deadlock_rate"] = 1.0
    runs["deadlocked"] = True
    for ax in figures.deadlock_rate(runs).axes:
        (image,) = ax.images
        assert (image.norm.vmin, image.norm.vmax) == (0.0, 1.0)
    # One arm size: each panel still as wide as its title.
    one = figures.success_and_convergence(runs[runs["n_segments"] == 3])
    assert one.get_figwidth() >= 4.6 + 3 * 3.0


def test_a_sweep_of_several_tasks_gets_a_row_of_panels_per_task(easy_episodes):
    frame = easy_episodes(seeds=3, algorithms=("rtd-q", "independent-q"), episodes=30)
    frame["reward"] = frame["seed"].map(lambda seed: "sparse" if seed % 2 else "distance")
    frame["max_influence_distance"] = None
    limited = frame[frame["algorithm"] == "rtd-q"].copy()
    limited["max_influence_distance"] = 1
    limited["run"] += frame["run"].max() + 1
    frame = pd.concat([frame, limited], ignore_index=True)
    runs = analysis.per_run(frame)
    labelled = figures.with_variants(runs, runs)
    # Learners name their non-default learner parameters only; tasks the other swept ones.
    assert set(labelled["variant"]) == {
        "rtd-q",
        "independent-q",
        "rtd-q max_influence_distance=1",
    }
    assert set(labelled["task"]) == {"reward=distance", "reward=sparse"}
    drawn = figures.make_figures(frame, runs)
    success = drawn["success_convergence"]
    shown = [ax for ax in success.axes if ax.get_visible() and ax.get_title()]
    assert sorted({ax.get_title() for ax in shown}) == ["reward=distance", "reward=sparse"]
    assert len(success.axes) == 2 * 3
    (legend,) = success.legends  # one for the figure, naming learners
    assert {text.get_text() for text in legend.get_texts()} == set(labelled["variant"])
    titles = [ax.get_title() for ax in drawn["fig8_rtd_error"].axes if ax.get_visible()]
    assert any(title.startswith("reward=sparse,\n4 segments") for title in titles)


def test_the_same_figure_is_saved_as_the_same_bytes(easy_episodes, tmp_path):
    frame = easy_episodes()
    runs = analysis.per_run(frame)
    first, second = tmp_path / "first", tmp_path / "second"
    for out in (first, second):
        figures.write_figures(frame, runs, out)
    for path in sorted(first.iterdir()):
        assert path.read_bytes() == (second / path.name).read_bytes(), path.name
