"""Acceptance of mazes with loops, in process on the kinematic body: the 40 contest mazes with loops (16x16,
5 to 40 loops, 2x2 centre goal).

- flood fill solves all 40 without touching a wall, and its speed run is at most 5 % over the
  shortest path wherever the explored map holds a shortest path;
- Trémaux solves every one of TREMAUX_CASES the same way (all 40 are in bench/strategies.py: they
  cost 2.5 times flood fill's CPU, Trémaux not knowing where the goal is);
- the report's tree search ends cleanly with the loop message on every maze where it explores into
  a cell it had visited (checked against the body's ground truth), and solves the others;
- the cell map at the end equals the real maze on every visited cell;
- every run's tree is a valid SPEC §6 export that the results tools read and draw;
- launch.py runs floodfill end to end (the cell map in run.json, cell_map.txt, trajectory.png) and
  ends the tree strategy on a maze with loops with the loop message.
"""

from __future__ import annotations

import json
import multiprocessing
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from actors.agent.drawing import draw_tree, tree_graph
from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import DelayedWheels, frame_of
from actors.controller.cell_controller import CellController
from actors.controller.cellmap import CellMap
from actors.controller.core import Controller
from world.enums import Compass
from actors.controller.localisation import LOOP_FAILURE
from actors.controller.strategies.floodfill import shortest_known_path
from bridge.messages import ControllerConfig, Decision, RunResult
from bridge.session import free_loopback_endpoint
from world.geometry import build_world
from world.loops import contest_mazes, generate_loop_maze
from world.maze_file import Cell, Maze, format_maze

ROOT = Path(__file__).resolve().parents[2]
MAZES = contest_mazes()
StrategyName = str
"""A registered strategy's name (actors.controller.strategies.strategies())."""
TREMAUX_CASES = list(range(0, 40, 8))
"""The five mazes Trémaux runs here (0, 8, ... 32: 5 to 33 loops); all 40 in bench/strategies.py."""
PRIORITY = ["NORTH", "EAST", "WEST", "SOUTH"]
"""From the south-west start corner, toward the centre first."""
SPEED_RUN_MAX = 1.05
MAX_STEPS = 120_000


@dataclass(kw_only=True)
class Run:
    """One run and the ground truth the checks need."""

    maze: Maze
    strategy: str
    result: RunResult
    contacts: int
    mismatches: list[str] = field(default_factory=list)
    speed_run_ratio: float | None = None
    map_holds_shortest: bool = False
    truth_revisits: list[int] = field(default_factory=list)
    """Tree runs: the SENSING stops (0-based) reached EXPLORING through a cell visited before."""
    last_leg_revisit: bool = False
    """Tree runs: the way to the stop where the run ended went through a visited cell."""


def explore(maze: Maze, strategy: StrategyName) -> Run:
    world = build_world(maze)
    sim = KinematicSim(world=world)
    config = ControllerConfig(strategy=strategy, speed=10.0, rot_speed=4.0, priority_list=PRIORITY,
                              start_cell=maze.start, goal_cells=sorted(maze.goal_cells))
    ctl = Controller(config=config) if strategy == "tree" else CellController(config=config)
    visited: set[Cell | None] = {maze.start}
    cell: Cell | None = maze.start
    entered_again, stops, mode_before = False, 0, "EXPLORING"
    revisits: list[int] = []
    speed_run_from_m: float | None = None
    delayed = DelayedWheels(core=sim)
    for seq in range(MAX_STEPS):
        wheels = ctl.step(frame_of(sim, seq))
        for event in ctl.drain_events():
            if not isinstance(event, Decision):
                continue
            if event.mode == "SPEED_RUN" and speed_run_from_m is None:
                speed_run_from_m = sim.truth().distance_m
            if strategy == "tree" and event.state == "SENSING":
                if mode_before == "EXPLORING" and entered_again:
                    revisits.append(stops)
                stops, entered_again = stops + 1, False
            mode_before = event.mode
        delayed.step(wheels)
        if ctl.finished:
            break
        now = world.cell_at((pose := sim.truth()).x_m, pose.y_m)
        if now != cell:
            entered_again = entered_again or now in visited
            visited.add(now)
            cell = now
    else:
        raise AssertionError(f"{maze.name} {strategy}: not finished in {MAX_STEPS} periods")
    assert ctl.result is not None
    run = Run(maze=maze, strategy=strategy, result=ctl.result, contacts=sim.truth().contacts,
              truth_revisits=revisits, last_leg_revisit=entered_again and mode_before == "EXPLORING")
    if isinstance(ctl, CellController):
        run.mismatches = ctl.cell_map.mismatches(maze)
        if speed_run_from_m is not None:
            run.speed_run_ratio = (sim.truth().distance_m - speed_run_from_m) / world.shortest_path_m()
            known = shortest_known_path(ctl.cell_map, maze.start, Compass.NORTH, maze.goal_cells)
            run.map_holds_shortest = known is not None and len(known) == len(world.shortest_path_cells())
    return run


def _job(job: tuple[StrategyName, int]) -> tuple[tuple[str, int], Run]:
    strategy, i = job
    return job, explore(MAZES[i], strategy)


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, int], Run]:
    """Every run of the module, over two processes (about 35 s of CPU in all), Trémaux's first."""
    jobs: list[tuple[StrategyName, int]] = [("tremaux", i) for i in TREMAUX_CASES]
    jobs += [("floodfill", i) for i in range(len(MAZES))]
    jobs += [("tree", i) for i in range(len(MAZES))]
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        return dict(pool.imap_unordered(_job, jobs))


@pytest.mark.parametrize("strategy", ["floodfill", "tremaux"])
def test_cell_strategies_solve_every_maze_without_a_contact_and_map_it_right(runs: dict[tuple[str, int], Run],
                                                                            strategy: str) -> None:
    mine = {i: run for (s, i), run in runs.items() if s == strategy}
    assert len(mine) == (40 if strategy == "floodfill" else len(TREMAUX_CASES))
    for run in mine.values():
        name = f"{run.maze.name} {strategy}"
        assert (run.result.solved, run.result.failure) == (True, None), name
        assert run.contacts == 0 and run.result.balance_events == 0, name
        assert run.mismatches == [], f"{name}: {run.mismatches[:3]}"


def test_floodfill_speed_run_is_within_5_percent_of_the_shortest_path(runs: dict[tuple[str, int], Run]) -> None:
    ratios = [run.speed_run_ratio for (s, _), run in runs.items()
              if s == "floodfill" and run.map_holds_shortest and run.speed_run_ratio is not None]
    assert len(ratios) >= 30  # the explored map holds a shortest path on most mazes
    assert max(ratios) <= SPEED_RUN_MAX, max(ratios)


def test_tree_ends_cleanly_with_the_loop_message_exactly_where_it_would_revisit(
        runs: dict[tuple[str, int], Run]) -> None:
    tree_runs = [run for (s, _), run in runs.items() if s == "tree"]
    looped = [run for run in tree_runs if run.result.failure == LOOP_FAILURE]
    assert 10 <= len(looped) < 40  # both outcomes occur on this set
    for run in tree_runs:
        assert run.contacts == 0, run.maze.name
        assert run.truth_revisits == [], f"{run.maze.name}: revisited unnoticed at stops {run.truth_revisits}"
        if run.result.solved:
            assert not run.last_leg_revisit, run.maze.name
        else:  # a real loop: the true path to the last stop went through a visited cell
            assert run.result.failure == LOOP_FAILURE and run.last_leg_revisit, run.maze.name


def test_every_strategys_tree_is_a_spec_6_export(runs: dict[tuple[str, int], Run], tmp_path: Path) -> None:
    drawn: set[str] = set()
    for (strategy, i), run in runs.items():
        result = run.result
        graph = tree_graph(result.tree_dict)  # the results tools' reader: raises on a bad export
        assert graph.number_of_nodes() == result.number_of_nodes == len(result.tree_dict)
        types = [graph.nodes[n]["type"] for n in graph]
        assert types.count("D") == result.number_of_dead_end, run.maze.name
        assert ("FINAL" in graph and types.count("F") == 1) == result.solved, run.maze.name
        if strategy not in drawn:
            draw_tree(result.tree_dict, tmp_path / f"{strategy}.png", title=run.maze.name)
            drawn.add(strategy)
    assert all((tmp_path / f"{s}.png").stat().st_size > 10_000 for s in drawn) and len(drawn) == 3


def test_floodfill_on_the_pybullet_body_solves_and_maps_a_maze_with_loops() -> None:
    from actors.body.registry import get_body

    maze = generate_loop_maze(width=8, height=8, loops=8, seed=5)
    sim = get_body("pybullet").make(world=build_world(maze), noise_sigma_m=0.0, seed=0)
    ctl = CellController(config=ControllerConfig(strategy="floodfill", speed=10.0, rot_speed=4.0,
                                                 start_cell=maze.start, goal_cells=sorted(maze.goal_cells)))
    try:
        delayed = DelayedWheels(core=sim)
        for seq in range(MAX_STEPS):
            wheels = ctl.step(frame_of(sim, seq))
            delayed.step(wheels)
            if ctl.finished:
                break
        truth = sim.truth()
        assert truth is not None
        contacts = truth.contacts
    finally:
        sim.close()
    assert ctl.result is not None and (ctl.result.solved, ctl.result.failure) == (True, None)
    assert contacts == 0 and ctl.cell_map.mismatches(maze) == []


def _launch(tmp_path: Path, maze: Maze, *options: str) -> tuple[subprocess.CompletedProcess[str], Path]:
    """launch.py on the kinematic body with the maze written to a file; the run's folder."""
    maze_file, out = tmp_path / f"{maze.name}.txt", tmp_path / "out"
    maze_file.write_text(format_maze(maze), encoding="utf-8")
    done = subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(),
                           "--store", str(tmp_path / "store.jsonl"), "--body", "kinematic", "--speed", "10",
                           "--maze", str(maze_file), "--out", str(out), *options],
                          cwd=ROOT, capture_output=True, text=True, timeout=180)
    return done, out


def test_launch_floodfill_saves_the_cell_map_and_draws_it(tmp_path: Path) -> None:
    maze = generate_loop_maze(width=8, height=8, loops=6, seed=3)
    done, out = _launch(tmp_path, maze, "--strategy", "floodfill")
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "run.json").read_text())
    assert (record["solved"], record["strategy"], record["collisions"]) == (True, "floodfill", 0)
    assert CellMap.from_dict(record["cell_map"]).mismatches(maze) == []
    drawn = (out / "cell_map.txt").read_text().splitlines()
    assert len(drawn) == 2 * 8 + 1 and "S" in drawn[-2] and sum(line.count("G") for line in drawn) == 4
    tree_graph(record["tree_dict"])
    assert (out / "trajectory.png").stat().st_size > 10_000 and (out / "tree.png").exists()
    assert "floodfill" in done.stdout and "SOLVED" in done.stdout


def test_launch_micromouse_scores_search_and_speed_run_and_names_results_after_the_maze(tmp_path: Path) -> None:
    maze = generate_loop_maze(width=8, height=8, loops=6, seed=3)
    config = tmp_path / "config.conf"
    config.write_text((ROOT / "config.conf").read_text(encoding="utf-8").replace(
        "maze_number = 1", "maze_number =").replace("file = mazes/", f"file = {ROOT / 'mazes'}/"), encoding="utf-8")
    done, out = _launch(tmp_path, maze, "--strategy", "micromouse", "--config", str(config), "--priority", "NEWS")
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "run.json").read_text())
    assert (record["solved"], record["strategy"], record["collisions"]) == (True, "micromouse", 0)
    assert CellMap.from_dict(record["cell_map"]).mismatches(maze) == []
    assert record["search_time_s"] + record["speed_run_time_s"] == pytest.approx(record["sim_time_s"])
    assert record["search_distance_m"] + record["speed_run_distance_m"] == pytest.approx(record["distance_m"])
    # the speed run drives the shortest path (its length to the gate, seen with the nose, is a little less)
    assert 0.9 * record["shortest_path_m"] < record["speed_run_distance_m"] <= record["shortest_path_m"]
    sections = [line for line in (out / "data_analysis.conf").read_text().splitlines() if line.startswith("[")]
    assert sections == [f"[{maze.name}_NEWS_0]"]


def test_launch_tree_on_a_maze_with_loops_ends_with_the_loop_message(tmp_path: Path) -> None:
    maze = generate_loop_maze(width=8, height=8, loops=6, seed=2)  # the tree search comes round a loop
    done, out = _launch(tmp_path, maze)
    assert done.returncode == 1, done.stderr
    record = json.loads((out / "run.json").read_text())
    assert (record["solved"], record["failure"], record["strategy"]) == (False, LOOP_FAILURE, "tree")
    assert record["cell_map"] is None and record["collisions"] == 0 and not (out / "cell_map.txt").exists()
