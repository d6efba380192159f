"""The comparison's figures: error bars that go up, drawn for sweeps where every run converged."""

from matplotlib.collections import LineCollection

from batch import analysis, figures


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
    # 2 arm sizes × (3 algorithms × 5 panels + the 2 RTD variants × 2 behaviour panels)
    assert len(bars) == 2 * (3 * 5 + 2 * 2)
    for (_, low), (_, high) in bars:  # each error bar goes from its low end up to its high end
        assert low <= high
    assert set(figures.make_figures(frame, runs)) == {
        "fig8_rtd_error",
        "success_convergence",
        "deadlock",
        "behaviour",
    }
