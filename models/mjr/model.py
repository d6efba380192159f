"""The Multi-Joined Robot (§4.1 of the paper): an arm whose segments learn to reach a target.

Holds :class:`MultiJointRobot`. Its geometry is a :class:`~models.mjr.world.Arm`, its physics
:mod:`models.mjr.physics` (shared with the compiled engine), its algorithms
:mod:`models.mjr.algorithms`, its episode records :mod:`models.mjr.episodes` and its policy
files :mod:`models.mjr.policy_files`.

One ``step()`` is one time step of the arm: the segments act root→terminal, the terminal
measures the tip, and feedback travels terminal→root. An episode (the paper's steps 1–7) ends on
reaching the target (grand prix) or after ``max_episode_steps``; the arm then returns to its
initial pose. Data are collected once per finished episode.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence
from typing import Any

import mesa
import numpy as np
import pandas as pd
from mesa.experimental.continuous_space import ContinuousSpace

from mesa_rtd import (
    POLICIES,
    DenseQTable,
    JointAgent,
    SparseQTable,
    make_learner,
)
from mesa_rtd.activation import FEEDBACK_REWARDS
from mesa_rtd.influence import check_influence_decay, check_max_distance
from mesa_rtd.policies import EpsilonGreedy, Softmax
from mesa_rtd.td import RULES, TRACE_KINDS, TDLearner
from mesa_rtd.validation import check_choice, check_int, check_real
from models.mjr import physics
from models.mjr.agents import Segment
from models.mjr.algorithms import ALGORITHMS
from models.mjr.episodes import EPISODE_COLUMNS, EpisodeStats, episode_value
from models.mjr.physics import N_ACTIONS, STEP_DEGREES, TURN, point_distance
from models.mjr.policy_files import PolicyFiles
from models.mjr.world import (
    DEFAULT_TARGET_BEARING,
    DEFAULT_TARGET_REACH,
    REWARD_NAMES,
    ROOT_HEADING,
    STATE_ENCODER_NAMES,
    Arm,
    GrandPrixReward,
    LinkOrientation,
    Pose,
    cells_per_side,
)

#: Most segments a JAL arm may have: its 3^(n − 1) composite actions must fit in an int64.
MAX_JOINT_SEGMENTS = 40
#: Most segments any arm may have: building the influence graph's distances is O(n²)
#: (0.7 s at 1,000 segments), and the paper's arms have at most 12.
MAX_SEGMENTS = 1000
#: Most target cells per side.
MAX_GRID_SIZE = 1_000_000
#: Target cells per side when neither ``grid_size`` nor ``cell_size`` is given.
DEFAULT_GRID_SIZE = 20
#: Most Q-values the dense tables of one arm may hold together (all acting segments'
#: n_states × 3): 2^27 float64 values, 1 GiB; their traces take as much again. A pose state
#: over a fine grid of a long arm reaches it (cell_size=0.05 at 12 segments: 4.4 GiB).
MAX_TABLE_VALUES = 2**27
#: Start poses of an episode.
INITIAL_POSES = ("straight", "random")
#: Longest deadlock window (the engine keeps that many tips).
MAX_DEADLOCK_WINDOW = 1_000_000
#: Largest count a compiled engine holds.
MAX_INT64 = 2**63 - 1
#: Seed of :meth:`MultiJointRobot.evaluate`'s generators: ``[EVALUATION_SEED, 0]`` draws the
#: held-out targets, ``[EVALUATION_SEED, 1]`` the evaluation episodes' own draws.
EVALUATION_SEED = 14

__all__ = [
    "DEFAULT_GRID_SIZE",
    "DEFAULT_TARGET_BEARING",
    "DEFAULT_TARGET_REACH",
    "EVALUATION_SEED",
    "INITIAL_POSES",
    "MAX_JOINT_SEGMENTS",
    "MAX_TABLE_VALUES",
    "ROOT_HEADING",
    "MultiJointRobot",
]


class MultiJointRobot(PolicyFiles, mesa.Model):
    """A multi-joint arm whose segments learn, by RTD or a baseline, to reach a target cell.

    Geometry (:class:`~models.mjr.world.Arm`): ``n_segments`` links of ``segment_length``, the
    root link fixed and pointing up from the centre of a square world of side
    ``2 (n_segments + 0.5) segment_length``; every other segment turns about the joint where it
    starts. The reach is the distance from the root's pivot (the end of the root link) to the
    straightened tip, ``(n_segments − 1) segment_length``. The world is divided into
    ``grid_size`` × ``grid_size`` target cells, or into cells of ``cell_size`` segment lengths.

    Args:
        n_segments: All segments, root R and terminal T included (≥ 2); n_segments − 1 of them
            act, so the arm has n_segments − 1 degrees of freedom.
        algorithm: One of :data:`ALGORITHMS`.
        alpha: Learning rate, in (0, 1].
        gamma: Discount, in [0, 1].
        trace_decay: Eligibility discount λ, in [0, 1] (λ algorithms only).
        influence_decay: Influence trace base, in [0, 1]: feedback from distance d weighs
            influence_decay^(d−1) (RTD algorithms only).
        epsilon: Exploration rate of ε-greedy, in [0, 1].
        target: ``None`` for the default cell (about 0.7 of the reach, bearing 45°), a
            ``(column, row)`` cell, or ``"random"`` for a new reachable cell each episode.
        grid_size: Target cells per side of the world (≥ 2); ``None``: 20, or as many as
            ``cell_size`` needs. Giving both ``grid_size`` and ``cell_size`` is refused.
        segment_length: Length of each segment (> 0).
        max_episode_steps: Steps before an episode times out (the paper: 1000).
        max_episodes: Episodes before learning stops.
        rtd_error_limit: Learning also stops after an episode whose mean |RTD error| is below
            this; ``None`` to run all ``max_episodes``.
        rng: Seed or generator; every random draw of the run comes from ``model.rng``.
        max_influence_distance: Farthest influence distance feedback travels (``None``: the
            whole chain; 1: plain RTD of eq. 4–5).
        joint_rule: TD rule of the ``jal`` and ``local-joint`` learners (a name in
            :data:`~mesa_rtd.RULES`).
        traces: ``"accumulating"`` or ``"replacing"`` eligibility traces.
        policy: ``"epsilon-greedy"`` or ``"softmax"``.
        temperature: Softmax temperature (> 0).
        state_encoder: A segment's state: ``"link-orientation"`` (the default,
            :class:`~models.mjr.world.LinkOrientation`), ``"pose"`` (its pivot's grid cell and
            its link's orientation, :class:`~models.mjr.world.Pose`), ``"target-relative"``
            (its link's orientation and the target's bearing and distance from its pivot,
            :class:`~models.mjr.world.TargetRelative`), or an encoder object. The dense
            tables of all segments may hold at most :data:`MAX_TABLE_VALUES` values.
        reward: The step reward: ``"distance"`` (the default,
            :class:`~models.mjr.world.GrandPrixReward`: the distance decrease plus 10 on
            arrival), ``"sparse"`` (10 on arrival, else 0,
            :class:`~models.mjr.world.SparseReward`), ``"step-cost"`` (10 on arrival, else −1,
            :class:`~models.mjr.world.StepCostReward`), or a reward object.
        cell_size: The target cell's side in segment lengths, the same at every
            ``n_segments``: the grid is then ``ceil((2 n_segments + 1) / cell_size)`` cells
            per side from the world's corner (:func:`~models.mjr.world.cells_per_side`), at
            least 2 and at most 1,000,000. ``None``: ``grid_size`` cells per side.
        initial_pose: ``"straight"`` (every episode starts straight up) or ``"random"``:
            each episode starts from a pose drawn from ``model.rng``, every acting segment's
            angle uniform over the 72 headings, drawn again while the tip lies in the target
            cell (after the episode's target is drawn). ``restart_episode`` keeps the
            episode's pose.
        deadlock_window: A timed-out episode is a deadlock if over its last this-many steps the
            tip stayed within one cell size of where it was on average.
        segment_reporters: Also collect each segment's mean |RTD error| per episode (agent
            data; ``batch_run`` then gives one row per segment and episode).
        segment_class: The agent class of the segments: a subclass of
            :class:`~models.mjr.agents.Segment` overriding feedback hooks is a new
            collective-RL rule.
        learner_class: A :class:`~mesa_rtd.TDLearner` subclass to learn with instead of the
            algorithm's own rule (the algorithm still decides the wiring).
        feedback_reward: What a feedback message upstream carries
            (:data:`mesa_rtd.activation.FEEDBACK_REWARDS`): ``"all"``, the step's reward r (every
            agent hears r); ``"terminal"``, reward 0 and the sender's values, so that only the
            segment acting on the terminal learns from r and the others' target is γ·Q_B (§4.1
            step 5). Only RTD algorithms send messages: for the others it changes nothing.
        action_noise: Probability, in [0, 1], that a segment's rotation slips: the rotation it
            performs is then a uniformly random one of the three (possibly the one it chose),
            while it learns from the action it chose (stochastic transitions). Drawn from
            ``model.rng`` as each segment performs, after its choice: one ``random()``, and
            below ``action_noise`` one ``integers(3)``; nothing is drawn at 0.

    The algorithm ``"random"`` acts uniformly at random and learns nothing: its segments draw as
    ε-greedy with ε = 1 does (one ``random()``, one ``integers(3)`` each, root first), whatever
    ``epsilon``, ``policy`` and :meth:`set_greedy`; their values stay 0.0, they give and hear no
    feedback, ``MeanRTDError`` is NaN (no error is measured, so ``rtd_error_limit`` never stops
    it) and ``GuardSteps`` 0.
    """

    def __init__(
        self,
        n_segments: int = 4,
        algorithm: str = "rtd-sarsa-lambda",
        alpha: float = 0.1,
        gamma: float = 0.7,
        trace_decay: float = 0.9,
        influence_decay: float = 0.6,
        epsilon: float = 0.1,
        target: Sequence[int] | str | None = None,
        grid_size: int | None = None,
        segment_length: float = 1.0,
        max_episode_steps: int = 1000,
        max_episodes: int = 500,
        rtd_error_limit: float | None = None,
        rng: Any = None,
        *,
        max_influence_distance: int | None = None,
        joint_rule: str = "q",
        traces: str = "accumulating",
        policy: str = "epsilon-greedy",
        temperature: float = 1.0,
        state_encoder: Any = None,
        reward: Any = None,
        deadlock_window: int = 100,
        segment_reporters: bool = False,
        segment_class: type[Segment] = Segment,
        learner_class: type[TDLearner] | None = None,
        cell_size: float | None = None,
        initial_pose: str = "straight",
        feedback_reward: str = "all",
        action_noise: float = 0.0,
    ) -> None:
        # Every argument is checked before anything is built.
        self.n_segments = check_int("n_segments", n_segments, low=2, high=MAX_SEGMENTS)
        self.algorithm = check_choice("algorithm", algorithm, ALGORITHMS)
        self.algorithm_spec = spec = ALGORITHMS[self.algorithm]
        if spec.wiring.joint and self.n_segments > MAX_JOINT_SEGMENTS:
            raise ValueError(
                f"n_segments={self.n_segments}: jal's composite action has 3^(n_segments − 1) "
                f"values, which a 64-bit generator draws only up to n_segments="
                f"{MAX_JOINT_SEGMENTS}"
            )
        unit = {"low": 0.0, "high": 1.0}
        self.alpha = check_real("alpha", alpha, **unit, low_open=True)
        self.gamma = check_real("gamma", gamma, **unit)
        self.trace_decay = check_real("trace_decay", trace_decay, **unit)
        self.influence_decay = check_influence_decay(influence_decay)
        self.epsilon = check_real("epsilon", epsilon, **unit)
        self.cell_size, self.grid_size = _check_grid(self.n_segments, grid_size, cell_size)
        # Bounded so that the world's coordinates stay far from overflow.
        self.segment_length = check_real(
            "segment_length", segment_length, low=0.0, high=1e6, low_open=True
        )
        # Counts a compiled engine keeps in 64-bit integers.
        self.max_episode_steps = check_int(
            "max_episode_steps", max_episode_steps, low=1, high=MAX_INT64
        )
        self.max_episodes = check_int("max_episodes", max_episodes, low=1, high=MAX_INT64)
        self.rtd_error_limit = (
            None
            if rtd_error_limit is None
            else check_real("rtd_error_limit", rtd_error_limit, low=0.0)
        )
        self.max_influence_distance = check_max_distance(
            max_influence_distance, "max_influence_distance"
        )
        self.joint_rule = check_choice("joint_rule", joint_rule, RULES)
        self.traces = check_choice("traces", traces, TRACE_KINDS)
        self.policy_name = check_choice("policy", policy, POLICIES)
        self.temperature = check_real("temperature", temperature, low=0.0, low_open=True)
        # The engine keeps the last deadlock_window tips in arrays.
        self.deadlock_window = check_int(
            "deadlock_window", deadlock_window, low=1, high=MAX_DEADLOCK_WINDOW
        )
        if not isinstance(segment_reporters, bool):
            raise TypeError(f"segment_reporters must be True or False, got {segment_reporters!r}")
        if not (isinstance(segment_class, type) and issubclass(segment_class, Segment)):
            raise TypeError(f"segment_class must be a subclass of Segment, got {segment_class!r}")
        if learner_class is not None and not (
            isinstance(learner_class, type) and issubclass(learner_class, TDLearner)
        ):
            raise TypeError(
                f"learner_class must be a subclass of mesa_rtd.TDLearner, got {learner_class!r}"
            )
        self.feedback_reward = check_choice("feedback_reward", feedback_reward, FEEDBACK_REWARDS)
        self.action_noise = check_real("action_noise", action_noise, **unit)
        #: Whether the learners learn (false for the ``"random"`` algorithm).
        self.learns = spec.wiring.learns
        self.segment_class = segment_class
        self.learner_class = learner_class
        self.initial_pose = check_choice("initial_pose", initial_pose, INITIAL_POSES)
        self.random_pose = self.initial_pose == "random"
        #: The names the encoder and reward were given by (None for an object).
        self.state_encoder_name = _name("state_encoder", state_encoder, STATE_ENCODER_NAMES)
        self.reward_name = _name("reward", reward, REWARD_NAMES)
        if self.state_encoder_name is not None:
            self.state_encoder = STATE_ENCODER_NAMES[state_encoder](self.grid_size)
        else:
            self.state_encoder = LinkOrientation() if state_encoder is None else state_encoder
        if self.reward_name is not None:
            self.reward_function = REWARD_NAMES[reward]()
        else:
            self.reward_function = GrandPrixReward() if reward is None else reward
        if not callable(self.state_encoder) or not hasattr(self.state_encoder, "n_states"):
            raise TypeError("state_encoder must be callable as (model, index) and have n_states")
        if not callable(self.reward_function):
            raise TypeError("reward must be callable as (previous_distance, distance, reached)")
        if isinstance(self.state_encoder, Pose) and self.state_encoder.grid_size != self.grid_size:
            raise ValueError(
                f"state_encoder={self.state_encoder!r} is for another grid: this arm has "
                f"{self.grid_size} cells per side (state_encoder='pose' builds the right one)"
            )
        self._check_table_size()

        self.arm = arm = Arm(self.n_segments, self.segment_length, self.grid_size, self.cell_size)
        self.reach, self.world_size, self.grid = arm.reach, arm.world_size, arm.grid
        self.base, self.pivot = arm.base, arm.pivot
        self.random_target = isinstance(target, str) and target == "random"
        fixed_target = None if self.random_target else arm.check_target(target)
        if self.random_target and not arm.other_cell_reachable():
            raise ValueError(
                f"target='random' needs a reachable cell other than the start cell; with "
                f"grid_size={self.grid_size} the {self.n_segments}-segment arm has none"
            )

        super().__init__(rng=rng)

        self.space = ContinuousSpace(
            [[0.0, self.world_size], [0.0, self.world_size]],
            torus=False,
            random=self.random,
            n_agents=self.n_segments,
        )
        self.headings: list[int] = list(arm.initial_headings)
        self.step_rotations: list[int] = [0] * self.n_segments
        self.previous_distance = math.nan
        self.step_reward = math.nan
        self._build_learners()
        self.tip_trail: deque[tuple[float, float]] = deque(maxlen=max(self.deadlock_window, 50))
        self.target = fixed_target if fixed_target is not None else arm.draw_target(self.rng)
        self._start_episode(1, new_target=False, new_pose=True)

        reporters = {
            column: [episode_value, [self, name]] for column, name in EPISODE_COLUMNS.items()
        }
        agent_reporters = {"RTDError": "rtd_error"} if segment_reporters else None
        self.datacollector = mesa.DataCollector(
            model_reporters=reporters, agent_reporters=agent_reporters
        )

    def _check_table_size(self) -> None:
        """Refuse dense tables beyond :data:`MAX_TABLE_VALUES` (JAL's table is sparse)."""
        if self.algorithm_spec.wiring.joint:
            return
        n_states = self.state_encoder.n_states
        values = n_states * N_ACTIONS * (self.n_segments - 1)
        if values > MAX_TABLE_VALUES:
            raise ValueError(
                f"state_encoder={self.state_encoder_name or self.state_encoder!r}: "
                f"{self.n_segments - 1} dense Q-tables of {n_states:,} states × {N_ACTIONS} "
                f"actions would take {values * 8 / 2**30:.1f} GiB, more than the "
                f"{MAX_TABLE_VALUES * 8 / 2**30:g} GiB bound; use coarser cells (grid_size, "
                "cell_size) or fewer segments"
            )

    def _build_learners(self) -> None:
        spec = self.algorithm_spec
        self.policy = policy = (
            EpsilonGreedy(1.0)  # the "random" algorithm: uniform actions, drawn as ε-greedy's
            if not self.learns
            else Softmax(self.temperature)
            if self.policy_name == "softmax"
            else EpsilonGreedy(self.epsilon)
        )
        self.greedy = False
        acting = self.n_segments - 1

        def learner(values: Any) -> TDLearner:
            parameters = {"alpha": self.alpha, "gamma": self.gamma}
            parameters |= {"trace_decay": self.trace_decay, "traces": self.traces}
            if self.learner_class is not None:
                return self.learner_class(values, **parameters)
            return make_learner(spec.learner_rule(self.joint_rule), values, **parameters)

        joint = spec.wiring.joint
        self.segments: list[Segment] = [
            self.segment_class(
                self,
                index,
                learner=None if joint or index == acting else learner(self._dense_table()),
                policy=None if joint or index == acting else policy,
                influence_decay=self.influence_decay,
            )
            for index in range(self.n_segments)
        ]
        self.joint_agent: JointAgent | None = None
        if joint:
            self.joint_agent = JointAgent(
                self,
                self.segments[:acting],
                N_ACTIONS,
                learner=learner(SparseQTable(N_ACTIONS**acting)),
                policy=policy,
            )
        agents = [self.joint_agent] if joint else self.segments
        self.activation = spec.activation(
            agents, self.max_influence_distance, feedback_reward=self.feedback_reward
        )

    def _dense_table(self) -> DenseQTable:
        return DenseQTable(self.state_encoder.n_states, N_ACTIONS)

    # -------------------------------------------------------------- geometry
    def performed_action(self, action: int) -> int:
        """The action a segment that chose ``action`` performs: with ``action_noise`` it slips.

        Draws from ``model.rng`` only when ``action_noise > 0``
        (:func:`models.mjr.physics.slip_action`).
        """
        if self.action_noise > 0.0:
            return physics.slip_action(self.rng, action, self.action_noise, N_ACTIONS)
        return action

    def rotate(self, index: int, steps: int) -> None:
        """Segment ``index`` turns every following segment by ``steps`` × 5°.

        The root (index 0) turns S1…T; the terminal turns nothing, so ``index`` must be below
        ``n_segments − 1``.
        """
        if steps:
            physics.rotate(self.headings, index, steps, TURN)
            self.step_rotations[index] += steps
            if index == 0:
                self.episode.root_rotation += abs(steps) * STEP_DEGREES

    @property
    def joint_positions(self) -> list[tuple[float, float]]:
        """Start of every segment and the tip, for the current pose."""
        return self.arm.points(self.headings)

    @property
    def joint_angles(self) -> list[int]:
        """Rotation of each acting segment (relative to the link before), in 5° steps."""
        h = self.headings
        return [(h[i + 1] - h[i]) % TURN for i in range(self.n_segments - 1)]

    def update_pose(self) -> tuple[float, float]:
        """Move the segments' space positions to the current headings; returns the tip."""
        # One bulk write: assigning each agent's position bounds-checks every one, and these
        # joints are inside the world by construction.
        self.tip = self.arm.place(self.headings, self.space.agent_positions)
        return self.tip

    _update_pose = update_pose  # its former name

    def distance_to_target(self, point: tuple[float, float] | None = None) -> float:
        """Distance from ``point`` (default: the tip) to the target cell's centre."""
        x, y = self.tip if point is None else point
        cx, cy = self.grid.center(self.target)
        return point_distance(x, y, cx, cy)

    def reward_without(self, index: int) -> float:
        """The reward this step would have given had segment ``index`` not rotated.

        The counterfactual of difference rewards: the rest of the arm's rotations this step
        stand, segment ``index``'s is undone. Valid after the segments acted in a step.
        """
        headings = list(self.headings)
        physics.rotate(headings, index, -self.step_rotations[index], TURN)
        tip = self.arm.tip(headings)
        reached = self.grid.cell_of(*tip) == self.target
        return self.reward_function(self.previous_distance, self.distance_to_target(tip), reached)

    def reached(self) -> bool:
        """Whether the tip is in the target cell."""
        return self.grid.cell_of(*self.tip) == self.target

    # -------------------------------------------------------------- episodes
    def _start_episode(self, number: int, new_target: bool = True, new_pose: bool = True) -> None:
        # The target first: a random start pose must keep its tip out of the target cell.
        if self.random_target and new_target:
            self.target = self.arm.draw_target(self.rng)
        if new_pose:
            self.episode_headings = (
                self.arm.draw_pose(self.rng, self.target)
                if self.random_pose
                else self.arm.initial_headings
            )
        self.headings[:] = self.episode_headings
        self.update_pose()
        self.episode = EpisodeStats(episode=number)
        self.episode.final_distance = self.distance_to_target()
        self._episode_start_tip = self.tip
        self.tip_trail.clear()
        self.tip_trail.append(self.tip)
        for agent in (*self.segments, self.joint_agent):
            if agent is not None:
                agent.reset_episode_error()
        self._guard_mark = self._guard_steps()

    def _guard_steps(self) -> int:
        return sum(agent.learner.guard_steps for agent in self.activation.agents)

    def is_deadlock(self) -> bool:
        """Whether the tip stayed within one cell size of its mean over the last window.

        The window is the last ``deadlock_window`` steps; :func:`models.mjr.physics.is_deadlock`.
        """
        trail = list(self.tip_trail)[-self.deadlock_window :]
        xs = [p[0] for p in trail]
        ys = [p[1] for p in trail]
        return physics.is_deadlock(xs, ys, 0, len(trail), self.grid.cell_size)

    _is_deadlock = is_deadlock  # its former name

    def _finish_episode(self, reached: bool) -> None:
        stats = self.episode
        stats.success = reached
        stats.deadlock = not reached and self.is_deadlock()
        stats.guard_steps = self._guard_steps() - self._guard_mark
        stats.straight_distance = point_distance(*self._episode_start_tip, *self.tip)
        self.last_episode = stats
        self.datacollector.collect(self)
        self.activation.end_episode()
        if stats.episode >= self.max_episodes or (
            self.rtd_error_limit is not None and stats.mean_rtd_error < self.rtd_error_limit
        ):
            self.running = False
        self._start_episode(stats.episode + 1)

    def step(self) -> None:
        """One time step: act root→terminal, measure, feed back terminal→root."""
        if not self.running:
            return
        stats = self.episode
        previous_tip = self.tip
        previous_distance = self.previous_distance = stats.final_distance
        self.step_rotations = [0] * self.n_segments
        self.activation.act()
        tip = self.update_pose()
        distance = self.distance_to_target()
        reached = self.reached()
        reward = self.step_reward = self.reward_function(previous_distance, distance, reached)
        if self.learns:
            stats.rtd_error_sum += self.activation.feed_back(reward, terminal=reached)
        else:
            stats.rtd_error_sum = math.nan  # no learner, no RTD error
        stats.steps += 1
        stats.final_distance = distance
        stats.path_length += point_distance(*previous_tip, *tip)
        self.tip_trail.append(tip)
        if reached or stats.steps >= self.max_episode_steps:
            self._finish_episode(reached)

    def run_episodes(self, n: int) -> None:
        """Run ``n`` more episodes (or until learning stops)."""
        target = self.episode.episode + n
        while self.running and self.episode.episode < target:
            self.step()

    def set_greedy(self, greedy: bool = True) -> None:
        """Act greedily (ε = 0) to watch the learned policy, or return to the configured policy.

        Learning goes on either way; only exploration stops. The ``"random"`` algorithm has
        nothing to be greedy about and keeps acting at random.
        """
        policy = EpsilonGreedy(0.0) if greedy and self.learns else self.policy
        for agent in self.activation.agents:
            agent.policy = policy
        self.greedy = bool(greedy)

    # ------------------------------------------------------------- evaluation
    def evaluate(
        self, targets: Sequence[Sequence[int]] | None = None, episodes: int = 20
    ) -> pd.DataFrame:
        """Greedy episodes on held-out target cells, leaving what was learned as it was.

        Made for any-target learning (``target="random"`` with a state that sees the target),
        and allowed for a fixed-target model too: it then shows how its policy, learned for one
        cell, does elsewhere (``targets=[model.target]`` evaluates it on its own cell). An
        analysis method of the Mesa model only; the compiled engine has no counterpart.

        Each episode starts from the initial pose, and the learning agents act greedily (ε = 0,
        ties broken at random; the ``"random"`` algorithm keeps acting at random) until the tip
        reaches the episode's target or ``max_episode_steps`` pass; ``action_noise`` applies as
        in training. Nothing learns: no feedback is given and no learner starts a pair, so the
        Q-values, traces and current pairs, the episode under way (pose, target, figures), the
        episode counter, the data collector's rows and ``model.rng`` are as they were (its
        random draws come from generators of their own, seeded from :data:`EVALUATION_SEED`,
        so the same learners give the same frame).

        Args:
            targets: The cells, ``(column, row)`` each, checked as ``target`` is; episode k aims
                at ``targets[k % len(targets)]``. ``None``: ``episodes`` cells drawn as
                ``target="random"`` draws them (the tip's cell in a uniformly random pose, never
                the start cell) from a generator seeded ``[EVALUATION_SEED, 0]``: the same cells
                for every model of this geometry, independent of the training's draws, with no
                cell excluded (a training target may come up again).
            episodes: How many episodes (≥ 1).

        Returns:
            One row per episode: ``target`` (the ``(column, row)`` cell), ``Steps`` (int) and
            ``Success`` (bool).

        Raises:
            ValueError: Naming ``targets`` (and the cell) or ``episodes``.
            TypeError: For a ``targets`` or ``episodes`` of the wrong type.
        """
        episodes = check_int("episodes", episodes, low=1, high=MAX_INT64)
        cells = self._evaluation_targets(targets, episodes)
        agents = self.activation.agents
        simultaneous = self.activation.simultaneous
        policy = EpsilonGreedy(0.0) if self.learns else self.policy
        saved = (
            list(self.headings), self.target, self.episode, self.step_rotations,
            self.previous_distance, self.step_reward, self.rng,
        )  # fmt: skip
        rows: list[tuple[tuple[int, int], int, bool]] = []
        try:
            self.rng = rng = np.random.default_rng([EVALUATION_SEED, 1])
            for k in range(episodes):
                self.target = cells[k % len(cells)]
                self.headings[:] = self.arm.initial_headings
                self.update_pose()
                self.episode = EpisodeStats()  # rotate() counts the root's turns here
                steps, reached = 0, False
                while not reached and steps < self.max_episode_steps:
                    self.step_rotations = [0] * self.n_segments
                    # As activation.act() does, without TDLearner.start: no pair, no trace.
                    if simultaneous:
                        actions = [
                            policy.select(agent.learner.values, agent.observe(), rng)[0]
                            for agent in agents
                        ]
                        for agent, action in zip(agents, actions, strict=True):
                            agent.perform(action)
                    else:
                        for agent in agents:
                            agent.perform(
                                policy.select(agent.learner.values, agent.observe(), rng)[0]
                            )
                    self.update_pose()
                    steps += 1
                    reached = self.reached()
                rows.append((self.target, steps, reached))
        finally:
            (
                self.headings[:], self.target, self.episode, self.step_rotations,
                self.previous_distance, self.step_reward, self.rng,
            ) = saved  # fmt: skip
            self.update_pose()
        frame = pd.DataFrame(rows, columns=["target", "Steps", "Success"])
        return frame.astype({"Steps": np.int64, "Success": bool})

    def _evaluation_targets(self, targets: Any, episodes: int) -> list[tuple[int, int]]:
        """The cells of :meth:`evaluate`, checked."""
        if targets is None:
            if not self.arm.other_cell_reachable():
                raise ValueError(
                    f"targets=None draws cells other than the start cell; with grid_size="
                    f"{self.grid_size} the {self.n_segments}-segment arm has none: give targets"
                )
            rng = np.random.default_rng([EVALUATION_SEED, 0])
            return [self.arm.draw_target(rng) for _ in range(episodes)]
        if isinstance(targets, str) or not isinstance(targets, Iterable):
            raise TypeError(
                f"targets must be None or a list of (column, row) cells, got {targets!r}"
            )
        targets = list(targets)
        if not targets:
            raise ValueError("targets must hold at least one (column, row) cell, or be None")
        cells = []
        for k, cell in enumerate(targets):
            if cell is None or isinstance(cell, str):
                raise ValueError(f"targets[{k}] must be a (column, row) cell, got {cell!r}")
            try:
                cells.append(self.arm.check_target(cell))
            except (TypeError, ValueError) as error:
                raise type(error)(f"targets[{k}]: {error}") from None
        return cells

    def restart_episode(self) -> None:
        """Start the current episode over from its initial pose (traces cleared, same target).

        With ``initial_pose="random"`` that is the pose the episode started from.
        """
        self.activation.end_episode()
        self._start_episode(self.episode.episode, new_target=False, new_pose=False)

    @property
    def learners(self) -> list:
        """The learning agents, root first."""
        return list(self.activation.acting_order())


def _name(parameter: str, value: Any, names: dict[str, Any]) -> str | None:
    """``value`` if it is one of ``names``; ``None`` for ``None`` or an object; else refused."""
    if isinstance(value, str):
        if value not in names:
            raise ValueError(
                f"{parameter} must be one of {', '.join(map(repr, names))} or an object; "
                f"got {value!r}"
            )
        return value
    return None


def _check_grid(n_segments: int, grid_size: Any, cell_size: Any) -> tuple[float | None, int]:
    """``(cell_size, grid_size)`` after checking them: the grid's cells per side either way.

    Raises:
        ValueError: Naming ``grid_size`` or ``cell_size``; both given is refused, since the
            two would set the same grid (and a sweep crossing them would run duplicates).
    """
    if cell_size is None:
        size = DEFAULT_GRID_SIZE if grid_size is None else grid_size
        return None, check_int("grid_size", size, low=2, high=MAX_GRID_SIZE)
    if grid_size is not None:
        raise ValueError(
            f"grid_size={grid_size!r} and cell_size={cell_size!r} both set the target grid; "
            "give only one of them"
        )
    cell_size = check_real("cell_size", cell_size, low=0.0, low_open=True)
    side = 2 * n_segments + 1  # the world's side in segment lengths
    if side / cell_size > MAX_GRID_SIZE:
        raise ValueError(
            f"cell_size={cell_size!r} would make more than {MAX_GRID_SIZE:,} cells per side "
            f"of the {n_segments}-segment arm's world; it must be at least {side / MAX_GRID_SIZE:g}"
        )
    count = cells_per_side(n_segments, cell_size)
    if count < 2:
        raise ValueError(
            f"cell_size={cell_size!r} leaves the {n_segments}-segment arm's world (side {side} "
            f"segment lengths) fewer than 2 cells per side; it must be below {side}"
        )
    return cell_size, count
