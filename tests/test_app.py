"""The Solara page, rendered without a browser (as Mesa's own visualization tests do)."""

import inspect
from typing import ClassVar

import ipyvuetify as v
import numpy as np
import pytest
import solara

from models.mjr import MultiJointRobot
from models.mjr import app as mjr_app


class RecordingRobot(MultiJointRobot):
    """Remembers the keyword arguments of every instance (SolaraViz's Reset makes new ones)."""

    made: ClassVar[list] = []

    def __init__(self, **kwargs):
        RecordingRobot.made.append(kwargs)
        super().__init__(**kwargs)

    # SolaraViz reads the signature to decide what to pass; show it the model's own.
    __init__.__signature__ = inspect.signature(MultiJointRobot.__init__)


def fresh_page(**kwargs):
    model = RecordingRobot(rng=3, max_episodes=10**6, **kwargs)
    page = mjr_app.SolaraViz(
        model,
        components=[
            (mjr_app.ArmView, 0),
            (mjr_app.LearningPlots, 0),
            (mjr_app.TrainingPanel, 0),
        ],
        model_params=mjr_app.model_params,
    )
    # The controls live in SolaraViz's sidebar, which only an AppLayout (as on a served page) shows.
    _, rc = solara.render(solara.AppLayout(children=[page]), handle_error=False)
    return model, rc


def button(rc, label):
    return rc.find(v.Btn, children=[label]).widget


def test_parameters_are_offered():
    _, rc = fresh_page()
    labels = {slider.widget.label for slider in rc.find(v.Slider)}
    for label in [
        "Segments (root … terminal)",
        "α learning rate",
        "γ discount",
        "λ trace decay",
        "influence decay",
        "ε exploration",
        "Seed",
    ]:
        assert label in labels
    algorithm = rc.find(v.Select, label="Algorithm").widget
    assert set(algorithm.items) >= {"rtd-q", "rtd-sarsa-lambda", "jal", "independent-q"}


def test_step_button_advances_the_arm():
    model, rc = fresh_page()
    before = model.joint_positions
    for _ in range(5):
        button(rc, "Step").click()
    assert model.steps == 5
    assert model.joint_positions != before


def test_train_button_trains_then_acts_greedily():
    model, rc = fresh_page(n_segments=4)
    rc.find(v.TextField, label="Episodes to train").widget.v_model = "7"
    button(rc, "Train 7 episodes").click()
    assert model.episode.episode == 8
    assert len(model.datacollector.get_model_vars_dataframe()) == 7
    assert model.greedy
    assert all(agent.policy.epsilon == 0.0 for agent in model.activation.agents)
    rc.find(v.Checkbox, label="Greedy policy (ε = 0)").widget.v_model = False
    assert not model.greedy
    assert all(agent.policy.epsilon == 0.1 for agent in model.activation.agents)
    # a second training after watching greedily explores again while it trains
    model.set_greedy(True)
    seen = []
    run_episodes = model.run_episodes

    def spy(n):
        seen.append(model.greedy)
        return run_episodes(n)

    model.run_episodes = spy
    button(rc, "Train 7 episodes").click()
    assert seen == [False] and model.greedy


def test_reset_builds_a_new_model_with_an_integer_seed():
    model, rc = fresh_page()
    button(rc, "Step").click()
    seed = rc.find(v.Slider, label="Seed").widget
    seed.v_model = 7
    segments = rc.find(v.Slider, label="Segments (root … terminal)").widget
    segments.v_model = 4
    RecordingRobot.made.clear()
    button(rc, "Reset").click()
    assert len(RecordingRobot.made) == 1
    made = RecordingRobot.made[0]
    assert made["rng"] == 7 and type(made["rng"]) is int
    assert made["n_segments"] == 4
    button(rc, "Step").click()  # steps the new model, not the old one
    assert model.steps == 1


def line_colors(figure):
    return [line.get_color() for line in figure.axes[0].lines if line.get_linewidth() == 4]


def test_arm_drawing_has_a_line_per_segment_coloured_by_error():
    model = MultiJointRobot(n_segments=5, rng=0)
    for _ in range(3):
        model.step()
    figure = mjr_app.draw_arm(model)
    colors = line_colors(figure)
    assert len(colors) == 5
    assert colors[-1] == "0.6"  # the terminal segment has no learner
    errors = [segment.last_rtd_error for segment in model.segments[:4]]
    worst = int(np.argmax(errors))
    expected = mjr_app.ERROR_COLORS(1.0)
    assert colors[worst] == pytest.approx(expected)
    # the target patch and the tip's trail (the blue line through every tip so far) are drawn
    assert len(figure.axes[0].patches) == 1
    trail = [line for line in figure.axes[0].lines if line.get_color() == "tab:blue"]
    assert len(trail) == 1 and len(trail[0].get_xdata()) == len(model.tip_trail)


def test_learning_plots_show_finished_episodes():
    model = MultiJointRobot(n_segments=4, rng=0, max_episodes=5, max_episode_steps=50)
    empty = mjr_app.draw_learning(model)
    assert [len(ax.lines) for ax in empty.axes] == [0, 0, 0]
    model.run_model()
    figure = mjr_app.draw_learning(model)
    assert [len(ax.lines[0].get_xdata()) for ax in figure.axes] == [5, 5, 5]


def test_policy_panel_saves_and_loads(tmp_path):
    model, rc = fresh_page(n_segments=4)
    model.run_episodes(5)
    field = rc.find(v.TextField, label="Policy file").widget
    field.v_model = str(tmp_path / "arm.npz")
    button(rc, "Save policy").click()
    assert (tmp_path / "arm.npz").is_file()
    saved = model.learners[0].learner.values.array.copy()
    model.run_episodes(5)
    assert not np.array_equal(model.learners[0].learner.values.array, saved)
    button(rc, "Load policy").click()
    assert np.array_equal(model.learners[0].learner.values.array, saved)
    assert model.greedy
    field.v_model = str(tmp_path / "missing.npz")
    button(rc, "Load policy").click()
    assert "does not exist" in rc.find(v.Alert).widget.children[0]
