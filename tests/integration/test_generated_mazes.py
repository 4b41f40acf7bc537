"""Acceptance: on 50 generated perfect mazes the controller (kinematic body, in process)
always reaches the exit without touching a wall, and each exported tree agrees with its maze.

The 50 cases cover 4x4 to 12x12 mazes, every one of the 24 priority orders (twice, two of them
three times) and speeds 5 to 10. Each case is run once and its trace is shared by the checks,
so a failure names the property broken, the maze, its seed, the priority and the speed.
"""

from __future__ import annotations

import functools
import itertools
from collections import Counter
from dataclasses import dataclass
from typing import Literal

import pytest

from world.robot_model import FREENOVE_4WD
from actors.controller.tree import parse_edges
from bridge.messages import ControllerConfig
from tests.integration.conftest import Trace, trace_run
from world.cli import describe
from world.generator import generate_maze
from world.maze_file import STEP, Cell, Maze

PRIORITIES = list(itertools.permutations(("NORTH", "SOUTH", "EAST", "WEST")))
SPEEDS = (5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 7.5)
OPPOSITE = {"N": "S", "S": "N", "E": "W", "W": "E"}
COMPASS = {"N": "NORTH", "S": "SOUTH", "E": "EAST", "W": "WEST"}
SECONDS_PER_STOP = 3.5
"""The robot-time bound allows, beyond driving its walk at speed, this much per SENSING stop:
the pauses (0.2 s after STOP, 0.5 s at a junction, 0.5 s after a turn) and a quarter to a half
turn at rot_speed 2 (1.6 to 3.2 s). The 54 runs need 1.5 to 2.4 s per stop on average."""


@dataclass(frozen=True, kw_only=True)
class Case:
    """One generated maze and the controller configuration it is explored with."""

    width: int
    height: int
    seed: int
    priority: tuple[str, ...]
    speed: float
    intelligence: Literal["low", "mid", "high"] = "low"
    ctl_seed: int = 0

    @property
    def id(self) -> str:
        order = "".join(name[0] for name in self.priority)
        mid = f"_mid{self.ctl_seed}" if self.intelligence == "mid" else ""
        return f"{self.width}x{self.height}_s{self.seed}_{order}_v{self.speed:g}{mid}"

    def maze(self) -> Maze:
        return generate_maze(width=self.width, height=self.height, seed=self.seed)

    def config(self) -> ControllerConfig:
        return ControllerConfig(priority_list=list(self.priority), speed=self.speed,
                                intelligence=self.intelligence, seed=self.ctl_seed)


CASES = [
    Case(width=4 + i % 9, height=4 + (7 * i + i // 9) % 9, seed=1000 + i,
         priority=PRIORITIES[i % 24], speed=SPEEDS[i % 7])
    for i in range(50)
]
MID_CASES = [
    Case(width=8, height=8, seed=2001, priority=PRIORITIES[0], speed=8.0, intelligence="mid",
         ctl_seed=s)
    for s in (1, 2, 3)
] + [Case(width=11, height=7, seed=2002, priority=PRIORITIES[5], speed=6.0, intelligence="mid",
          ctl_seed=4)]


@functools.cache
def traced(case: Case) -> Trace:
    """The run of a case, once per session for all the checks that read it."""
    return trace_run(case.maze(), case.config())


# --- the maze's side of the checks -------------------------------------------------------


def kind(maze: Maze, cell: Cell) -> str:
    """junction (3+ open sides), corner (2 not opposite), straight, or dead end; the exit gap
    counts as an open side."""
    sides = maze.open_sides(cell)
    if len(sides) >= 3:
        return "junction"
    if len(sides) == 1:
        return "dead end"
    return "straight" if OPPOSITE[sides[0]] == sides[1] else "corner"


def direction(a: Cell, b: Cell) -> str:
    """The side of a that b lies on (a and b adjacent)."""
    return next(side for side, step in STEP.items() if (a[0] + step[0], a[1] + step[1]) == b)


def reduce_walk(walk: list[Cell]) -> list[Cell]:
    """A walk in a tree with every back-and-forth excursion cut out: the simple path."""
    path: list[Cell] = []
    for cell in walk:
        if len(path) >= 2 and path[-2] == cell:
            path.pop()
        else:
            path.append(cell)
    return path


# --- the tree's side -----------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Edge:
    """A tree edge as exported: the parent, then the child's slot, compass letter and type."""

    parent: str
    slot: str
    compass: str
    type: str


def edges(tree_dict: dict[str, dict[str, str]]) -> dict[str, Edge]:
    """Each child's edge from its parent, read from the labels "(L , N , E)"."""
    return {child: Edge(parent=parent, slot=edge.slot.value, compass=edge.action.letter, type=edge.type.value)
            for parent, children in parse_edges(tree_dict).items() for child, edge in children.items()}


def chain_to(name: str, tree: dict[str, Edge]) -> list[str]:
    """The node names from the root down to name."""
    chain = [name]
    while chain[-1] in tree:
        chain.append(tree[chain[-1]].parent)
    return chain[::-1]


def expect(ok: bool, case: Case, trace: Trace, detail: str) -> None:
    """Fail with what it takes to replay it: the case, the maze drawn, the problem, the
    cells each node was sensed in and the tree (no traceback of the harness)."""
    if ok:
        return
    result = trace.result
    cells = {name: sorted(set(cs), key=str) for name, cs in trace.node_cells.items()}
    pytest.fail(
        f"{case.id}: {detail}\n  generate_maze(width={case.width}, height={case.height}, "
        f"seed={case.seed}), priority {list(case.priority)}, speed {case.speed:g}, intelligence "
        f"{case.intelligence} seed {case.ctl_seed}; solved={result.solved} failure="
        f"{result.failure!r} t={result.t_s:.1f} s contacts={trace.contacts} balance="
        f"{result.balance_events}\n{describe(trace.world.maze)}\nsensed cells: {cells}\n"
        f"tree_dict: {result.tree_dict}", pytrace=False)


# --- the checks, shared by the low and mid runs ------------------------------------------


def check_solved(case: Case, trace: Trace) -> None:
    """Solved, no wall contact, within driving the walk at speed plus SECONDS_PER_STOP a stop."""
    result, world = trace.result, trace.world
    expect((result.solved, result.failure) == (True, None), case, trace, "not solved")
    expect(trace.contacts == 0, case, trace, f"{trace.contacts} wall contacts")
    drive_s = len(trace.walk) * world.pitch_m / FREENOVE_4WD.linear_speed_m_s(case.speed)
    stops = sum(len(cells) for cells in trace.node_cells.values())
    bound_s = drive_s + SECONDS_PER_STOP * stops
    expect(result.t_s <= bound_s, case, trace,
           f"robot time {result.t_s:.1f} s > {bound_s:.1f} s ({stops} stops)")


def check_nodes(case: Case, trace: Trace) -> None:
    """Every node the robot stopped at is one junction, corner or dead end (FINAL: the exit);
    OBSERVED nodes were never stopped at; the counters match the export."""
    maze, result = trace.world.maze, trace.result
    tree = edges(result.tree_dict)
    expect(result.number_of_nodes == len(result.tree_dict), case, trace,
           f"number_of_nodes {result.number_of_nodes} != {len(result.tree_dict)} in tree_dict")
    dead = sum(1 for e in tree.values() if e.type == "D")
    expect(result.number_of_dead_end == dead, case, trace,
           f"number_of_dead_end {result.number_of_dead_end} != {dead} D labels")
    unknown = sorted(set(trace.node_cells) - set(result.tree_dict))
    expect(not unknown, case, trace, f"sensed nodes missing from the tree: {unknown}")
    for name in result.tree_dict:
        cells = set(trace.node_cells.get(name, []))
        if name in tree and tree[name].type == "O":
            expect(not cells, case, trace, f"OBSERVED node {name} was sensed in {cells}")
            continue
        expect(len(cells) == 1, case, trace, f"node {name} sensed in cells {cells or '{}'}")
        (cell,) = cells
        expect(cell is not None, case, trace, f"node {name} sensed outside the maze")
        assert cell is not None
        if name == "FINAL":
            expect(cell in maze.exit_cells, case, trace, f"FINAL in {cell}, not the exit cell")
        elif name != "root":
            expect(kind(maze, cell) != "straight", case, trace,
                   f"node {name} sits in {cell}, a straight corridor cell")


def check_edges(case: Case, trace: Trace) -> None:
    """A child lies straight ahead of its parent in its compass direction, through open sides
    (FINAL may share its parent's cell when that is the exit cell, toward the exit gap)."""
    maze, cells = trace.world.maze, trace.node_cells
    for child, edge in edges(trace.result.tree_dict).items():
        if child not in cells or edge.parent not in cells:
            continue
        start, target = cells[edge.parent][0], cells[child][0]
        if child == "FINAL" and maze.exit == (start, edge.compass) and start == target:
            continue
        here, steps = start, 0
        while here != target and here is not None and maze.is_open(here, edge.compass):
            c, r = here[0] + STEP[edge.compass][0], here[1] + STEP[edge.compass][1]
            here = (c, r) if 0 <= c < maze.width and 0 <= r < maze.height else None
            steps += 1
        expect(here == target and steps >= 1, case, trace,
               f"{child} {target} is not straight {edge.compass} of {edge.parent} {start}")


def check_dead_ends(case: Case, trace: Trace) -> None:
    """No DEAD_END node has the exit (or FINAL) in its subtree."""
    exits = trace.world.maze.exit_cells
    tree = edges(trace.result.tree_dict)
    for name in trace.result.tree_dict:
        dead = [n for n in chain_to(name, tree) if n in tree and tree[n].type == "D"]
        if not dead:
            continue
        expect(name != "FINAL", case, trace, f"FINAL lies under DEAD_END {dead[0]}")
        at_exit = set(trace.node_cells.get(name, [])) & exits
        expect(not at_exit, case, trace,
               f"{name} in the exit cell {at_exit} lies under DEAD_END {dead[0]}")


def check_final_branch(case: Case, trace: Trace) -> None:
    """root -> FINAL stops, in order, at exactly the junctions and corners of the maze's unique
    start -> exit path (the exit cell once more for FINAL when it is a corner itself)."""
    maze = trace.world.maze
    graph = maze.graph()
    assert graph.number_of_edges() == graph.number_of_nodes() - 1  # perfect: one path only
    path = trace.world.shortest_path_cells()
    expected = [path[0]] + [c for c in path[1:] if kind(maze, c) in ("junction", "corner")]
    expected.append(path[-1])
    chain = chain_to("FINAL", edges(trace.result.tree_dict))
    got = [trace.node_cells.get(name, [None])[0] for name in chain]
    first = next((k for k, (g, e) in enumerate(zip(got, expected)) if g != e),
                 min(len(got), len(expected)))
    expect(got == expected, case, trace,
           f"FINAL branch {list(zip(chain, got))} != path stops {expected}; first difference "
           f"at position {first}: node {chain[first] if first < len(chain) else '-'} in "
           f"{got[first] if first < len(got) else '-'}, expected "
           f"{expected[first] if first < len(expected) else '-'}")


def check_trajectory(case: Case, trace: Trace) -> None:
    """The robot's walk follows corridors, crosses none more than twice (depth first), cut down
    to a simple path it is the start -> exit path, and the trajectory is the headings of its
    moves (the last one out through the exit gap)."""
    maze, walk = trace.world.maze, trace.walk
    graph = maze.graph()
    jump = next((k for k in range(1, len(walk)) if not graph.has_edge(walk[k - 1], walk[k])), 0)
    expect(not jump, case, trace, f"walk jumps {walk[jump - 1]} -> {walk[jump]}")
    crossings = Counter(frozenset(pair) for pair in zip(walk, walk[1:]))
    worst = max(crossings, key=crossings.__getitem__, default=None)
    expect(worst is None or crossings[worst] <= 2, case, trace,
           f"corridor {sorted(worst or [])} crossed {None if worst is None else crossings[worst]} times")
    expect(reduce_walk(walk) == trace.world.shortest_path_cells(), case, trace,
           f"walk cut down {reduce_walk(walk)} is not the start-exit path")
    assert maze.exit is not None
    moves = [direction(a, b) for a, b in zip(walk, walk[1:])] + [maze.exit[1]]
    headings = [COMPASS[m] for m, _ in itertools.groupby(moves)]
    expect(trace.result.trajectory == headings, case, trace,
           f"trajectory {trace.result.trajectory} != headings of the walk {headings}")


# --- the tests ---------------------------------------------------------------------------


def test_the_cases_cover_the_sizes_orders_and_speeds() -> None:
    assert {c.priority for c in CASES} == set(PRIORITIES)
    assert {c.speed for c in CASES} == set(SPEEDS)
    assert {c.width for c in CASES} == set(range(4, 13)) == {c.height for c in CASES}
    assert len({(c.width, c.height, c.seed) for c in CASES}) == 50


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_solved_without_contact_in_bounded_time(case: Case) -> None:
    check_solved(case, traced(case))


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_every_node_sits_at_a_junction_corner_or_dead_end(case: Case) -> None:
    check_nodes(case, traced(case))


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_children_lie_straight_ahead_of_their_parent(case: Case) -> None:
    check_edges(case, traced(case))


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_no_dead_end_subtree_holds_the_exit(case: Case) -> None:
    check_dead_ends(case, traced(case))


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_final_branch_is_the_unique_start_exit_path(case: Case) -> None:
    check_final_branch(case, traced(case))


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_trajectory_follows_the_path(case: Case) -> None:
    check_trajectory(case, traced(case))


@pytest.mark.parametrize("case", MID_CASES, ids=lambda c: c.id)
def test_mid_runs_are_solved_consistent_and_reproducible(case: Case) -> None:
    trace = traced(case)
    for check in (check_solved, check_nodes, check_edges, check_dead_ends, check_final_branch,
                  check_trajectory):
        check(case, trace)
    again = trace_run(case.maze(), case.config())
    assert again.result.tree_dict == trace.result.tree_dict
    assert again.result.performed_com_actions == trace.result.performed_com_actions


def test_mid_seeds_change_the_exploration() -> None:
    same_maze = [c for c in MID_CASES if (c.width, c.height, c.seed) == (8, 8, 2001)]
    trees = {str(traced(c).result.tree_dict) for c in same_maze}
    assert len(trees) > 1
