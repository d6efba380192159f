"""The Multi-Joined Robot in the browser: ``solara run models/mjr/app.py``.

Holds the page (:data:`page`), its components — :func:`ArmView`, :func:`LearningPlots`,
:func:`TrainingPanel` — and the pure drawing functions behind them, :func:`draw_arm` and
:func:`draw_learning`. Figures are matplotlib, drawn anew each render (moving lines need that;
``SpaceRenderer.post_process`` runs once) and sent as PNG, so they need no chart library from a
CDN; Solara's own front end is served locally by the ``solara-assets`` package.
"""

from __future__ import annotations

import math
from pathlib import Path

import solara
from matplotlib import colormaps
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from mesa.visualization import Slider, SolaraViz
from mesa.visualization.utils import force_update, update_counter

from mesa_rtd.persistence import PolicyFileError
from models.mjr.algorithms import ALGORITHMS
from models.mjr.model import MultiJointRobot

#: Colour scale of a segment's |RTD error|.
ERROR_COLORS = colormaps["plasma"]
#: Episodes in the running mean of the success-rate curve.
SUCCESS_WINDOW = 10


def draw_arm(model: MultiJointRobot) -> Figure:
    """The arm over its grid world.

    The target cell is green, the tip's recent trail blue, and each segment coloured by its
    current |RTD error|.
    """
    figure = Figure(figsize=(5.2, 5.2), layout="constrained")
    ax = figure.subplots()
    size, cell = model.world_size, model.grid.cell_size
    for k in range(model.grid_size + 1):
        ax.axhline(k * cell, color="0.92", linewidth=0.5, zorder=0)
        ax.axvline(k * cell, color="0.92", linewidth=0.5, zorder=0)
    column, row = model.target
    ax.add_patch(
        Rectangle((column * cell, row * cell), cell, cell, color="tab:green", alpha=0.5, zorder=1)
    )
    trail = list(model.tip_trail)
    if len(trail) > 1:
        xs, ys = zip(*trail, strict=True)
        ax.plot(xs, ys, color="tab:blue", alpha=0.35, linewidth=1, zorder=2)
    errors = [
        segment.last_rtd_error if segment.learner is not None else math.nan
        for segment in model.segments
    ]
    if model.joint_agent is not None:  # one learner for the whole arm: one error for all
        errors = [model.joint_agent.last_rtd_error] * (model.n_segments - 1) + [math.nan]
    finite = [e for e in errors if math.isfinite(e)]
    scale = Normalize(0.0, max([*finite, 1e-9]))
    joints = model.joint_positions
    for index, error in enumerate(errors):
        (x0, y0), (x1, y1) = joints[index], joints[index + 1]
        color = "0.6" if not math.isfinite(error) else ERROR_COLORS(scale(error))
        ax.plot([x0, x1], [y0, y1], color=color, linewidth=4, solid_capstyle="round", zorder=3)
    xs, ys = zip(*joints, strict=True)
    ax.scatter(xs[:-1], ys[:-1], s=18, color="black", zorder=4)
    ax.scatter([xs[0]], [ys[0]], s=60, marker="s", color="black", zorder=4)  # the fixed root
    ax.scatter([xs[-1]], [ys[-1]], s=30, color="tab:red", zorder=5)  # the tip
    ax.set_xlim(0, size)
    ax.set_ylim(0, size)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    episode = model.episode
    ax.set_title(
        f"{model.algorithm}, episode {episode.episode}, step {episode.steps}"
        f"{' (greedy)' if model.greedy else ''}",
        fontsize=9,
    )
    figure.colorbar(
        _mappable(scale), ax=ax, shrink=0.6, label="segment |RTD error| (grey: no own learner)"
    )
    return figure


def _mappable(scale: Normalize):
    from matplotlib.cm import ScalarMappable

    return ScalarMappable(norm=scale, cmap=ERROR_COLORS)


def draw_learning(model: MultiJointRobot) -> Figure:
    """Per finished episode: mean |RTD error| (the paper's Fig. 8), success rate, steps."""
    frame = model.datacollector.get_model_vars_dataframe()
    figure = Figure(figsize=(5.2, 5.2), layout="constrained")
    axes = figure.subplots(3, 1, sharex=True)
    if len(frame):
        episodes = frame["Episode"]
        axes[0].plot(episodes, frame["MeanRTDError"], color="tab:purple", linewidth=1)
        success = frame["Success"].astype(float).rolling(SUCCESS_WINDOW, min_periods=1).mean()
        axes[1].plot(episodes, success, color="tab:green", linewidth=1)
        axes[2].plot(episodes, frame["Steps"], color="tab:blue", linewidth=1)
    else:
        axes[0].text(0.5, 0.5, "no episode finished yet", ha="center", transform=axes[0].transAxes)
    axes[0].set_ylabel("mean |RTD error|")
    axes[1].set_ylabel(f"success\n({SUCCESS_WINDOW}-episode mean)")
    axes[1].set_ylim(-0.05, 1.05)
    axes[2].set_ylabel("steps")
    axes[2].set_xlabel("episode")
    return figure


@solara.component
def ArmView(model: MultiJointRobot):
    """The arm, redrawn at every step."""
    update_counter.get()
    solara.FigureMatplotlib(draw_arm(model), format="png", bbox_inches="tight")


@solara.component
def LearningPlots(model: MultiJointRobot):
    """The learning curves, redrawn at every step."""
    update_counter.get()
    solara.FigureMatplotlib(draw_learning(model), format="png", bbox_inches="tight")


@solara.component
def TrainingPanel(model: MultiJointRobot):
    """Train without drawing, then watch the learned policy greedily."""
    update_counter.get()
    episodes = solara.use_reactive(100)
    message = solara.use_reactive("")

    def train() -> None:
        start = model.episode.episode
        model.set_greedy(False)  # training explores, whatever was being watched before
        model.run_episodes(episodes.value)
        model.set_greedy(True)
        message.set(
            f"Trained episodes {start}–{model.episode.episode - 1}; "
            "now acting greedily: press Step or Play to watch."
        )
        force_update()

    def toggle_greedy(value: bool) -> None:
        model.set_greedy(value)
        force_update()

    with solara.Card("Training"):
        solara.InputInt("Episodes to train", value=episodes, continuous_update=True)
        solara.Button(f"Train {episodes.value} episodes", on_click=train, color="primary")
        solara.Checkbox(label="Greedy policy (ε = 0)", value=model.greedy, on_value=toggle_greedy)
        if message.value:
            solara.Info(message.value)
    PolicyFilePanel(model)


@solara.component
def PolicyFilePanel(model: MultiJointRobot):
    """Save the learners to a policy file, or load one (saved from an arm like this) to watch."""
    path = solara.use_reactive("out/policy.npz")
    message = solara.use_reactive("")
    failed = solara.use_reactive(False)

    def save() -> None:
        try:
            Path(path.value).parent.mkdir(parents=True, exist_ok=True)
            written = model.save_policy(path.value)
        except OSError as error:
            failed.set(True)
            message.set(f"Could not save: {error}")
            return
        failed.set(False)
        message.set(f"Saved to {written}.")

    def load() -> None:
        try:
            model.load_policy(path.value)
        except (PolicyFileError, OSError) as error:
            failed.set(True)
            message.set(str(error))
            return
        model.set_greedy(True)
        failed.set(False)
        message.set(f"Loaded {path.value}; acting greedily: press Step or Play to watch.")
        force_update()

    with solara.Card("Policy file"):
        solara.InputText("Policy file", value=path, continuous_update=True)
        with solara.Row():
            solara.Button("Save policy", on_click=save)
            solara.Button("Load policy", on_click=load)
        if message.value:
            (solara.Error if failed.value else solara.Info)(message.value)


model_params = {
    "n_segments": Slider("Segments (root … terminal)", value=5, min=2, max=12, step=1),
    "algorithm": {
        "type": "Select",
        "value": "rtd-sarsa-lambda",
        "values": list(ALGORITHMS),
        "label": "Algorithm",
    },
    "alpha": Slider("α learning rate", value=0.1, min=0.01, max=1.0, step=0.01),
    "gamma": Slider("γ discount", value=0.7, min=0.0, max=1.0, step=0.05),
    "trace_decay": Slider("λ trace decay", value=0.9, min=0.0, max=1.0, step=0.05),
    "influence_decay": Slider("influence decay", value=0.6, min=0.0, max=1.0, step=0.05),
    "epsilon": Slider("ε exploration", value=0.1, min=0.0, max=1.0, step=0.01),
    # An integer slider: a text box would hand the model a string seed, which breaks Reset.
    "rng": {"type": "SliderInt", "value": 42, "min": 0, "max": 1000, "step": 1, "label": "Seed"},
    "max_episodes": 10**6,
}

model = MultiJointRobot(n_segments=5, algorithm="rtd-sarsa-lambda", rng=42, max_episodes=10**6)

page = SolaraViz(
    model,
    components=[(ArmView, 0), (LearningPlots, 0), (TrainingPanel, 0)],
    model_params=model_params,
    name="Multi-Joined Robot: Related TD with influence traces",
    play_interval=50,
)
page  # noqa: B018
