"""The Multi-Joined Robot (§4.1 of the paper): an arm whose segments learn to reach a target.

Holds :class:`MultiJointRobot`; the algorithms it wires are in :mod:`models.mjr.algorithms`, its
episode records in :mod:`models.mjr.episodes`.

One ``step()`` is one time step of the arm: the segments act root→terminal, the terminal
measures the tip, and feedback travels terminal→root. An episode (the paper's steps 1–7) ends on
reaching the target (grand prix) or after ``max_episode_steps``; the arm then returns to its
initial pose. Data are collected once per finished episode.
"""

from __future__ import annotations

import math
import os
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mesa
from mesa.experimental.continuous_space import ContinuousSpace

from mesa_rtd import (
    POLICIES,
    DenseQTable,
    InfluenceActivation,
    InfluenceGraph,
    JointAgent,
    SparseQTable,
    make_learner,
)
from mesa_rtd._validation import check_choice, check_int, check_real
from mesa_rtd.influence import check_influence_decay, check_max_distance
from mesa_rtd.persistence import (
    PolicyFileError,
    read_document,
    restore_learners,
    save_learners,
)
from mesa_rtd.policies import EpsilonGreedy, Softmax
from mesa_rtd.td import RULES, TRACE_KINDS, TDLearner
from models.mjr.agents import Segment
from models.mjr.algorithms import ALGORITHMS
from models.mjr.episodes import EPISODE_COLUMNS, EpisodeStats, episode_value
from models.mjr.world import (
    ROTATIONS,
    STEP_DEGREES,
    TURN,
    GrandPrixReward,
    LinkOrientation,
    TargetGrid,
    forward_kinematics,
    point_distance,
)

#: Most segments a JAL arm may have: its 3^(n − 1) composite actions must fit in an int64.
MAX_JOINT_SEGMENTS = 40
#: Heading of the root link: straight up.
ROOT_HEADING = TURN // 4
#: Bearing of the default target from the root's pivot, in degrees counter-clockwise from +x.
DEFAULT_TARGET_BEARING = 45.0
#: Fraction of the reach at which the default target lies.
DEFAULT_TARGET_REACH = 0.7


class MultiJointRobot(mesa.Model):
    """A multi-joint arm whose segments learn, by RTD or a baseline, to reach a target cell.

    Geometry: ``n_segments`` links of ``segment_length``, the root link fixed and pointing up
    from the centre of a square world of side ``2 (n_segments + 0.5) segment_length``; every
    other segment turns about the joint where it starts. The reach is the distance from the
    root's pivot (the end of the root link) to the straightened tip, ``(n_segments − 1)
    segment_length``. The world is divided into ``grid_size`` × ``grid_size`` target cells.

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
        grid_size: Target cells per side of the world (≥ 2).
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
        state_encoder: A segment's state (default :class:`~models.mjr.world.LinkOrientation`).
        reward: The step reward (default :class:`~models.mjr.world.GrandPrixReward`).
        deadlock_window: A timed-out episode is a deadlock if over its last this-many steps the
            tip stayed within one cell size of where it was on average.
        segment_reporters: Also collect each segment's mean |RTD error| per episode (agent
            data; ``batch_run`` then gives one row per segment and episode).
        segment_class: The agent class of the segments: a subclass of
            :class:`~models.mjr.agents.Segment` overriding feedback hooks is a new
            collective-RL rule.
        learner_class: A :class:`~mesa_rtd.TDLearner` subclass to learn with instead of the
            algorithm's own rule (the algorithm still decides the wiring).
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
        grid_size: int = 20,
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
    ) -> None:
        # Every argument is checked before anything is built.
        self.n_segments = check_int("n_segments", n_segments, low=2)
        self.algorithm = check_choice("algorithm", algorithm, ALGORITHMS)
        if ALGORITHMS[self.algorithm].family == "joint" and self.n_segments > MAX_JOINT_SEGMENTS:
            raise ValueError(
                f"n_segments={self.n_segments}: jal's composite action has 3^(n_segments − 1) "
                f"values, which a 64-bit generator draws only up to n_segments="
                f"{MAX_JOINT_SEGMENTS}"
            )
        self.alpha = check_real("alpha", alpha, low=0.0, high=1.0, low_open=True)
        self.gamma = check_real("gamma", gamma, low=0.0, high=1.0)
        self.trace_decay = check_real("trace_decay", trace_decay, low=0.0, high=1.0)
        self.influence_decay = check_influence_decay(influence_decay)
        self.epsilon = check_real("epsilon", epsilon, low=0.0, high=1.0)
        self.grid_size = check_int("grid_size", grid_size, low=2)
        # Bounded so that the world's coordinates stay far from overflow.
        self.segment_length = check_real(
            "segment_length", segment_length, low=0.0, high=1e6, low_open=True
        )
        self.max_episode_steps = check_int("max_episode_steps", max_episode_steps, low=1)
        self.max_episodes = check_int("max_episodes", max_episodes, low=1)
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
        self.deadlock_window = check_int("deadlock_window", deadlock_window, low=1)
        if not (isinstance(segment_class, type) and issubclass(segment_class, Segment)):
            raise TypeError(f"segment_class must be a subclass of Segment, got {segment_class!r}")
        if learner_class is not None and not (
            isinstance(learner_class, type) and issubclass(learner_class, TDLearner)
        ):
            raise TypeError(
                f"learner_class must be a subclass of mesa_rtd.TDLearner, got {learner_class!r}"
            )
        self.segment_class = segment_class
        self.learner_class = learner_class
        self.state_encoder = LinkOrientation() if state_encoder is None else state_encoder
        self.reward_function = GrandPrixReward() if reward is None else reward
        if not callable(self.state_encoder) or not hasattr(self.state_encoder, "n_states"):
            raise TypeError("state_encoder must be callable as (model, index) and have n_states")
        if not callable(self.reward_function):
            raise TypeError("reward must be callable as (previous_distance, distance, reached)")

        self.reach = (self.n_segments - 1) * self.segment_length
        self.world_size = 2 * (self.n_segments + 0.5) * self.segment_length
        self.grid = TargetGrid(self.world_size, self.grid_size)
        self.base = (self.world_size / 2, self.world_size / 2)
        self._initial_headings = [ROOT_HEADING] * self.n_segments
        self.pivot = forward_kinematics(self.base, self._initial_headings[:1], self.segment_length)[
            1
        ]
        self.random_target = isinstance(target, str) and target == "random"
        fixed_target = None if self.random_target else self._check_target(target)
        if self.random_target and not self._other_cell_reachable():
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
        self.headings: list[int] = list(self._initial_headings)
        self.step_rotations: list[int] = [0] * self.n_segments
        self.previous_distance = math.nan
        self.step_reward = math.nan
        self.segments: list[Segment] = []
        self._build_learners()
        self.tip_trail: deque[tuple[float, float]] = deque(maxlen=max(self.deadlock_window, 50))
        self.target = fixed_target if fixed_target is not None else self._draw_target()
        self._start_episode(1, new_target=False)

        reporters = {
            column: [episode_value, [self, name]] for column, name in EPISODE_COLUMNS.items()
        }
        agent_reporters = {"RTDError": "rtd_error"} if segment_reporters else None
        self.datacollector = mesa.DataCollector(
            model_reporters=reporters, agent_reporters=agent_reporters
        )

    # ----------------------------------------------------------------- build
    def _check_target(self, target: Any) -> tuple[int, int]:
        if target is None:
            ratio = DEFAULT_TARGET_REACH if self.n_segments > 2 else 1.0
            bearing = math.radians(DEFAULT_TARGET_BEARING)
            point = (
                self.pivot[0] + ratio * self.reach * math.cos(bearing),
                self.pivot[1] + ratio * self.reach * math.sin(bearing),
            )
            return self.grid.cell_of(*point)
        if isinstance(target, str):
            raise ValueError(
                f"target must be None, 'random' or a (column, row) cell; got {target!r}"
            )
        try:
            column, row = target
        except (TypeError, ValueError):
            raise ValueError(
                f"target must be None, 'random' or a (column, row) cell; got {target!r}"
            ) from None
        cell = (check_int("target column", column), check_int("target row", row))
        if not self.grid.contains(cell):
            raise ValueError(
                f"target {cell} is outside the grid: columns and rows must be in "
                f"[0, {self.grid_size - 1}]"
            )
        if not self._reachable(cell):
            raise ValueError(
                f"target {cell} is beyond the arm's reach: no pose of the "
                f"{self.n_segments}-segment arm puts its tip in that cell"
            )
        return cell

    def _reachable(self, cell: tuple[int, int]) -> bool:
        near, _far = self.grid.distance_range(cell, self.pivot)
        if near > self.reach:
            return False
        degrees_of_freedom = self.n_segments - 1
        if degrees_of_freedom > 2:
            # 72^k poses cover the disc of radius `reach` far more finely than a cell.
            return True
        # One or two joints reach only a circle or a lattice of points: check every pose.
        headings = [self._initial_headings[0]] * self.n_segments
        for first in range(TURN):
            for second in range(TURN if degrees_of_freedom == 2 else 1):
                headings[1] = (ROOT_HEADING + first) % TURN
                if degrees_of_freedom == 2:
                    headings[2] = (headings[1] + second) % TURN
                tip = forward_kinematics(self.base, headings, self.segment_length)[-1]
                if self.grid.cell_of(*tip) == cell:
                    return True
        return False

    def _other_cell_reachable(self) -> bool:
        start = self.grid.cell_of(*self._initial_tip())
        for turn in range(TURN):
            headings = [ROOT_HEADING] + [(ROOT_HEADING + turn) % TURN] * (self.n_segments - 1)
            tip = forward_kinematics(self.base, headings, self.segment_length)[-1]
            if self.grid.cell_of(*tip) != start:
                return True
        return False

    def _draw_target(self) -> tuple[int, int]:
        """A random reachable cell: the tip's cell in a random pose, not the start cell."""
        start = self.grid.cell_of(*self._initial_tip())
        for _ in range(1000):
            headings = [ROOT_HEADING]
            for turn in self.rng.integers(TURN, size=self.n_segments - 1).tolist():
                headings.append((headings[-1] + turn) % TURN)
            cell = self.grid.cell_of(
                *forward_kinematics(self.base, headings, self.segment_length)[-1]
            )
            if cell != start:
                return cell
        # Unreachable in practice: construction checked that other cells are reachable, and a
        # random pose lands outside the start cell far more often than once in 1000 draws.
        raise RuntimeError("could not draw a random target away from the start cell")

    def _initial_tip(self) -> tuple[float, float]:
        return forward_kinematics(self.base, self._initial_headings, self.segment_length)[-1]

    def _build_learners(self) -> None:
        spec = ALGORITHMS[self.algorithm]
        rule = spec.rule or self.joint_rule
        self.policy = policy = (
            Softmax(self.temperature)
            if self.policy_name == "softmax"
            else EpsilonGreedy(self.epsilon)
        )
        self.greedy = False
        learner_parameters = {
            "alpha": self.alpha,
            "gamma": self.gamma,
            "trace_decay": self.trace_decay,
            "traces": self.traces,
        }
        n_actions = len(ROTATIONS)
        acting = self.n_segments - 1
        for index in range(self.n_segments):
            learner = None
            if spec.family != "joint" and index < acting:
                values = DenseQTable(self.state_encoder.n_states, n_actions)
                learner = self._make_learner(rule, values, learner_parameters)
            self.segments.append(
                self.segment_class(
                    self,
                    index,
                    learner=learner,
                    policy=policy if learner else None,
                    influence_decay=self.influence_decay,
                )
            )
        self.joint_agent: JointAgent | None = None
        if spec.family == "joint":
            values = SparseQTable(n_actions**acting)
            self.joint_agent = JointAgent(
                self,
                self.segments[:acting],
                n_actions,
                learner=self._make_learner(rule, values, learner_parameters),
                policy=policy,
            )
            graph = InfluenceGraph([], nodes=[self.joint_agent])
            self.activation = InfluenceActivation(graph, max_distance=0)
        else:
            graph = InfluenceGraph.chain(self.segments)
            self.activation = InfluenceActivation(
                graph,
                max_distance=0 if spec.family != "rtd" else self.max_influence_distance,
                simultaneous=spec.family == "local-joint",
                split_reward=spec.family == "local-joint",
            )

    def _make_learner(self, rule: str, values: Any, parameters: dict[str, Any]) -> TDLearner:
        if self.learner_class is not None:
            return self.learner_class(values, **parameters)
        return make_learner(rule, values, **parameters)

    # -------------------------------------------------------------- geometry
    def rotate(self, index: int, steps: int) -> None:
        """Segment ``index`` turns every following segment by ``steps`` × 5°.

        The root (index 0) turns S1…T; the terminal turns nothing, so ``index`` must be below
        ``n_segments − 1``.
        """
        if steps:
            headings = self.headings
            for k in range(index + 1, self.n_segments):
                headings[k] = (headings[k] + steps) % TURN
            self.step_rotations[index] += steps
            if index == 0:
                self.episode.root_rotation += abs(steps) * STEP_DEGREES

    @property
    def joint_positions(self) -> list[tuple[float, float]]:
        """Start of every segment and the tip, for the current pose."""
        return forward_kinematics(self.base, self.headings, self.segment_length)

    @property
    def joint_angles(self) -> list[int]:
        """Rotation of each acting segment (relative to the link before), in 5° steps."""
        h = self.headings
        return [(h[i + 1] - h[i]) % TURN for i in range(self.n_segments - 1)]

    def _update_pose(self) -> tuple[float, float]:
        points = forward_kinematics(self.base, self.headings, self.segment_length)
        # One bulk write: assigning each agent's position bounds-checks every one, and these
        # joints are inside the world by construction.
        self.space.agent_positions[:] = points[:-1]
        self.tip = points[-1]
        return self.tip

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
        undo = self.step_rotations[index]
        headings = [(h - undo) % TURN if k > index else h for k, h in enumerate(self.headings)]
        tip = forward_kinematics(self.base, headings, self.segment_length)[-1]
        reached = self.grid.cell_of(*tip) == self.target
        return self.reward_function(self.previous_distance, self.distance_to_target(tip), reached)

    def reached(self) -> bool:
        """Whether the tip is in the target cell."""
        return self.grid.cell_of(*self.tip) == self.target

    # -------------------------------------------------------------- episodes
    def _start_episode(self, number: int, new_target: bool = True) -> None:
        self.headings[:] = self._initial_headings
        self._update_pose()
        if self.random_target and new_target:
            self.target = self._draw_target()
        self.episode = EpisodeStats(episode=number)
        self.episode.final_distance = self.distance_to_target()
        self._episode_start_tip = self.tip
        self.tip_trail.clear()
        self.tip_trail.append(self.tip)
        for segment in self.segments:
            segment.reset_episode_error()
        if self.joint_agent is not None:
            self.joint_agent.reset_episode_error()
        self._guard_mark = self._guard_steps()

    def _guard_steps(self) -> int:
        return sum(agent.learner.guard_steps for agent in self.activation.agents)

    def _is_deadlock(self) -> bool:
        trail = list(self.tip_trail)[-self.deadlock_window :]
        mean_x = sum(p[0] for p in trail) / len(trail)
        mean_y = sum(p[1] for p in trail) / len(trail)
        spread = max(point_distance(x, y, mean_x, mean_y) for x, y in trail)
        return spread < self.grid.cell_size

    def _finish_episode(self, reached: bool) -> None:
        stats = self.episode
        stats.success = reached
        stats.deadlock = not reached and self._is_deadlock()
        stats.guard_steps = self._guard_steps() - self._guard_mark
        start = self._episode_start_tip
        stats.straight_distance = point_distance(*start, *self.tip)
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
        tip = self._update_pose()
        distance = self.distance_to_target()
        reached = self.reached()
        reward = self.step_reward = self.reward_function(previous_distance, distance, reached)
        stats.rtd_error_sum += self.activation.feed_back(reward, terminal=reached)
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

        Learning goes on either way; only exploration stops.
        """
        policy = EpsilonGreedy(0.0) if greedy else self.policy
        for agent in self.activation.agents:
            agent.policy = policy
        self.greedy = bool(greedy)

    # ---------------------------------------------------------- saved policies
    def policy_metadata(self) -> dict[str, Any]:
        """What a policy file records about this arm, checked when it is loaded again."""
        graph = self.activation.graph
        index = {node: i for i, node in enumerate(graph.nodes)}
        return {
            "model": f"{type(self).__module__}.{type(self).__qualname__}",
            "parameters": {
                "n_segments": self.n_segments,
                "algorithm": self.algorithm,
                "alpha": self.alpha,
                "gamma": self.gamma,
                "trace_decay": self.trace_decay,
                "influence_decay": self.influence_decay,
                "epsilon": self.epsilon,
                "target": None if self.random_target else list(self.target),
                "random_target": self.random_target,
                "grid_size": self.grid_size,
                "segment_length": self.segment_length,
                "max_episode_steps": self.max_episode_steps,
                "max_influence_distance": self.max_influence_distance,
                "joint_rule": self.joint_rule,
                "traces": self.traces,
                "policy": self.policy_name,
                "temperature": self.temperature,
            },
            "state_encoder": repr(self.state_encoder),
            "reward": repr(self.reward_function),
            "graph": {
                "nodes": [repr(node) for node in graph.nodes],
                "edges": [[index[a], index[b]] for a in graph.nodes for b in graph.successors(a)],
            },
            "episodes_trained": self.episode.episode - 1,
        }

    def save_policy(self, path: str | os.PathLike) -> Path:
        """Save the learners (values, traces, parameters, influence graph) to a ``.npz`` file.

        The write is atomic: a crash mid-save leaves an older file intact.
        """
        return save_learners(
            path, [agent.learner for agent in self.learners], self.policy_metadata()
        )

    def load_policy(self, path: str | os.PathLike) -> dict[str, Any]:
        """Load saved learners into this arm.

        The current episode starts over from the initial pose, so the restored traces, which
        belong to the saved arm's pose, are cleared.

        Raises:
            PolicyFileError: If the file is unreadable, of another format version, or saved from
                an arm with another n_segments, algorithm, joint rule, trace kind, state
                encoder or reward.
        """
        document, arrays = read_document(path)
        metadata = document["metadata"]
        saved = metadata.get("parameters")
        if not isinstance(saved, dict):
            raise PolicyFileError(f"policy file {path} is damaged: it lists no parameters")
        mine = self.policy_metadata()
        theirs = {
            **saved,
            "state_encoder": metadata.get("state_encoder"),
            "reward": metadata.get("reward"),
        }
        ours = {
            **mine["parameters"],
            "state_encoder": mine["state_encoder"],
            "reward": mine["reward"],
        }
        keys = ("n_segments", "algorithm", "joint_rule", "traces", "state_encoder", "reward")
        if any(theirs.get(k) != ours[k] for k in keys):
            differ = [k for k in keys if theirs.get(k) != ours[k]]
            saved_text = ", ".join(f"{k}={theirs.get(k)!r}" for k in differ)
            ours_text = ", ".join(f"{k}={ours[k]!r}" for k in differ)
            raise PolicyFileError(
                f"policy file {path} is for {saved_text}; this model has {ours_text}"
            )
        restore_learners(document, arrays, [agent.learner for agent in self.learners], path)
        self.activation.end_episode()
        self._start_episode(self.episode.episode, new_target=False)
        return metadata

    @classmethod
    def from_policy(cls, path: str | os.PathLike, **overrides: Any) -> MultiJointRobot:
        """A new arm with the saved parameters (``overrides`` win) and the saved learners."""
        document, _ = read_document(path)
        parameters = dict(document["metadata"].get("parameters", {}))
        if parameters.pop("random_target", False):
            parameters["target"] = "random"
        elif parameters.get("target") is not None:
            parameters["target"] = tuple(parameters["target"])
        model = cls(**{**parameters, **overrides})
        model.load_policy(path)
        return model

    @property
    def learners(self) -> list:
        """The learning agents, root first."""
        return list(self.activation.acting_order())
