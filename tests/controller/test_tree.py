"""The exploration tree: naming, the EXPLORING and ESCAPING rules, FINAL and the export."""

from __future__ import annotations

import json
from typing import Any

import pytest

from actors.controller.enums import ControllerFailure, NodeType, Slot
from world.enums import Compass
from actors.controller.tree import Edge, Tree, parse_edges, slot_of

N, S, E, W = Compass.NORTH, Compass.SOUTH, Compass.EAST, Compass.WEST


def test_slots_are_relative_to_the_heading() -> None:
    assert [slot_of(a, W) for a in (W, S, N, E)] == [Slot.MID, Slot.LEFT, Slot.RIGHT, None]


def test_children_are_named_in_the_order_right_left_front_with_a_shared_counter() -> None:
    tree = Tree()
    tree.update_exploring([N], N, heading=N)
    assert tree.current.name == "M_n2"
    tree.update_exploring([W], W, heading=N)  # a corner: only the left is open
    assert tree.current.name == "L_n3"
    added = tree.update_exploring([N, S, W], S, heading=W)  # right, left, front
    assert [n.name for n in added] == ["R_n4", "L_n5", "M_n6"]
    assert tree.current.name == "L_n5" and tree.current.action is S
    assert tree.number_of_nodes == 6  # the root counts


def test_exploring_marks_current_explored_and_children_observed() -> None:
    tree = Tree()
    tree.update_exploring([E, N], N, heading=N)
    root = tree.root
    assert root.type is NodeType.EXPLORED
    assert {s: (n.type, n.action) for s, n in root.children.items()} == {
        Slot.RIGHT: (NodeType.OBSERVED, E), Slot.MID: (NodeType.OBSERVED, N)}
    assert tree.current is root.children[Slot.MID]


def test_exploring_never_overwrites_a_filled_slot() -> None:
    tree = Tree()
    tree.update_exploring([E, N], None, heading=N)
    first = tree.root.children[Slot.RIGHT]
    added = tree.update_exploring([E, W], None, heading=N)
    assert [n.name for n in added] == ["L_n4"]
    assert tree.root.children[Slot.RIGHT] is first
    assert tree.current is tree.root  # no chosen action: current stays


def test_escaping_a_leaf_marks_it_dead_end_and_goes_to_the_parent() -> None:
    tree = Tree()
    tree.update_exploring([N], N, heading=N)
    leaf = tree.current
    assert tree.update_escaping(S) is True
    assert leaf.type is NodeType.DEAD_END and tree.current is tree.root
    assert tree.number_of_dead_end == 1


def test_escaping_a_node_whose_children_are_all_dead_ends_marks_it_too() -> None:
    tree = Tree()
    tree.update_exploring([N], N, heading=N)
    node = tree.current
    tree.update_exploring([E, W], E, heading=N)
    tree.update_escaping(W)  # R_n3 dead end, back to M_n2
    tree.current = node.children[Slot.LEFT]
    tree.update_escaping(E)  # L_n4 dead end, back to M_n2
    assert tree.current is node
    assert tree.update_escaping(S) is True
    assert node.type is NodeType.DEAD_END and tree.current is tree.root
    assert tree.number_of_dead_end == 3


def test_escaping_follows_the_chosen_observed_child() -> None:
    tree = Tree()
    tree.update_exploring([E, W], E, heading=N)
    tree.update_escaping(W)  # R_n2 is a dead end
    assert tree.update_escaping(W) is False
    assert tree.current.name == "L_n3" and tree.current.type is NodeType.OBSERVED


def test_escaping_error_when_no_child_matches() -> None:
    tree = Tree()
    tree.update_exploring([E, W], E, heading=N)
    tree.current.type = NodeType.EXPLORED  # R_n2 explored, not a dead end
    tree.current = tree.root
    with pytest.raises(ControllerFailure, match="escaping error: node root has no child toward SOUTH"):
        tree.update_escaping(S)


def test_finalize_renames_the_current_node() -> None:
    tree = Tree()
    tree.update_exploring([N], N, heading=N)
    tree.update_exploring([E], E, heading=N)
    tree.finalize()
    assert tree.build_tree_dict() == {
        "root": {"M_n2": "(M , N , E)"}, "M_n2": {"FINAL": "(R , E , F)"}, "FINAL": {}}
    assert tree.number_of_nodes == 3


def test_build_tree_dict_is_depth_first_left_mid_right_with_leaves() -> None:
    tree = Tree()
    tree.update_exploring([N], N, heading=N)
    tree.update_exploring([E, W, N], E, heading=N)  # R_n3, L_n4, M_n5
    tree.update_escaping(W)  # R_n3 dead end
    out = tree.build_tree_dict()
    assert list(out) == ["root", "M_n2", "L_n4", "M_n5", "R_n3"]
    assert out["M_n2"] == {"L_n4": "(L , W , O)", "M_n5": "(M , N , O)", "R_n3": "(R , E , D)"}
    assert list(out["M_n2"]) == ["L_n4", "M_n5", "R_n3"]
    assert out["L_n4"] == out["M_n5"] == out["R_n3"] == {}


def test_the_edges_are_records_and_the_export_writes_each_as_its_label() -> None:
    tree = Tree()
    tree.update_exploring([N], N, heading=N)
    tree.update_exploring([E, W, N], E, heading=N)
    tree.update_escaping(W)
    edges = tree.edges()
    assert edges["M_n2"]["R_n3"] == Edge(slot=Slot.RIGHT, action=E, type=NodeType.DEAD_END)
    assert edges["M_n2"]["R_n3"].label == "(R , E , D)"
    assert tree.build_tree_dict() == {node: {child: edge.label for child, edge in kids.items()}
                                      for node, kids in edges.items()}


def test_the_published_trees_read_back_as_edges_export_byte_for_byte(reference_runs: dict[str, Any]) -> None:
    for run in reference_runs.values():
        exported = {node: {child: edge.label for child, edge in kids.items()}
                    for node, kids in parse_edges(run["tree_dict"]).items()}
        assert json.dumps(exported) == json.dumps(run["tree_dict"])


def test_a_label_reads_with_free_spaces_and_a_bad_one_is_one_line_naming_it() -> None:
    assert Edge.parse(" (L,W ,  F) ") == Edge(slot=Slot.LEFT, action=W, type=NodeType.FINAL)
    for label in ("(M , N , Q)", "(M , N)", "M , N , E", 3):
        with pytest.raises(ValueError, match="is not a") as err:
            Edge.parse(label)
        assert repr(label) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ValueError, match=r"tree_dict\['root'\]\['M_n2'\] = '\(M , X , E\)' is not a"):
        parse_edges({"root": {"M_n2": "(M , X , E)"}})


def test_a_chain_deeper_than_the_recursion_limit_exports() -> None:
    tree = Tree()
    for _ in range(1500):
        tree.update_exploring([N], N, heading=N)
    out = tree.build_tree_dict()
    assert len(out) == 1501 and out["M_n1500"] == {"M_n1501": "(M , N , O)"} and out["M_n1501"] == {}


def test_version_changes_with_every_update() -> None:
    tree = Tree()
    v0 = tree.version
    tree.update_exploring([N], N, heading=N)
    v1 = tree.version
    tree.update_escaping(S)
    assert v0 < v1 < tree.version


def test_following_a_route_adds_only_the_chosen_child_and_keeps_the_others_aside() -> None:
    tree = Tree()
    tree.update_exploring([E, W, N], W, heading=N, only_chosen=True)  # right, left, front
    assert [n.name for n in tree.root.children.values()] == ["L_n2"]
    assert tree.root.unrecorded == [(Slot.RIGHT, E), (Slot.MID, N)]
    tree.update_exploring([S, N], N, heading=W, only_chosen=True)
    assert tree.build_tree_dict() == {"root": {"L_n2": "(L , W , E)"},
                                      "L_n2": {"R_n3": "(R , N , O)"}, "R_n3": {}}
    assert tree.number_of_nodes == 3


def test_reveal_adds_the_sides_kept_aside_as_observed_depth_first() -> None:
    tree = Tree()
    tree.update_exploring([E, W, N], W, heading=N, only_chosen=True)
    tree.update_exploring([S, N], N, heading=W, only_chosen=True)
    version = tree.version
    added = tree.reveal()
    assert [(n.name, n.parent and n.parent.name, n.type) for n in added] == [
        ("R_n4", "root", NodeType.OBSERVED), ("M_n5", "root", NodeType.OBSERVED),
        ("L_n6", "L_n2", NodeType.OBSERVED)]
    assert tree.version > version and tree.number_of_nodes == 6
    assert tree.current.name == "R_n3"
    assert tree.reveal() == [] and tree.root.unrecorded == []
