"""InfluenceGraph orders and distances, cycle and argument checks, and the weight i(d)."""

import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mesa_rtd import InfluenceGraph, influence_weight


def test_chain_orders():
    graph = InfluenceGraph.chain(["root", "s1", "s2", "terminal"])
    assert graph.acting_order() == ("root", "s1", "s2", "terminal")
    assert graph.feedback_order() == ("terminal", "s2", "s1", "root")
    assert graph.nodes == graph.acting_order()
    assert graph.successors("s1") == ("s2",)
    assert graph.predecessors("s1") == ("root",)
    assert graph.predecessors("root") == ()
    assert graph.successors("terminal") == ()
    assert len(graph) == 4
    assert "s2" in graph
    assert "elsewhere" not in graph


def test_acting_order_is_topological_not_insertion_order():
    # Edges listed terminal-first: the acting order must still put each node after every node
    # that acts on it.
    graph = InfluenceGraph([("c", "d"), ("b", "c"), ("a", "b")])
    assert graph.acting_order() == ("a", "b", "c", "d")
    assert graph.feedback_order() == ("d", "c", "b", "a")


def test_chain_upstream_distances():
    graph = InfluenceGraph.chain(["a", "b", "c", "d"])
    assert graph.upstream("d") == (("c", 1), ("b", 2), ("a", 3))
    assert graph.upstream("b") == (("a", 1),)
    assert graph.upstream("a") == ()
    assert graph.distance("a", "d") == 3
    # Influence runs one way only.
    assert graph.distance("d", "a") is None


def test_tree_upstream_distances():
    #        r
    #      /   \
    #     x     y
    #    / \     \
    #   x1  x2    y1
    edges = [("r", "x"), ("r", "y"), ("x", "x1"), ("x", "x2"), ("y", "y1")]
    graph = InfluenceGraph(edges)
    assert graph.upstream("x2") == (("x", 1), ("r", 2))
    assert graph.upstream("y1") == (("y", 1), ("r", 2))
    assert graph.upstream("x") == (("r", 1),)
    # Siblings do not influence each other.
    assert graph.distance("x1", "x2") is None
    assert graph.distance("x", "y1") is None
    order = graph.acting_order()
    for source, target in edges:
        assert order.index(source) < order.index(target)


def test_dag_shortest_path_wins():
    # a reaches d directly (length 1) and through b → c (length 3).
    graph = InfluenceGraph([("a", "b"), ("b", "c"), ("c", "d"), ("a", "d")])
    assert graph.upstream("d") == (("a", 1), ("c", 1), ("b", 2))
    assert graph.distance("a", "d") == 1


def test_dag_two_paths_of_length_two_and_three():
    # a → b → e (length 2) and a → c → d → e (length 3): a is at distance 2 from e.
    graph = InfluenceGraph([("a", "b"), ("b", "e"), ("a", "c"), ("c", "d"), ("d", "e")])
    assert dict(graph.upstream("e")) == {"b": 1, "d": 1, "a": 2, "c": 2}
    # Nearest first, ties in acting order.
    distances = [d for _, d in graph.upstream("e")]
    assert distances == sorted(distances)


def test_upstream_ties_follow_the_acting_order():
    graph = InfluenceGraph([("p", "t"), ("q", "t"), ("o", "p")], nodes=["q", "o"])
    # `nodes` fixes the order among unordered nodes: q and o first, then p, then t.
    assert graph.acting_order() == ("q", "o", "p", "t")
    # p comes first in the edges, but q acts first.
    assert graph.upstream("t") == (("q", 1), ("p", 1), ("o", 2))


def test_max_distance_limits():
    graph = InfluenceGraph.chain(["a", "b", "c", "d"])
    assert graph.upstream("d", max_distance=0) == ()
    assert graph.upstream("d", max_distance=1) == (("c", 1),)
    assert graph.upstream("d", max_distance=2) == (("c", 1), ("b", 2))
    assert graph.upstream("d", max_distance=10) == graph.upstream("d")


def test_max_distance_one_on_a_dag_gives_parents_only():
    graph = InfluenceGraph([("a", "b"), ("b", "c"), ("c", "d"), ("a", "d")])
    assert set(graph.upstream("d", max_distance=1)) == {("a", 1), ("c", 1)}


def test_isolated_nodes_are_kept():
    graph = InfluenceGraph([("a", "b")], nodes=["lonely"])
    assert "lonely" in graph
    assert len(graph) == 3
    assert graph.upstream("lonely") == ()


def test_duplicate_edges_count_once():
    graph = InfluenceGraph([("a", "b"), ("a", "b")])
    assert graph.successors("a") == ("b",)
    assert graph.predecessors("b") == ("a",)


def cycle_in(message):
    """The nodes of 'x' → 'y' → … → 'x' named in an error message."""
    names = re.findall(r"'(\w+)'", message.split("cycle")[-1])
    assert names[0] == names[-1]
    return names[:-1]


def is_rotation(found, cycle):
    return len(found) == len(cycle) and any(
        found == cycle[i:] + cycle[:i] for i in range(len(cycle))
    )


def test_cycle_raises_naming_the_cycle_and_edges():
    with pytest.raises(ValueError, match="edges") as error:
        InfluenceGraph([("a", "b"), ("b", "c"), ("c", "a")])
    assert is_rotation(cycle_in(str(error.value)), ["a", "b", "c"])


def test_cycle_behind_a_tail_names_only_the_cycle():
    # root → a → b → c → a, and c → tail: root and tail are not on the cycle.
    edges = [("root", "a"), ("a", "b"), ("b", "c"), ("c", "a"), ("c", "tail")]
    with pytest.raises(ValueError, match="edges") as error:
        InfluenceGraph(edges)
    assert is_rotation(cycle_in(str(error.value)), ["a", "b", "c"])


def test_two_node_cycle():
    with pytest.raises(ValueError, match="edges") as error:
        InfluenceGraph([("x", "y"), ("y", "x")])
    assert sorted(cycle_in(str(error.value))) == ["x", "y"]


def test_self_loop_raises():
    with pytest.raises(ValueError, match="edges"):
        InfluenceGraph([("a", "b"), ("b", "b")])


def test_malformed_edge_raises():
    with pytest.raises(ValueError, match="edges"):
        InfluenceGraph([("a", "b", "c")])


@pytest.mark.parametrize("max_distance", [-1, -5])
def test_negative_max_distance_raises(max_distance):
    graph = InfluenceGraph.chain(["a", "b"])
    with pytest.raises(ValueError, match="max_distance"):
        graph.upstream("b", max_distance=max_distance)


def test_non_integer_max_distance_is_a_type_error():
    graph = InfluenceGraph.chain(["a", "b"])
    with pytest.raises(TypeError, match="max_distance"):
        graph.upstream("b", max_distance=1.5)


@pytest.mark.parametrize(
    ("distance", "decay", "expected"),
    [
        (1, 0.6, 1.0),  # d = 1: 0.6^0
        (2, 0.5, 0.5),
        (3, 0.5, 0.25),
        (4, 0.5, 0.125),
        (1, 0.0, 1.0),  # 0^0 = 1: direct feedback is never switched off by the decay
        (2, 0.0, 0.0),
        (5, 1.0, 1.0),
    ],
)
def test_influence_weight_exact(distance, decay, expected):
    assert influence_weight(distance, decay) == expected


@pytest.mark.parametrize("decay", [0.6, 0.7, 0.9])
@pytest.mark.parametrize("distance", [1, 2, 3, 6])
def test_influence_weight_is_decay_to_the_d_minus_1(distance, decay):
    # decay**(d−1) against a product of d−1 factors: equal up to the rounding of repeated
    # multiplication, hence approx with rel=1e-12.
    product = 1.0
    for _ in range(distance - 1):
        product *= decay
    assert influence_weight(distance, decay) == pytest.approx(product, rel=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 30), st.floats(0, 1))
def test_influence_weight_is_decay_to_the_distance_minus_one(distance, decay):
    assert influence_weight(distance, decay) == decay ** (distance - 1)
