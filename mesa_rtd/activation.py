"""Activation in the influence graph's order: act root→terminal, feed back terminal→root.

Holds :class:`InfluenceActivation`, the "scheduler" of collective RL. Any model whose agents form
an influence graph (a chain arm, a tree-shaped robot, a supply chain) gets from it:

* :meth:`~InfluenceActivation.act`: every learning agent chooses and performs an action, each
  after all agents that act on it, so it sees the state they put it in.
* :meth:`~InfluenceActivation.feed_back`: in reverse order, every learning agent learns from the
  feedback it has received, then sends its own feedback to every learning agent upstream within
  the distance limit. An agent that hears from no learning agent downstream (the one acting on
  the arm's terminal segment, or every agent when feedback is switched off with
  ``max_distance=0``) learns from the environment instead.

Because the order is reverse-topological, an agent has heard from everything downstream before
it learns, and the values it sends upstream already include this step's update, so the reward
travels the whole chain within one time step.

What a message carries is :data:`FEEDBACK_REWARDS`: ``"all"`` (every message upstream carries
the step's reward r) or ``"terminal"`` (only the agents that learn from the environment get r;
a message upstream carries reward 0 and the sender's values, so an upstream agent's target is
γ·Q_B, as §4.1 step 5 of the paper reads). Agents that send no messages (independent, local-joint
and joint learners, ``max_distance=0``) learn the same either way.

Who hears the environment is :data:`ENVIRONMENT_FEEDBACKS`: ``"environment-facing"`` (the paper's
rule: only the agents no learning agent downstream feeds back) or ``"every-agent"`` (each agent
also hears the environment about its own next state, r + γ·V(s'), after its messages). Under the
paper's rule an upstream agent's target is about the same time step (r + γ·Q_B(s_b, b)), so with
a sparse reward its values only mirror the downstream agent's and nothing bootstraps along time;
with ``"every-agent"`` the messages still carry coherence up the chain while every agent also
learns ordinary TD over its own transitions — the paper's "influence trace distributed in
structure, and may be in time too".

Which state an agent's environment feedback bootstraps on is :data:`BOOTSTRAPS`:
``"post-step"`` (the state it sees once the whole step is done, in
:meth:`InfluenceActivation.feed_back`) or ``"next-decision"`` (the state it next chooses from).
For agents that act one after another the
two differ: in the next step the agents before it act first and move what it sees, so under
``"post-step"`` its successive errors are about transitions that do not chain, and a λ-return
over them does not telescope (λ rules then fail a sparse task that the same learners acting
simultaneously learn). Under ``"next-decision"`` the feedback of a step that does not end the
episode is kept and delivered just before the agent chooses in the next step
(:meth:`InfluenceActivation.act`), when what it observes is its decision state and its current
pair is still the one the feedback is about.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mesa_rtd.agent import CollectiveAgent
from mesa_rtd.influence import InfluenceGraph, check_max_distance
from mesa_rtd.td import TDLearner
from mesa_rtd.validation import check_choice

#: What a feedback message upstream carries as its reward: the step's reward (``"all"``) or 0
#: (``"terminal"``: only the agents that hear the environment get the reward).
FEEDBACK_REWARDS = ("all", "terminal")
#: Who hears the environment: only the agents that no learning agent downstream feeds back
#: (``"environment-facing"``), or every agent, about its own next state (``"every-agent"``).
ENVIRONMENT_FEEDBACKS = ("environment-facing", "every-agent")
#: Which state environment feedback bootstraps on: the state after the whole step
#: (``"post-step"``) or the agent's next decision state (``"next-decision"``: the feedback of a
#: step that does not end the episode is delivered just before the agent next chooses).
BOOTSTRAPS = ("post-step", "next-decision")


def _is_learner(node: Hashable) -> bool:
    return isinstance(node, CollectiveAgent) and node.learner is not None


def _receives_by_default(agent: CollectiveAgent) -> bool:
    """Whether ``agent`` takes messages with the default hooks, so a step's can go in one call.

    A hook is overridden in a subclass or on the instance (a patched method is not a bound method
    of the default function). Bound methods are compared, not ``vars(agent)``: reading an
    instance's ``__dict__`` turns its attributes into a plain dict, and every attribute access
    on the agent is slower from then on.
    """
    return (
        getattr(agent.receive, "__func__", None) is CollectiveAgent.receive
        and getattr(agent.feedback_weight, "__func__", None) is CollectiveAgent.feedback_weight
        and getattr(agent.learner.receive, "__func__", None) is TDLearner.receive
    )


@dataclass(frozen=True)
class Schedule:
    """:meth:`InfluenceActivation.feed_back` as arrays, for a compiled engine to walk.

    Agents are numbered in acting order (:meth:`InfluenceActivation.acting_order`). At position
    ``k`` of the feedback order, agent ``order[k]`` hears the environment if ``hears`` says so
    (after the messages it was sent), learns, and then the messages ``start[k]`` to
    ``start[k + 1]`` are sent: agent ``sender[e]``'s feedback to agent ``receiver[e]``, weight
    ``weight[e]``. That serves any acyclic influence graph, modules included.

    Attributes:
        order: The agents in feedback order (int64).
        hears: Per agent, 1 if it hears the environment in ``feed_back`` (int64).
        n_environment: The environment-facing agents, among which a split reward is shared.
        start: Per position of ``order``, where its messages start; one more at the end (int64).
        sender: Per message, the agent whose feedback it is (int64).
        receiver: Per message, the agent that hears it (int64).
        weight: Per message, its weight (float64), as the Python activation computes it.
    """

    order: np.ndarray
    hears: np.ndarray
    n_environment: int
    start: np.ndarray
    sender: np.ndarray
    receiver: np.ndarray
    weight: np.ndarray


class InfluenceActivation:
    """Acts and feeds back along an influence graph.

    Args:
        graph: Who acts on whom. Nodes that are not learning :class:`CollectiveAgent` instances
            (a terminal segment, a customer) take part in distances but do not act or learn.
        max_distance: Feedback reaches agents up to this influence distance; ``None`` for no limit,
            1 for plain RTD (eq. 4–5), 0 for independent learners.
        simultaneous: If true, all agents observe before any performs (one composite action on a
            composite state, as in joint learning); otherwise each observes just before it acts.
        split_reward: If true, agents learning from the environment share the reward equally
            (local-joint learning); otherwise each gets all of it. Feedback sent upstream
            carries the whole reward (with ``feedback_reward="all"``).
        feedback_reward: One of :data:`FEEDBACK_REWARDS`: ``"all"`` (every message upstream
            carries the step's reward) or ``"terminal"`` (messages upstream carry reward 0 and
            the sender's values; only the environment-facing agents get the reward).
        environment_feedback: One of :data:`ENVIRONMENT_FEEDBACKS`: ``"environment-facing"``
            (only the agents that hear no learning agent downstream learn from the environment)
            or ``"every-agent"`` (every agent also learns from the environment about its own
            next state, after the messages it heard this step).
        bootstrap: One of :data:`BOOTSTRAPS`: ``"post-step"`` (environment feedback is given in
            :meth:`feed_back` and bootstraps on the state after the whole step) or
            ``"next-decision"`` (unless the step ends the episode, it is kept and delivered in
            the next :meth:`act`, just before each agent that hears the environment chooses,
            so it bootstraps on the state the agent chooses from). Messages between agents are
            never deferred. May be set again (validated) between episodes.
    """

    def __init__(
        self,
        graph: InfluenceGraph,
        *,
        max_distance: int | None = None,
        simultaneous: bool = False,
        split_reward: bool = False,
        feedback_reward: str = "all",
        environment_feedback: str = "environment-facing",
        bootstrap: str = "post-step",
    ) -> None:
        self.graph = graph
        self.max_distance = check_max_distance(max_distance)
        self.simultaneous = bool(simultaneous)
        self.split_reward = bool(split_reward)
        self.feedback_reward = check_choice("feedback_reward", feedback_reward, FEEDBACK_REWARDS)
        self.environment_feedback = check_choice(
            "environment_feedback", environment_feedback, ENVIRONMENT_FEEDBACKS
        )
        self.agents: tuple[CollectiveAgent, ...] = tuple(
            node for node in graph.acting_order() if _is_learner(node)
        )
        if not self.agents:
            raise ValueError("graph: the influence graph holds no learning CollectiveAgent")
        # Who each agent sends feedback to, computed once: the graph does not change in a run.
        self.upstream: dict[CollectiveAgent, tuple[tuple[CollectiveAgent, int], ...]] = {
            agent: tuple(
                (node, d)
                for node, d in graph.upstream(agent, self.max_distance)
                if _is_learner(node)
            )
            for agent in self.agents
        }
        heard = {node for targets in self.upstream.values() for node, _ in targets}
        self.environment_facing: tuple[CollectiveAgent, ...] = tuple(
            agent for agent in self.agents if agent not in heard
        )
        self._environment_facing = frozenset(self.environment_facing)
        self._feedback_order = self.agents[::-1]
        self._inboxes: dict[CollectiveAgent, list | None] = {}
        self._by_default: tuple[bool, ...] = ()
        self._read_hooks()
        self._hooks_read = False  # read again at the first act(): a hook may be patched before
        self.bootstrap = bootstrap
        # Deferred environment feedback ("next-decision"): the reward share each agent that
        # hears the environment is yet to learn from (None: nothing pending), and the sum of
        # the errors learned from it in act(), which the step's feed_back() counts.
        self._pending: float | None = None
        self._deferred_error = 0.0

    def _read_hooks(self) -> None:
        """Which agents take a step's messages in one call, and where each agent sends its own.

        An agent with the default receive hooks collects a step's messages in an inbox and its
        learner takes them in one call (the same arithmetic in the same order); one that
        overrides a hook gets each message through it. Which is which is read when the
        activation is built and again at each episode's first :meth:`act`: once an episode, not
        on every step, so a hook patched on an agent or its class after the activation was
        built is called from the next episode's first step on (from the very first step when
        patched before the model first steps).
        """
        self._hooks_read = True
        by_default = tuple(_receives_by_default(agent) for agent in self.agents)
        if by_default == self._by_default:
            return  # unchanged: keep the inboxes (and the targets holding them)
        self._by_default = by_default
        self._inboxes = inboxes = {
            agent: [] if default else None
            for agent, default in zip(self.agents, by_default, strict=True)
        }
        self._targets = {
            agent: tuple(
                (target, distance, distance - 1, inboxes[target])
                for target, distance in self.upstream[agent]
            )
            for agent in self.agents
        }

    @property
    def bootstrap(self) -> str:
        """Which state environment feedback bootstraps on (one of :data:`BOOTSTRAPS`)."""
        return self._bootstrap

    @bootstrap.setter
    def bootstrap(self, value: str) -> None:
        self._bootstrap = check_choice("bootstrap", value, BOOTSTRAPS)
        self._defers = self._bootstrap == "next-decision"

    @property
    def pending(self) -> float | None:
        """The reward share deferred to the next :meth:`act` (``"next-decision"``), or ``None``."""
        return self._pending

    def acting_order(self) -> tuple[CollectiveAgent, ...]:
        """Learning agents root→terminal."""
        return self.agents

    def feedback_order(self) -> tuple[CollectiveAgent, ...]:
        """Learning agents terminal→root."""
        return self._feedback_order

    def schedule(self, compiled: tuple[type, ...] = ()) -> Schedule:
        """The feedback of a step as arrays (:class:`Schedule`), for a compiled engine.

        Args:
            compiled: Agent classes whose receive hooks the caller compiles itself. Such an
                agent hears each message through :meth:`CollectiveAgent.receive` in the order
                the schedule lists them, as one with the default hooks hears its inbox.

        Raises:
            ValueError: If another agent overrides a receive hook (its messages go through
                Python).
        """
        index = {agent: i for i, agent in enumerate(self.agents)}
        for agent, inbox in self._inboxes.items():
            if inbox is None and type(agent) not in compiled:
                raise ValueError(
                    f"{agent!r} overrides a receive hook: its messages have no schedule"
                )
        every_agent = self.environment_feedback == "every-agent"
        hears = [every_agent or agent in self._environment_facing for agent in self.agents]
        start, sender, receiver, weight = [0], [], [], []
        for agent in self._feedback_order:
            for source, target, w in self._messages_after(agent):
                sender.append(index[source])
                receiver.append(index[target])
                weight.append(w)
            start.append(len(sender))
        return Schedule(
            order=np.array([index[agent] for agent in self._feedback_order], np.int64),
            hears=np.array(hears, np.int64),
            n_environment=len(self._environment_facing),
            start=np.array(start, np.int64),
            sender=np.array(sender, np.int64),
            receiver=np.array(receiver, np.int64),
            weight=np.array(weight, np.float64),
        )

    def _messages_after(self, agent: CollectiveAgent) -> list[tuple[Any, Any, float]]:
        """``(sender, receiver, weight)`` of the messages sent once ``agent`` has learned."""
        return [
            (agent, target, target.influence_decay**exponent)
            for target, _, exponent, _ in self._targets[agent]
        ]

    def act(self) -> None:
        """Every learning agent chooses and performs an action, in acting order.

        With feedback pending (``bootstrap="next-decision"``), each agent that hears the
        environment first learns from it: :meth:`~CollectiveAgent.environment_feedback` of the
        pending share (not terminal), which bootstraps on what the agent observes now, its
        decision state, then :meth:`~CollectiveAgent.learn` while its current pair is still the
        one of the step the feedback is about (traces as they were then); then it chooses, and
        :meth:`~mesa_rtd.TDLearner.start` makes the new pair current. Sequential agents learn
        one by one, each just before it chooses (after the agents before it acted);
        simultaneous ones all before any chooses (nothing has moved: they observe the same).

        The first act of an episode reads again which agents override a receive hook, so a
        hook patched between episodes (or after the activation was built) is called.
        """
        if not self._hooks_read:
            self._read_hooks()
        if self._pending is not None:
            self._act_deferred()
            return
        if self.simultaneous:
            actions = [agent.choose() for agent in self.agents]
            for agent, action in zip(self.agents, actions, strict=True):
                agent.perform(action)
        else:
            for agent in self.agents:
                agent.act()

    def _act_deferred(self) -> None:
        """:meth:`act`, delivering the pending environment feedback before each choice."""
        share = self._pending
        self._pending = None
        every_agent = self.environment_feedback == "every-agent"
        environment_facing = self._environment_facing
        if self.simultaneous:
            for agent in self.agents:
                if every_agent or agent in environment_facing:
                    self._deliver(agent, share)
            actions = [agent.choose() for agent in self.agents]
            for agent, action in zip(self.agents, actions, strict=True):
                agent.perform(action)
        else:
            for agent in self.agents:
                if every_agent or agent in environment_facing:
                    self._deliver(agent, share)
                agent.act()

    def _deliver(self, agent: CollectiveAgent, share: float) -> None:
        """Deferred environment feedback: ``agent`` hears ``share`` about its state now, learns."""
        message = agent.environment_feedback(share, False)
        if self._inboxes[agent] is None:
            agent.receive(message, 1)
        else:
            agent.receive_all([(message, 1.0)])
        self._deferred_error += agent.learn()

    def feed_back(self, reward: float, terminal: bool = False, *, final: bool = False) -> float:
        """Propagate feedback terminal→root after the environment gave ``reward``.

        Under ``bootstrap="next-decision"`` the environment's feedback of a step that does not
        end the episode (``final`` false) is not given here but kept for the next :meth:`act`;
        messages between agents are given and learned here all the same. An agent that hears
        the environment and no agent downstream then does not learn here (it has heard
        nothing), and one that hears both (``environment_feedback="every-agent"``) learns
        twice in a step: its messages here, the environment's feedback of the step before at
        its decision in :meth:`act` (each :meth:`~CollectiveAgent.learn` resets the learner's
        step sums, so the two are separate updates of the same pair). A step that ends the
        episode gives the environment's feedback here at once, as ``"post-step"`` does
        (bootstrap 0 if ``terminal``, else on the state after the step): the episode has no
        next decision. A model that never passes ``final`` loses each episode's last
        environment feedback: :meth:`end_episode` drops what is pending.

        Args:
            reward: The step's reward.
            terminal: Whether the step ended the episode in a terminal state (target reached).
            final: Whether the episode ends after this step (terminal implies it, as does a
                time-out on the episode's last step).

        Returns:
            The step's RTD error: the sum of the weighted mean |RTD error| of every
            :meth:`~CollectiveAgent.learn` made during the step, those of the deferred
            deliveries in this step's :meth:`act` first (in acting order) and then those made
            here (in feedback order), divided by the number of learning agents. Under
            ``"post-step"`` every agent learns once, here: the mean over agents of the error
            each learned from.
        """
        defer = self._defers and not (terminal or final)
        environment_facing = self._environment_facing
        every_agent = self.environment_feedback == "every-agent"
        share = reward / len(environment_facing) if self.split_reward else reward
        sent = reward if self.feedback_reward == "all" else 0.0  # what messages upstream carry
        inboxes, all_targets = self._inboxes, self._targets
        total = self._deferred_error  # 0.0 unless this step's act() delivered deferred feedback
        self._deferred_error = 0.0
        for agent in self._feedback_order:
            inbox = inboxes[agent]
            if defer:
                # The environment's feedback waits for the next decision; messages do not.
                if inbox:
                    agent.receive_all(inbox)
                    inbox.clear()
                if agent not in environment_facing:  # an agent heard from downstream
                    total += agent.learn()
            else:
                if every_agent or agent in environment_facing:
                    message = agent.environment_feedback(share, terminal)
                    if inbox is None:
                        agent.receive(message, 1)
                    else:
                        inbox.append((message, 1.0))
                if inbox:
                    agent.receive_all(inbox)
                    inbox.clear()
                total += agent.learn()
            targets = all_targets[agent]
            if targets:
                message = agent.feedback(sent)
                for target, distance, exponent, target_inbox in targets:
                    if target_inbox is None:
                        target.receive(message, distance)
                    else:
                        # influence_weight(distance, decay), inline on the hot path.
                        target_inbox.append((message, target.influence_decay**exponent))
        if defer:
            self._pending = share
        return total / len(self.agents)

    def end_episode(self) -> None:
        """Every learning agent forgets its traces; pending environment feedback is dropped.

        Dropped, never delivered: the episode has no next decision, and a restored policy
        (``load_policy`` → ``restart_episode``) must not learn from a step of the episode
        before it.
        """
        self._pending = None
        self._deferred_error = 0.0
        self._hooks_read = False  # the next episode's first act() reads the receive hooks again
        for agent in self.agents:
            agent.end_episode()
