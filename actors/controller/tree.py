"""The exploration tree of the report (SPEC §6): nodes, update rules, naming and export.

A node is a place where the robot stopped to sense. Children are named by slot letter and a
counter shared by the whole tree (``R_n4``, ``L_n5``...); the root is ``root``; the node where the
goal is reached becomes ``FINAL``. Following a known route (intelligence high), only the chosen
child is added; the other open sides wait in ``Node.unrecorded`` until ``reveal`` adds them.

The tree's edges are ``Edge`` records (``Tree.edges``); only the export, ``build_tree_dict``
(run.json's ``tree_dict``), writes each as the report's label ``(L , N , O)``, and
``Edge.parse``/``parse_edges`` are the one reader of those labels.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from actors.controller.enums import ControllerFailure, NodeType, Slot
from world.enums import Compass

SLOT_ORDER = (Slot.LEFT, Slot.MID, Slot.RIGHT)
"""Depth-first export order of the children."""
LABEL_FORM = "(L|M|R , N|E|S|W , O|E|D|F)"
"""The form of an edge label, for error messages."""
_LABEL = re.compile(r"\(\s*([LMR])\s*,\s*([NESW])\s*,\s*([OEDF])\s*\)")

TreeDict = dict[str, dict[str, str]]
"""The report's export of a tree: node -> {child: edge label}, depth-first, leaves {}."""
Edges = dict[str, dict[str, "Edge"]]
"""A tree as its edges: node -> {child: Edge}, in the export's order."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Edge:
    """The edge from a node to a child: the child's slot, the compass action that leads there and
    the child's type."""

    slot: Slot
    action: Compass
    type: NodeType

    @property
    def label(self) -> str:
        """The report's label, e.g. ``(L , N , O)``."""
        return f"({self.slot.value} , {self.action.letter} , {self.type.value})"

    @classmethod
    def parse(cls, label: object) -> Edge:
        """The edge a label stands for (spaces around its letters are free); ValueError (one
        line, naming the label) for anything else."""
        match = _LABEL.fullmatch(label.strip()) if isinstance(label, str) else None
        if match is None:
            raise ValueError(f"{label!r} is not a '{LABEL_FORM}' label")
        slot, action, node_type = match.groups()
        return cls(slot=Slot(slot), action=Compass.parse(action), type=NodeType(node_type))


def parse_edges(tree_dict: object) -> Edges:
    """A ``tree_dict`` export read back as edges; ValueError (one line) naming the first thing in
    it that is not a mapping of node -> {child: label}, or not a label."""
    if not isinstance(tree_dict, Mapping):
        raise ValueError(f"tree_dict is a {type(tree_dict).__name__}, not a mapping of node -> {{child: label}}")
    out: Edges = {}
    for parent, children in tree_dict.items():
        if not isinstance(children, Mapping):
            raise ValueError(f"tree_dict[{parent!r}] is a {type(children).__name__}, not a mapping of child -> label")
        edges = out[parent] = {}
        for child, label in children.items():
            try:
                edges[child] = Edge.parse(label)
            except ValueError as exc:
                raise ValueError(f"tree_dict[{parent!r}][{child!r}] = {exc}") from None
    return out


@dataclass(eq=False, kw_only=True)
class Node:
    """A stop of the robot: its compass action from the parent, its type and three children."""

    name: str
    action: Compass | None
    parent: Node | None = None
    type: NodeType = NodeType.OBSERVED
    children: dict[Slot, Node] = field(default_factory=dict)
    unrecorded: list[tuple[Slot, Compass]] = field(default_factory=list)
    """Open sides seen here but left out of the tree while a route was followed."""

    @property
    def is_leaf(self) -> bool:
        return not self.children

    def describe(self) -> str:
        """One-line summary for the logs (names, never enum reprs)."""
        kids = ", ".join(f"{s.name}: {n.name}" for s, n in self.children.items()) or "-"
        return (f"[{self.name} {self.type.name} action={self.action.name if self.action else None} "
                f"parent={self.parent.name if self.parent else None} children={kids}]")


def slot_of(action: Compass, heading: Compass) -> Slot | None:
    """The slot an action takes relative to the heading (None for behind)."""
    if action is heading:
        return Slot.MID
    if action is heading.left:
        return Slot.LEFT
    if action is heading.right:
        return Slot.RIGHT
    return None


class Tree:
    """The tree, its current node and the counters the results report."""

    def __init__(self) -> None:
        self.root = Node(name="root", action=None)
        self.current = self.root
        self.number_of_nodes = 1
        self.number_of_dead_end = 0
        self.version = 0
        """Bumped on every change, so that the caller knows when to publish a snapshot."""
        self._next_id = 2

    def update_exploring(self, actions: list[Compass], chosen: Compass | None,
                         heading: Compass, *, only_chosen: bool = False) -> list[Node]:
        """EXPLORING at SENSING: add the observed children, mark current EXPLORED, follow chosen.

        actions are in the control policy's order (right, left, front), which fixes the names.
        With only_chosen (a route is followed) the other actions are kept in ``unrecorded``
        instead of becoming OBSERVED children. Returns the nodes added.
        """
        cur = self.current
        added: list[Node] = []
        for action in actions:
            slot = slot_of(action, heading)
            if slot is None or slot in cur.children:
                continue
            if only_chosen and action is not chosen:
                if (slot, action) not in cur.unrecorded:
                    cur.unrecorded.append((slot, action))
                continue
            added.append(self._add_child(cur, slot, action))
        if added or cur.type is not NodeType.EXPLORED:
            self.version += 1
        cur.type = NodeType.EXPLORED
        slot = None if chosen is None else slot_of(chosen, heading)
        if slot is not None and slot in cur.children:
            self.current = cur.children[slot]
            self.version += 1
        return added

    def reveal(self) -> list[Node]:
        """Add every unrecorded side as an OBSERVED child (the route was dropped: exploring as
        low must know them); returns the nodes added, root first."""
        added: list[Node] = []
        stack = [self.root]
        while stack:
            node = stack.pop()
            for slot, action in node.unrecorded:
                if slot not in node.children:
                    added.append(self._add_child(node, slot, action))
            node.unrecorded.clear()
            stack.extend(node.children[s] for s in reversed(SLOT_ORDER) if s in node.children)
        if added:
            self.version += 1
        return added

    def _add_child(self, parent: Node, slot: Slot, action: Compass) -> Node:
        node = Node(name=f"{slot.value}_n{self._next_id}", action=action, parent=parent)
        self._next_id += 1
        parent.children[slot] = node
        self.number_of_nodes += 1
        return node

    def update_escaping(self, chosen: Compass | None) -> bool:
        """ESCAPING at SENSING: a leaf or all-dead-end node becomes DEAD_END and current moves to
        its parent (returns True); otherwise current moves to the child whose action was chosen.

        Raises ControllerFailure when no child matches (the original's "escaping error").
        """
        cur = self.current
        if all(child.type is NodeType.DEAD_END for child in cur.children.values()):
            cur.type = NodeType.DEAD_END
            self.number_of_dead_end += 1
            self.version += 1
            if cur.parent is not None:
                self.current = cur.parent
            return True
        for slot in SLOT_ORDER:
            child = cur.children.get(slot)
            if child is not None and child.action is chosen:
                self.current = child
                self.version += 1
                return False
        raise ControllerFailure(
            f"escaping error: node {cur.name} has no child toward "
            f"{chosen.name if chosen else None}")

    def finalize(self) -> None:
        """The goal is reached at the current node: it becomes FINAL."""
        self.current.name = "FINAL"
        self.current.type = NodeType.FINAL
        self.version += 1

    def edges(self) -> Edges:
        """The tree as its edges: depth-first in L, M, R order, every node a key, leaves {}."""
        out: Edges = {}
        stack = [self.root]
        while stack:
            node = stack.pop()
            kids = [(s, node.children[s]) for s in SLOT_ORDER if s in node.children]
            out[node.name] = {child.name: Edge(slot=slot, action=child.action, type=child.type)
                              for slot, child in kids if child.action is not None}
            stack.extend(child for _, child in reversed(kids))
        return out

    def build_tree_dict(self) -> TreeDict:
        """The report's export (run.json's ``tree_dict``): ``edges``, each one as its label."""
        return {node: {child: edge.label for child, edge in kids.items()} for node, kids in self.edges().items()}
