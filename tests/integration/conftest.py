"""The in-process harness of the integration tests: a controller driving the kinematic body.

``trace_run(maze, config)`` runs one exploration to its end (no Zenoh) and records, besides the
result, the ground truth the checks need: in which cell each tree node was sensed and the
sequence of cells the robot's centre passed through. Test modules import it by its package
path (``tests.integration.conftest``), which no other conftest shares.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import DelayedWheels, frame_of
from actors.controller.core import Controller
from bridge.messages import ControllerConfig, Decision, RunResult
from world.geometry import World, build_world
from world.maze_file import Cell, Maze


@dataclass(kw_only=True)
class Trace:
    """One run: its result, the body's truth and where each node was sensed."""

    world: World
    config: ControllerConfig
    result: RunResult
    contacts: int
    node_cells: dict[str, list[Cell | None]] = field(default_factory=dict)
    """Every cell a node was sensed in, one entry per SENSING decision taken while it was the
    current node; the node current at the goal is filed under ``FINAL`` with the finish cell."""
    walk: list[Cell] = field(default_factory=list)
    """The cells the robot's centre was in, consecutive repeats dropped."""


def trace_run(maze: Maze, config: ControllerConfig, *, max_steps: int = 200_000) -> Trace:
    """Run the controller on the kinematic body in ``maze`` until it finishes.

    A SENSING decision is made on the frame just stepped, before the tree moves on: the node
    it senses for is the one current after the previous decision (the decision's own ``node``
    is already the child chosen, or the parent after a dead end).
    """
    world = build_world(maze)
    sim = KinematicSim(world=world)
    ctl = Controller(config=config)
    node_cells: dict[str, list[Cell | None]] = {}
    walk: list[Cell] = []
    current = "root"
    delayed = DelayedWheels(core=sim)
    for seq in range(max_steps):
        frame = frame_of(sim, seq)
        pose = sim.truth()
        cell = world.cell_at(pose.x_m, pose.y_m)
        if cell is not None and (not walk or walk[-1] != cell):
            walk.append(cell)
        wheels = ctl.step(frame)
        for event in ctl.drain_events():
            if isinstance(event, Decision):
                if event.state == "SENSING":
                    node_cells.setdefault(current, []).append(cell)
                current = event.node
        delayed.step(wheels)
        if ctl.finished:
            break
    else:
        raise AssertionError(f"{maze.name}: the controller did not finish in {max_steps} steps")
    assert ctl.result is not None
    if ctl.result.solved:
        node_cells["FINAL"] = node_cells.pop(current, []) + [cell]
    return Trace(world=world, config=config, result=ctl.result, contacts=sim.truth().contacts,
                 node_cells=node_cells, walk=walk)
