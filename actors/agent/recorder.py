"""What a run produced, as heard on the wire, and the results written from it.

The agent keeps one; launch keeps another from the hub (``bridge.tap``), so that whoever is left
writes the results: the controller's RunResult when it came, else the run as far as it got (the
last tree snapshot carries the actions, commands and counts so far; the ground truth gives the
poses, the distance and the robot time).
"""

from __future__ import annotations

import gc
import logging
import math
from pathlib import Path

from actors.agent.config import AppConfig, config_text
from actors.agent.poses import PoseLog
from actors.agent.results import (Provenance, ResultWrites, RunRecord, append_data_analysis, build_run_record,
                                  data_analysis_values, write_run_json)
from bridge.messages import CellMapSnapshot, Decision, Message, RunResult, TreeSnapshot, Truth, TruthBatch
from world.enums import Mode
from world.geometry import World

log = logging.getLogger("agent")

CONFIG_HEADER = "# The effective configuration of this run (run.json's config): launch.py --config FILE runs it again.\n"


class RunRecorder:
    """The messages of one run that its results are made of."""

    def __init__(self, *, world: World) -> None:
        self.world = world
        self.result: RunResult | None = None
        self.tree: TreeSnapshot | None = None
        self.cell_map: CellMapSnapshot | None = None
        self.truths = PoseLog()
        """The body's ground truth: the run's poses and where each node was sensed."""
        self.last_decision: Decision | None = None
        self.speed_run_from: tuple[float, float] | None = None
        """(robot time s, distance m) where the speed run began (contest scoring), once heard."""
        self._speed_run_seq: int | None = None

    def take(self, msg: Message) -> None:
        """Keep one message of the run (the first result only)."""
        if isinstance(msg, TruthBatch):
            self.truths.add_truths(msg.truths)
            if self._speed_run_seq is not None and self.speed_run_from is None:
                self._mark_speed_run(self.truths.truth_at(self._speed_run_seq))
        elif isinstance(msg, Decision):
            self.last_decision = msg
            self.truths.add_decision(msg)
            if msg.mode == Mode.SPEED_RUN and self._speed_run_seq is None:
                self._speed_run_seq = msg.seq
                self._mark_speed_run(self.truths.truth_at(msg.seq))
        elif isinstance(msg, TreeSnapshot):
            self.tree = msg
        elif isinstance(msg, CellMapSnapshot):
            self.cell_map = msg
        elif isinstance(msg, RunResult) and self.result is None:
            self.result = msg

    def _mark_speed_run(self, truth: Truth | None) -> None:
        if truth is not None:
            self.speed_run_from = (truth.t_s, truth.distance_m)

    @property
    def robot_time_s(self) -> float:
        """The newest robot time heard (0.0 before any frame)."""
        times = [0.0]
        if self.truths.newest is not None:
            times.append(self.truths.newest.t_s)
        for msg in (self.tree, self.last_decision):
            if msg is not None:
                times.append(msg.t_s)
        return max(times)

    def finish(self) -> None:
        """Nothing more counts: the poses end at the result's frame (if any)."""
        self.truths.finish(until_t_s=self.result.t_s if self.result is not None else None)

    def partial_result(self, failure: str) -> RunResult:
        """The run as far as it was heard, for a run the controller did not finish."""
        tree = self.tree
        return RunResult(
            solved=False, failure=failure, t_s=self.robot_time_s,
            number_of_nodes=tree.number_of_nodes if tree else 0,
            number_of_dead_end=tree.number_of_dead_end if tree else 0,
            tree_dict=tree.tree_dict if tree else {},
            trajectory=list(tree.trajectory) if tree else [],
            performed_com_actions=list(tree.performed_com_actions) if tree else [],
            rotations=tree.rotations if tree else 0, balance_events=tree.balance_events if tree else 0,
            cycles=max(tree.cycles if tree else 0, self.last_decision.cycle if self.last_decision else 0),
            cell_map=None if self.cell_map is None else {
                "visited": [list[int | str](cell) for cell in self.cell_map.visited], "walls": self.cell_map.walls,
                "openings": self.cell_map.openings},
        )

    def record(self, *, config: AppConfig, body: str, wall_time_s: float, failure: str | None,
               provenance: Provenance | None = None) -> RunRecord:
        """run.json's content: the controller's result, or the partial run; a failure (why the run
        was ended early: the controller's result of an aborted run then says only "aborted") wins."""
        result = self.result or self.partial_result(failure or "the run ended without a result")
        truth = self.truths.newest
        return build_run_record(
            result=result, config=config, maze_name=self.world.maze.name, body=body,
            wall_time_s=wall_time_s,
            distance_m=truth.distance_m if truth else math.nan,
            shortest_path_m=self.world.shortest_path_m(),
            collisions=truth.contacts if truth else 0,
            failure_override=failure, provenance=provenance,
            speed_run_from=self.speed_run_from,
        )

    def write(self, record: RunRecord, *, out: Path, config: AppConfig, writes: ResultWrites,
              analysis_file: Path | None = None, draw: bool = True) -> str | None:
        """run.json, data_analysis.conf (returns its section), cell_map.txt and (draw) the
        drawings; a file that cannot be written is one line (``writes``) and the others are still tried."""
        analysis_file = analysis_file or out / "data_analysis.conf"
        writes.write(out, lambda: out.mkdir(parents=True, exist_ok=True))
        writes.write(out / "run.json", lambda: write_run_json(out / "run.json", record))
        cell_map = record.cell_map
        if cell_map is not None:
            writes.write(out / "cell_map.txt", lambda: self._write_cell_map(cell_map, out / "cell_map.txt"))
        section = writes.write(analysis_file, lambda: append_data_analysis(
            analysis_file, maze_number=config.maze_number, maze=record.maze,
            section_values=data_analysis_values(record=record, config=config)))
        values = record.config
        if values is not None:  # the effective configuration, to run it again with --config
            writes.write(out / "config.conf", lambda: (out / "config.conf").write_text(
                CONFIG_HEADER + config_text(values), encoding="utf-8"), needed=False)
        if draw:
            self.draw(record, out=out, writes=writes)
        return section

    def _write_cell_map(self, data: dict[str, list[list[int | str]]], path: Path) -> None:
        """The sensed map in the micromouse layout, start S, goal cells G."""
        from actors.controller.cellmap import CellMap

        maze = self.world.maze
        marks = {**{cell: "G" for cell in maze.goal_cells}, maze.start: "S"}
        text = CellMap.from_dict(data).render(marks=marks, size=(maze.width, maze.height))
        path.write_text(text, encoding="utf-8")

    def draw(self, record: RunRecord, *, out: Path, writes: ResultWrites) -> None:
        """tree.png and trajectory.png; a drawing problem never loses the results."""
        from actors.agent.drawing import draw_trajectory, draw_tree
        from actors.controller.tree import parse_edges

        title = f"{record.maze} {''.join(p[0] for p in record.priority_list)} ({record.body})"
        try:
            writes.write(out / "tree.png", lambda: draw_tree(record.tree_dict, out / "tree.png", title=title),
                         partial=True)
            truths = self.truths
            if truths.poses:
                if record.solved and truths.newest is not None:
                    truths.node_xy["FINAL"] = (truths.newest.x_m, truths.newest.y_m)
                types = {child: edge.type.value
                         for children in parse_edges(record.tree_dict).values() for child, edge in children.items()}
                nodes = [(name, types.get(name, ""), x, y) for name, (x, y) in truths.node_xy.items()
                         if name == "root" or name in types]
                writes.write(out / "trajectory.png", lambda: draw_trajectory(
                    world=self.world, poses=truths.poses, nodes=nodes, path=out / "trajectory.png", title=title,
                    cell_map=record.cell_map), partial=True)
        except Exception as exc:
            log.warning("drawing failed: %s", exc)
        finally:
            # A figure, its canvas and its renderer refer to one another: only the cyclic collector
            # frees them, and its full pass may come many drawings later, so a robot drawing run
            # after run would hold the buffers of several at once.
            gc.collect()
