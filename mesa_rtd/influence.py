"""The influence graph: who acts on whom.

Holds :class:`InfluenceGraph`, a directed acyclic graph whose edge ``a → b`` says that agent
``a``'s actions change agent ``b``'s state (the paper's "A acts on B"), and
:func:`influence_weight`, the influence trace i(d) = influence_decay^(d−1) of eq. (9).

The graph gives the acting order (a topological order: every agent after all that act on it),
the feedback order (its reverse) and, for each agent, the agents upstream of it with their
structural *influence distance* d: the length of the shortest directed path.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable, Iterable, Sequence
from itertools import pairwise

from mesa_rtd._validation import check_int, check_real


def influence_weight(distance: int, influence_decay: float) -> float:
    """Influence trace i(d) = influence_decay^(d−1) for influence distance ``distance`` ≥ 1."""
    return influence_decay ** (distance - 1)


def check_influence_decay(influence_decay: float) -> float:
    """Validate an influence decay (the paper's d, 0.5–0.7), allowed in [0, 1]."""
    return check_real("influence_decay", influence_decay, low=0.0, high=1.0)


def check_max_distance(max_distance: int | None, name: str = "max_distance") -> int | None:
    """Validate an influence-distance limit: ``None`` (no limit) or an integer ≥ 0.

    Bounded by 2^63 − 1, the largest a compiled kernel's integer holds (``None`` already means
    no limit).
    """
    if max_distance is None:
        return None
    return check_int(name, max_distance, low=0, high=2**63 - 1)


class InfluenceGraph:
    """A directed acyclic graph of influence between agents.

    Args:
        edges: Pairs ``(a, b)``: a acts on b.
        nodes: Nodes to include even if they have no edges; also fixes the order among nodes
            that the edges leave unordered (otherwise first appearance in ``edges``).

    Raises:
        ValueError: If the edges contain a cycle (the cycle is named) or a self-loop.
    """

    def __init__(
        self, edges: Iterable[tuple[Hashable, Hashable]], nodes: Iterable[Hashable] = ()
    ) -> None:
        self._successors: dict[Hashable, list[Hashable]] = {}
        self._predecessors: dict[Hashable, list[Hashable]] = {}
        for node in nodes:
            self._add_node(node)
        for edge in edges:
            try:
                source, target = edge
            except (TypeError, ValueError):
                raise ValueError(f"edges must be pairs (a, b), got {edge!r}") from None
            if source == target:
                raise ValueError(f"edges: {source!r} acts on itself; the graph must be acyclic")
            self._add_node(source)
            self._add_node(target)
            if target not in self._successors[source]:
                self._successors[source].append(target)
                self._predecessors[target].append(source)
        self._order = self._topological_order()
        self._rank = {node: i for i, node in enumerate(self._order)}

    @classmethod
    def chain(cls, nodes: Sequence[Hashable]) -> InfluenceGraph:
        """A chain ``nodes[0] → nodes[1] → …``: each node acts on the next."""
        nodes = list(nodes)
        return cls(pairwise(nodes), nodes=nodes)

    def _add_node(self, node: Hashable) -> None:
        if node not in self._successors:
            self._successors[node] = []
            self._predecessors[node] = []

    def _topological_order(self) -> tuple[Hashable, ...]:
        indegree = {node: len(preds) for node, preds in self._predecessors.items()}
        ready = deque(node for node, n in indegree.items() if n == 0)
        order = []
        while ready:
            node = ready.popleft()
            order.append(node)
            for successor in self._successors[node]:
                indegree[successor] -= 1
                if indegree[successor] == 0:
                    ready.append(successor)
        if len(order) < len(self._successors):
            raise ValueError(
                f"edges: the influence graph has a cycle: {self._find_cycle(indegree)}"
            )
        return tuple(order)

    def _find_cycle(self, indegree: dict[Hashable, int]) -> str:
        # Every node left with indegree > 0 lies on or behind a cycle; walking predecessors
        # within that set must revisit a node.
        remaining = {node for node, n in indegree.items() if n > 0}
        node = next(iter(remaining))
        path: list[Hashable] = []
        seen: dict[Hashable, int] = {}
        while node not in seen:
            seen[node] = len(path)
            path.append(node)
            node = next(p for p in self._predecessors[node] if p in remaining)
        cycle = list(reversed(path[seen[node] :]))
        return " → ".join(map(repr, [*cycle, cycle[0]]))

    @property
    def nodes(self) -> tuple[Hashable, ...]:
        """All nodes, in acting order."""
        return self._order

    def acting_order(self) -> tuple[Hashable, ...]:
        """Nodes root→terminal: each after every node that acts on it."""
        return self._order

    def feedback_order(self) -> tuple[Hashable, ...]:
        """Nodes terminal→root: each after every node it acts on."""
        return self._order[::-1]

    def successors(self, node: Hashable) -> tuple[Hashable, ...]:
        """Nodes that ``node`` acts on."""
        return tuple(self._successors[node])

    def predecessors(self, node: Hashable) -> tuple[Hashable, ...]:
        """Nodes that act on ``node``."""
        return tuple(self._predecessors[node])

    def upstream(
        self, node: Hashable, max_distance: int | None = None
    ) -> tuple[tuple[Hashable, int], ...]:
        """Nodes that influence ``node``, each with its influence distance.

        Args:
            node: The node feedback starts from.
            max_distance: Only nodes at distance ≤ this; ``None`` for all.

        Returns:
            ``(upstream_node, d)`` pairs, d = 1 for the nodes acting directly on ``node``,
            nearest first, ties in acting order.
        """
        max_distance = check_max_distance(max_distance)
        distances: dict[Hashable, int] = {}
        frontier = [node]
        d = 0
        while frontier and (max_distance is None or d < max_distance):
            d += 1
            next_frontier = []
            for current in frontier:
                for predecessor in self._predecessors[current]:
                    if predecessor not in distances:
                        distances[predecessor] = d
                        next_frontier.append(predecessor)
            frontier = next_frontier
        return tuple(sorted(distances.items(), key=lambda item: (item[1], self._rank[item[0]])))

    def distance(self, source: Hashable, target: Hashable) -> int | None:
        """Influence distance from ``source`` to ``target``, or ``None`` if it has no influence."""
        return dict(self.upstream(target)).get(source)

    def __contains__(self, node: object) -> bool:
        return node in self._successors

    def __len__(self) -> int:
        return len(self._order)

    def __repr__(self) -> str:
        edges = sum(len(s) for s in self._successors.values())
        return f"InfluenceGraph({len(self)} nodes, {edges} edges)"
