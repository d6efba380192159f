"""One colour per learner across every figure: the palette, and the figure modules that use it."""

import ast
from pathlib import Path

from matplotlib.colors import to_rgba

from mesa_rtd_batch import analysis, figures, palette
from mesa_rtd_models.mjr import ALGORITHMS

BATCH = Path(figures.__file__).parent


def _figure_modules() -> list[Path]:
    """The batch modules that draw a matplotlib Figure."""
    return sorted(path for path in BATCH.glob("*.py") if "Figure(" in path.read_text())


def test_every_figure_module_takes_its_colours_from_the_palette():
    modules = _figure_modules()
    assert {path.name for path in modules} >= {"figures.py", "long_arms.py", "any_target.py"}
    for path in modules:
        tree = ast.parse(path.read_text())
        imported = {
            alias.name
            for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and node.module == "mesa_rtd_batch"
            for alias in node.names
        }
        assert "palette" in imported, f"{path.name} does not use mesa_rtd_batch.palette"
        # No colour map or named colour of its own: a learner's colour is the palette's.
        for node in ast.walk(tree):
            if isinstance(node, ast.Name | ast.Attribute):
                name = node.id if isinstance(node, ast.Name) else node.attr
                assert name not in {"colormaps", "get_cmap", "tab10", "tab20"}, path.name
            if isinstance(node, ast.keyword) and node.arg in {"color", "c"}:
                fixed = isinstance(node.value, ast.Constant)
                assert not fixed or node.value.value in {"grey", "gray"}, (
                    f"{path.name}:{node.lineno}: a colour of its own, {node.value.value!r}"
                )


def test_every_registered_algorithm_has_its_own_colour():
    colours = [palette.colour(name) for name in ALGORITHMS]
    assert len(set(colours)) == len(colours)
    assert palette.colour("jal") == (0.0, 0.0, 0.0)


def test_a_learner_and_its_matched_control_share_colour_and_marker_not_dashes():
    learners = [
        "rtd-q",
        "rtd-q max_influence_distance=0",
        "rtd-q bootstrap=next-decision",
        "rtd-q max_influence_distance=0 bootstrap=next-decision",
    ]
    styles = [palette.style(name, learners) for name in learners]
    assert len({style["color"] for style in styles}) == 1  # one algorithm, one colour
    assert [style["linestyle"] for style in styles] == ["-", "--", "-", "--"]
    assert styles[0]["marker"] == styles[1]["marker"] != styles[2]["marker"]
    assert styles[2]["marker"] == styles[3]["marker"]


def test_a_learner_has_the_same_colour_in_every_figure_of_a_sweep(easy_episodes):
    frame = easy_episodes()
    runs = analysis.per_run(frame)
    drawn = figures.make_figures(frame, runs)
    seen: dict[str, set] = {}
    for figure in drawn.values():
        for ax in figure.axes:
            for line in ax.get_lines():
                label = line.get_label()
                if label.startswith("_"):  # matplotlib's unnamed parts (error bar caps)
                    continue
                seen.setdefault(label.removesuffix(" ×k"), set()).add(to_rgba(line.get_color()))
    assert set(seen) >= set(runs["algorithm"])
    for learner, colours in seen.items():
        assert colours == {to_rgba(palette.colour(learner))}, learner
