"""The SPEC §6 tree of a cell-map run, so that the report's results tools work for every strategy.

A node is a cell where the report's robot would have stopped to sense: the start (``root``) and
every cell that is not a straight corridor (a junction, a corner, a dead end). Corridor cells
lie on the passage between two nodes. When the robot first reaches a node cell, the node is the
child its passage stood for; it becomes EXPLORED and gets one OBSERVED child per open side but
the one it came in by (right, left, front: the report's names and slots, relative to the way it
came). So the tree is the spanning tree of first visits:

- a passage that leads back onto a node cell already in the tree closed a loop: its child
  becomes DEAD_END (it led to no new ground), as does a dead-end cell;
- a node whose children are all DEAD_END becomes DEAD_END too (the root never does);
- the node the robot is heading for when the gate ends the run becomes FINAL (and the nodes
  above it are EXPLORED again if a loop had marked them).

On a perfect maze, Trémaux makes the report's moves and this is the report's tree, names included.
The current node (``tree.current``, the Decision's ``node``) is the node at the far end of the
passage the robot is on, or the child standing for it while that end is unknown.
"""

from __future__ import annotations

from actors.controller.cellmap import CellMap, neighbour
from actors.controller.enums import NodeType
from world.enums import Compass
from actors.controller.tree import Node, Tree
from world.dimensions import Cell


class VisitTree:
    """Builds the report's Tree from the cells a cell-map run reaches."""

    def __init__(self, *, start: Cell, cmap: CellMap) -> None:
        self.tree = Tree()
        self.start = start
        self.cmap = cmap
        self.node_at: dict[Cell, Node] = {}
        self._child: dict[tuple[Cell, Compass], Node] = {}
        """The OBSERVED child each side of a node cell stood for, when it was first seen."""
        self._passage: tuple[Cell, Compass] | None = None
        """The node cell the robot last left, and the side it left by."""

    def is_node(self, cell: Cell) -> bool:
        """The start, or any cell that is not a straight corridor (all four sides known)."""
        if cell == self.start or not self.cmap.known(cell):
            return True
        sides = self.cmap.open_sides(cell)
        return not (len(sides) == 2 and sides[0] is sides[1].opposite)

    def arrive(self, cell: Cell, heading: Compass) -> None:
        """The robot reached cell (sides sensed) heading this way: add or close what it found."""
        if not self.is_node(cell):
            return
        passage = self._passage
        if passage is not None and passage[0] == cell:
            return  # it turned round on the passage and came back
        standing_for = self._child.get(passage) if passage is not None else None
        if cell not in self.node_at:
            node = self.tree.root if passage is None else standing_for
            if node is None or node.type is not NodeType.OBSERVED:
                return  # reached by a side that was never a child (cannot happen on a sensed map)
            self.node_at[cell] = node
            self.tree.current = node
            actions = [s for s in (heading.right, heading.left, heading) if self.cmap.is_open(cell, s)]
            for child in self.tree.update_exploring(actions, None, heading):
                self._child[(cell, child.action)] = child  # type: ignore[index]  # action is Optional on Node; a child made here always has one
            if not node.children and node is not self.tree.root:
                self._dead_end(node)
        elif standing_for is not None and standing_for.type is NodeType.OBSERVED:
            self._dead_end(standing_for)  # a new passage back onto known ground: a loop

    def leave(self, cell: Cell, side: Compass) -> None:
        """The robot leaves cell by side: follow the passage to the node it leads to."""
        if self.is_node(cell):
            self._passage = (cell, side)
        end = self._passage_end(cell, side)
        target = self.node_at.get(end) if end is not None else None
        if target is None and self._passage is not None:
            target = self._child.get(self._passage)
        if target is not None and target is not self.tree.current:
            self.tree.current = target
            self.tree.version += 1

    def finalize(self) -> None:
        """The gate ended the run: the current node is FINAL, its ancestors EXPLORED."""
        tree = self.tree
        node: Node | None = tree.current
        while node is not None:
            if node.type is NodeType.DEAD_END:
                node.type = NodeType.EXPLORED
                tree.number_of_dead_end -= 1
            node = node.parent
        tree.finalize()

    def _dead_end(self, node: Node) -> None:
        tree = self.tree
        node.type = NodeType.DEAD_END
        tree.number_of_dead_end += 1
        tree.version += 1
        parent = node.parent
        if (parent is not None and parent is not tree.root and parent.type is NodeType.EXPLORED
                and all(child.type is NodeType.DEAD_END for child in parent.children.values())):
            self._dead_end(parent)

    def _passage_end(self, cell: Cell, side: Compass) -> Cell | None:
        """The first node cell beyond cell that way, through corridor cells; None if unknown."""
        nxt = neighbour(cell, side)
        for _ in range(len(self.cmap.visited) + 1):
            if not self.cmap.known(nxt):
                return None
            if self.is_node(nxt):
                return nxt
            nxt = neighbour(nxt, side)
        return None
