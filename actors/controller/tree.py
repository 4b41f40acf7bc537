"""The exploration tree of the report (SPEC §6): nodes, update rules, naming and export.

A node is a place where the robot stopped to sense. Children are named by slot letter and a
counter shared by the whole tree (``R_n4``, ``L_n5``...); the root is ``root``; the node where the
goal is reached becomes ``FINAL``. Following a known route (intelligence high), only the chosen
child is added; the other open sides wait in ``Node.unrecorded`` until ``reveal`` adds them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from actors.controller.enums import ControllerFailure, NodeType, Slot
from world.enums import Compass

SLOT_ORDER = (Slot.LEFT, Slot.MID, Slot.RIGHT)
"""Depth-first export order of the children."""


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

    def build_tree_dict(self) -> dict[str, dict[str, str]]:
        """The report's export: depth-first in L, M, R order, every node a key, leaves {}."""
        out: dict[str, dict[str, str]] = {}

        def visit(node: Node) -> None:
            kids = [(s, node.children[s]) for s in SLOT_ORDER if s in node.children]
            out[node.name] = {
                child.name: f"({slot.value} , {child.action.letter} , {child.type.value})"
                for slot, child in kids
                if child.action is not None
            }
            for _, child in kids:
                visit(child)

        visit(self.root)
        return out
