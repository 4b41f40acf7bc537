"""The cell controller in process on the kinematic body: the Controller interface, Trémaux making
the report's moves on perfect mazes, flood fill's three phases, and clean failures."""

from __future__ import annotations

import dataclasses
from typing import Any

import msgspec
import pytest

from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import frame_of, run_lockstep
from actors.controller.cell_controller import CellController
from actors.controller.cellmap import neighbour
from world.enums import Compass
from bridge.messages import CellMapSnapshot, ControllerConfig, Decision, RunResult, TreeSnapshot
from controller_helpers import MAZE_1, FakeBody, drive, oracle_run
from world.generator import generate_maze
from world.geometry import World, build_world
from world.loops import generate_loop_maze
from world.maze_file import Cell, Maze, load_maze

FAST = ControllerConfig(speed=10.0, rot_speed=4.0)
Event = tuple[Decision | TreeSnapshot | CellMapSnapshot, Cell | None]
"""A drained event and the body's true cell then."""


def run_cell(maze: Maze, config: ControllerConfig, *, world: World | None = None
             ) -> tuple[RunResult, KinematicSim, CellController, list[Event]]:
    """One run to its end; the events drained along the way, each with the body's true cell."""
    world = world or build_world(maze)
    sim = KinematicSim(world=world)
    ctl = CellController(config=config)
    events: list[Event] = []
    result = run_lockstep(sim, ctl, on_events=lambda evs: events.extend(
        (e, world.cell_at((pose := sim.truth()).x_m, pose.y_m)) for e in evs), max_steps=100_000)
    assert result is not None, f"{maze.name}: not finished"
    return result, sim, ctl, events


def _config(maze: Maze, strategy: str, **changes: Any) -> ControllerConfig:
    return msgspec.structs.replace(FAST, strategy=strategy, start_cell=maze.start,
                                   goal_cells=sorted(maze.goal_cells), **changes)


@pytest.mark.parametrize("priority", ["SWEN", "NWES"])
def test_tremaux_on_maze_1_reproduces_the_published_runs(priority: str, reference_runs: dict[str, Any]) -> None:
    ref = reference_runs[f"Maze_1_{priority}_0"]
    maze = load_maze(MAZE_1)
    result, sim, ctl, _ = run_cell(maze, _config(maze, "tremaux", priority_list=ref["priority_list"]))
    assert (result.solved, result.failure) == (True, None)
    assert result.tree_dict == ref["tree_dict"]
    assert (result.number_of_nodes, result.number_of_dead_end) == (ref["number_of_nodes"], ref["number_of_dead_end"])
    assert result.trajectory == ref["trajectory"]
    assert sim.truth().contacts == 0 and ctl.cell_map.mismatches(maze) == []


@pytest.mark.parametrize("seed", range(8))
def test_tremaux_on_perfect_mazes_makes_the_reports_moves(seed: int) -> None:
    maze = generate_maze(width=4 + seed % 7, height=4 + (seed * 3) % 7, seed=seed)
    priority = [["NORTH", "SOUTH", "EAST", "WEST"], ["WEST", "EAST", "SOUTH", "NORTH"]][seed % 2]
    result, sim, ctl, _ = run_cell(maze, _config(maze, "tremaux", priority_list=priority))
    tree, nodes, dead, trajectory = oracle_run(maze, priority)
    assert result.solved and result.tree_dict == tree and result.trajectory == trajectory
    assert (result.number_of_nodes, result.number_of_dead_end) == (nodes, dead)
    assert sim.truth().contacts == 0 and ctl.cell_map.mismatches(maze) == []


def _is_corridor(maze: Maze, cell: Cell | None) -> bool:
    assert cell is not None
    sides = maze.open_sides(cell)
    return sorted(sides) in (["N", "S"], ["E", "W"])


def test_sensing_decisions_are_at_node_cells_and_running_ones_in_corridors() -> None:
    maze = generate_loop_maze(width=8, height=8, loops=6, seed=4)
    result, sim, ctl, events = run_cell(maze, _config(maze, "tremaux"))
    assert result.solved and sim.truth().contacts == 0
    decisions = [(e, cell) for e, cell in events if isinstance(e, Decision)]
    assert decisions[0][0].state == "SENSING" and decisions[0][1] == maze.start
    assert result.cycles == len(decisions)
    for decision, cell in decisions[1:]:
        corridor = _is_corridor(maze, cell)
        assert (decision.state, decision.position) == (("RUNNING", "CORRIDOR") if corridor else ("SENSING", "JUNCTION"))
        assert decision.chosen[0] in ("RUN", "ROTATE") and list(decision.chosen) in [list(c) for c in decision.candidates]
    trees = [e for e, _ in events if isinstance(e, TreeSnapshot)]
    assert trees[-1].tree_dict == result.tree_dict and trees[-1].current == "FINAL"


def test_snapshots_stay_linear_in_the_size_of_what_they_show() -> None:
    """A snapshot is O(size): one per change of the tree or the map would make a run quadratic."""
    maze = generate_loop_maze(width=16, height=16, loops=16, seed=7)
    result, _, ctl, events = run_cell(maze, _config(maze, "tremaux"))
    trees = [e for e, _ in events if isinstance(e, TreeSnapshot)]
    maps = [e for e, _ in events if isinstance(e, CellMapSnapshot)]
    assert result.solved and trees[-1].tree_dict == result.tree_dict and trees[-1].current == "FINAL"
    assert len(trees) < ctl.tree.version / 3 and len(maps) < ctl.cell_map.version / 3
    # One snapshot per change would publish about half a version's worth of each (over 100x the size).
    assert sum(t.number_of_nodes for t in trees) <= 40 * result.number_of_nodes
    assert sum(len(m.visited) for m in maps) <= 40 * len(ctl.cell_map.visited)


def test_floodfill_passes_the_gate_searching_and_ends_at_it_on_the_speed_run() -> None:
    maze = generate_loop_maze(width=8, height=8, loops=8, seed=5)
    world = build_world(maze)
    sim = KinematicSim(world=world)
    ctl = CellController(config=_config(maze, "floodfill"))
    modes: list[str] = []
    gate_seen_in: set[str] = set()

    def watch(events: list[Any]) -> None:
        modes.extend(e.mode for e in events if isinstance(e, Decision) and (not modes or modes[-1] != e.mode))
        if sim.sense().gate:
            gate_seen_in.add(modes[-1])

    result = run_lockstep(sim, ctl, on_events=watch)
    assert result is not None and (result.solved, result.failure) == (True, None)
    assert modes == ["EXPLORING", "RETURNING", "SPEED_RUN"]
    assert gate_seen_in >= {"EXPLORING", "SPEED_RUN"}  # passed searching, and the run went on
    assert sim.truth().contacts == 0 and ctl.cell_map.mismatches(maze) == []
    path = ctl.strategy.path  # type: ignore[attr-defined]  # the flood fill strategy's own
    assert path[0] == maze.start and path[-1] in maze.goal_cells
    assert len(path) == len(world.shortest_path_cells())  # the map holds a shortest path here


def test_a_run_that_cannot_be_configured_is_refused_in_one_line() -> None:
    for config, message in [
        (ControllerConfig(), "strategy 'tree' is not a cell-map strategy"),
        (ControllerConfig(strategy="floodfill"), "strategy floodfill needs goal_cells"),
        (ControllerConfig(strategy="tremaux", priority_list=["NORTH"]), "priority_list NORTH must name each"),
    ]:
        with pytest.raises(ValueError, match=message) as info:
            CellController(config=config)
        assert "\n" not in str(info.value)


def test_hot_reload_changes_speed_and_priority_but_not_the_strategy_or_the_goal() -> None:
    maze = generate_loop_maze(width=6, height=6, loops=4, seed=6)
    config = _config(maze, "floodfill", speed=6.0)
    ctl = CellController(config=config)
    with pytest.raises(ValueError, match="strategy, goal_cells cannot change during a run") as info:
        ctl.configure(msgspec.structs.replace(config, strategy="tremaux", goal_cells=[(0, 5)]))
    assert "\n" not in str(info.value)
    sim = KinematicSim(world=build_world(maze))
    run_lockstep(sim, ctl, max_steps=200)
    ctl.configure(msgspec.structs.replace(config, speed=10.0, priority_list=["SOUTH", "EAST", "WEST", "NORTH"]))
    result = run_lockstep(sim, ctl)
    assert result is not None and ctl._motion is not None
    assert result.solved and ctl.config.speed == 10.0 and ctl._motion.config.speed == 10.0
    assert ctl.strategy.priority[0] is Compass.SOUTH


def test_abort_and_the_time_budget_end_the_run_cleanly() -> None:
    maze = generate_loop_maze(width=6, height=6, loops=4, seed=7)
    sim = KinematicSim(world=build_world(maze))
    ctl = CellController(config=_config(maze, "tremaux"))
    run_lockstep(sim, ctl, max_steps=50)
    ctl.abort("operator said so")
    result = run_lockstep(sim, ctl)
    assert result is not None and (result.solved, result.failure) == (False, "aborted: operator said so")
    assert ctl.step(frame_of(sim, 999)) == (0.0, 0.0)  # finished: wheels off
    result, *_ = run_cell(maze, _config(maze, "tremaux", time_budget_s=5.0))
    assert (result.solved, result.failure) == (False, "robot-time budget of 5 s exceeded")


def test_a_rotation_that_never_gets_there_fails_after_max_rot_attempts() -> None:
    # front and right walls, left open: the only way is WEST, but the wheels slip (no yaw)
    body = FakeBody(readings=lambda b: (0.135, None, 0.195), yaw_deg=90.0, spin_gain=0.0)
    ctl = CellController(config=ControllerConfig(strategy="tremaux", max_rot_attempts=3))
    drive(ctl, body, max_steps=3000)
    assert ctl.result is not None and ctl.result.failure == "max rotation attempts (3) reached turning to WEST"


def test_a_start_too_close_to_a_side_wall_balances_first() -> None:
    maze = generate_loop_maze(width=6, height=6, loops=3, seed=8)
    world = build_world(maze)
    x, y, yaw = world.start_pose
    shifted = dataclasses.replace(world, start_pose=(x + 0.08, y, yaw))  # right reading 0.115 m
    result, sim, ctl, _ = run_cell(maze, _config(maze, "tremaux"), world=shifted)
    assert result.solved and result.balance_events == 1 and sim.truth().contacts == 0
    assert result.performed_com_actions[:2] == [("START", None), ("BALANCE", None)]


def test_the_start_cells_back_is_taken_as_a_wall_and_never_driven_through() -> None:
    maze = generate_loop_maze(width=6, height=6, loops=3, seed=9)
    result, _, ctl, _ = run_cell(maze, _config(maze, "tremaux"))
    assert ctl.cell_map.get(maze.start, Compass.SOUTH).value == "wall"
    assert neighbour(maze.start, Compass.SOUTH) not in ctl.cell_map.visited and result.solved
