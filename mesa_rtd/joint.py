"""Joint-RL ("JAL" in the paper, §3): the whole group learns as one agent.

Holds :class:`CompositeAction`, the codec between a composite action a* and its members'
actions, and :class:`JointAgent`, one learner over the composite state s* (the tuple of the
members' states) and composite action a* (one of n^k). Its values live in a
:class:`~mesa_rtd.values.SparseQTable`, which grows only with the pairs it updates.

Local-joint learning (each member learning its own Q(s_i, a_i) from its share of the composite
reward) needs no class of its own: it is members that learn, observed and acting
simultaneously, with the reward split — :class:`~mesa_rtd.activation.InfluenceActivation`
with ``simultaneous=True, split_reward=True, max_distance=0``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from mesa_rtd._validation import check_int
from mesa_rtd.agent import CollectiveAgent
from mesa_rtd.policies import Policy
from mesa_rtd.td import TDLearner


class CompositeAction:
    """Encodes k members' actions (each in ``[0, n)``) as one integer in ``[0, n^k)``.

    Member 0 is the least significant digit.

    Args:
        n_members: k.
        n_member_actions: n.
    """

    def __init__(self, n_members: int, n_member_actions: int) -> None:
        self.n_members = check_int("n_members", n_members, low=1)
        self.n_member_actions = check_int("n_member_actions", n_member_actions, low=1)
        self.n_actions = self.n_member_actions**self.n_members

    def encode(self, actions: Sequence[int]) -> int:
        """The composite action of ``actions``."""
        if len(actions) != self.n_members:
            raise ValueError(f"actions must have {self.n_members} entries, got {len(actions)}")
        composite = 0
        for action in reversed(actions):
            if not 0 <= action < self.n_member_actions:
                raise ValueError(f"actions must be in [0, {self.n_member_actions}), got {action}")
            composite = composite * self.n_member_actions + action
        return composite

    def decode(self, composite: int) -> list[int]:
        """The members' actions of ``composite``."""
        if not 0 <= composite < self.n_actions:
            raise ValueError(f"composite must be in [0, {self.n_actions}), got {composite}")
        actions = []
        for _ in range(self.n_members):
            composite, action = divmod(composite, self.n_member_actions)
            actions.append(action)
        return actions


class JointAgent(CollectiveAgent):
    """One learner acting for a group of member agents (joint MAS learning).

    Its state is the tuple of the members' :meth:`~CollectiveAgent.observe` results; its action
    is decoded into one action per member, performed in member order. It learns from the
    environment like any single agent: it has no one downstream to hear from.

    Args:
        model: The Mesa model.
        members: The agents it acts for; they implement ``observe`` and ``perform`` and have no
            learner of their own.
        n_member_actions: Actions per member.
        learner: A learner over a store with ``n_member_actions ** len(members)`` actions,
            normally a :class:`~mesa_rtd.values.SparseQTable`.
        policy: Its policy over composite actions.
        **kwargs: Passed to :class:`CollectiveAgent`.
    """

    def __init__(
        self,
        model: Any,
        members: Sequence[CollectiveAgent],
        n_member_actions: int,
        *,
        learner: TDLearner,
        policy: Policy,
        **kwargs: Any,
    ) -> None:
        self.members = tuple(members)
        self.composite = CompositeAction(len(self.members), n_member_actions)
        if learner.values.n_actions != self.composite.n_actions:
            raise ValueError(
                f"learner: its values must have {self.composite.n_actions} actions "
                f"({n_member_actions}^{len(self.members)}), got {learner.values.n_actions}"
            )
        super().__init__(model, learner=learner, policy=policy, **kwargs)

    def observe(self) -> tuple:
        """The composite state s*: the members' states."""
        return tuple(member.observe() for member in self.members)

    def perform(self, action: int) -> None:
        """Carry out composite action a*: each member's share, in member order."""
        for member, member_action in zip(self.members, self.composite.decode(action), strict=True):
            member.perform(member_action)
