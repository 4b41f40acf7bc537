"""The agent actor: the mission. Configure, start, watch and end a run; write its results.

It waits until the body and the controller are alive, sends Start (repeated until the
controller answers), then follows the run: the controller's RunResult ends it, and so does a
body or controller that dies (liveliness token gone) or hangs (no heartbeat for 1 s), or a
stop request. Whatever ends it, run.json and data_analysis.conf say how, with the tree (and the
cell map of a cell-map strategy, also drawn as cell_map.txt) as far as it got.
"""

from __future__ import annotations

import asyncio
import dataclasses
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgspec

from bridge.actor import BATCH_PERIOD_S, Actor, Publisher
from bridge.supervisor import is_hung
from bridge.messages import (
    Abort, ControllerConfig, CellMapSnapshot, Configure, Decision, Heartbeat, LogSeverity, RunResult, Start, TreeSnapshot,
    TruthBatch,
)
from actors.agent.budget import robot_time_budget_s
from actors.agent.poses import PoseLog
from actors.agent.config import AppConfig, ConfigError, apply_overrides, for_maze, load_config
from actors.agent.results import (ResultWrites, append_data_analysis, build_run_record, data_analysis_values,
                                  write_run_json)
from actors.agent.store import RunStore, StoredRun, StoreError, maze_hash
from world.geometry import World

START_REPEAT_S = 0.5
MATCH_POLL_S = 0.01
"""How often the agent looks whether the controller has subscribed to its control messages."""
PEER_TIMEOUT_S = 30.0
HEARTBEAT_TIMEOUT_S = 1.0
TRUTH_WAIT_S = 1.0
"""After the result, how long the agent waits for the body's ground truth to reach it."""
WATCHED = ("body", "controller")


class AgentActor(Actor):
    """Runs one exploration and writes run.json, data_analysis.conf and the drawings."""

    name = "agent"
    observer = True

    def __init__(self, *, config: AppConfig, world: World, out: Path, body: str,
                 analysis_file: Path | None = None, overrides: dict[str, str] | None = None,
                 hot_reload: bool = True, store: RunStore | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.world = world
        self.config = self._with_maze(config)
        self.overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
        """Command-line overrides (option -> text as typed); they win until the file's key changes."""
        self.hot_reload = hot_reload
        self.out = out
        self.body = body
        self.analysis_file = analysis_file or out / "data_analysis.conf"
        self.store = store
        """Past solved runs (intelligence high learns from them; every solved run is added)."""
        self.maze_hash = maze_hash(config.maze_file)
        self.learned: dict[str, Any] = {}
        """What intelligence high took from the store: route or priority_list (kept on reload)."""
        self.alive: set[str] = set()
        self.result: RunResult | None = None
        self.tree: TreeSnapshot | None = None
        self.cell_map: CellMapSnapshot | None = None
        """The last cell map of a cell-map strategy, for a run the controller did not finish."""
        self.truths = PoseLog()
        """The body's ground truth: the run's poses and where each node was sensed."""
        self.last_decision: Decision | None = None
        self._result_at: float | None = None
        self.last_beat: dict[str, float] = {}
        self.failure: str | None = None
        self._changed = asyncio.Event()
        self.record: dict[str, Any] | None = None
        self._drains: tuple[Callable[[], None], ...] = ()

    # --- what the agent hears ------------------------------------------------------------

    def _on_alive(self, actor: str, alive: bool) -> None:
        if alive:
            self.alive.add(actor)
            self.last_beat[actor] = time.monotonic()
        else:
            if actor in self.alive and actor in WATCHED and self.result is None and self.failure is None:
                self.failure = f"{actor} died (liveliness token lost)"
            self.alive.discard(actor)
        self._changed.set()

    def _on_beat(self, beat: Heartbeat) -> None:
        self.last_beat[beat.actor] = time.monotonic()

    def _on_stop_request(self, abort: Abort) -> None:
        """launch ends the run (an actor died or hung): record why."""
        if self.result is None and self.failure is None:
            self.failure = abort.reason
            self._changed.set()

    def _on_result(self, result: RunResult) -> None:
        if self.result is None:
            self.result = result
            self._result_at = time.monotonic()
            self._changed.set()

    def _on_tree(self, tree: TreeSnapshot) -> None:
        self.tree = tree

    def _on_map(self, snapshot: CellMapSnapshot) -> None:
        self.cell_map = snapshot

    def _on_truth(self, batch: TruthBatch) -> None:
        self.truths.add_truths(batch.truths)

    def _on_decision(self, decision: Decision) -> None:
        if self.last_decision is None:  # the controller answers: Start is no longer repeated
            self._changed.set()
        self.last_decision = decision
        self.truths.add_decision(decision)

    async def _truth_up_to_result(self) -> None:
        """Wait (up to TRUTH_WAIT_S) for the truth of the result's frame, if the body sends truths."""
        deadline = time.monotonic() + TRUTH_WAIT_S
        while self.result is not None and self.truths.newest is not None and time.monotonic() < deadline:
            for drain in self._drains:
                drain()
            if self.truths.newest.t_s >= self.result.t_s:
                return
            await asyncio.sleep(BATCH_PERIOD_S / 5)

    # --- the run -------------------------------------------------------------------------

    async def main(self) -> int:
        self.watch_alive(self._on_alive)
        self.subscribe(self.keys.heartbeats, Heartbeat, self._on_beat)
        self.subscribe_topic("result", self._on_result)
        self.subscribe_topic("tree", self._on_tree)
        self.subscribe_topic("map", self._on_map)
        # A lockstep run sends truth batches 20 times a second and decisions up to hundreds of
        # times a second: both taken in batches (the pose log takes them in either order).
        self._drains = (self.batch_topic("truth", self._on_truth), self.batch_topic("decision", self._on_decision))
        self.subscribe_topic("stop", self._on_stop_request)
        control = self.topic_publisher("control", block=True)
        if self.hot_reload:
            self.spawn(self._watch_config(control, self.topic_publisher("severity", block=True)))
        wall_start = time.monotonic()
        try:
            await self._wait_for_peers(control)
            if self.failure is None:
                self._learn()
                run_id = f"{self.out.name}-{int(time.time())}"
                self.log.info("starting run %s: maze %s, priority %s, intelligence %s", run_id,
                              self.world.maze.name, ", ".join(self.config.robot.priority_list), self.config.robot.intelligence)
                wall_start = time.monotonic()  # the run's wall time: from Start to its result
                await self._follow(control, Start(config=self._robot(self.config), run_id=run_id))
        finally:
            if self.result is None and self.failure is None:
                self.failure = "interrupted"
            if self.failure is not None and "controller" in self.alive:
                control.put(Abort(reason=self.failure))
            wall_end = self._result_at if self._result_at is not None else time.monotonic()
            await self._truth_up_to_result()
            for drain in self._drains:  # the poses and decisions up to the result
                drain()
            self.truths.finish(until_t_s=self.result.t_s if self.result is not None else None)
            # In a thread: drawing imports matplotlib, which must not stall the heartbeat.
            self.record = await asyncio.to_thread(self._write_results, wall_time_s=wall_end - wall_start)
        return 0 if self.record["solved"] else 1

    def _learn(self) -> None:
        """Intelligence high: this maze's best route if it was solved before, else the priority
        list the fastest past runs used (docs/intelligence.md); the store is never fatal."""
        if self.config.robot.intelligence != "high" or self.store is None:
            return
        try:
            route = self.store.best_route(self.maze_hash)
            priority = None if route else self.store.best_priority()
        except (StoreError, OSError) as exc:
            self.log.warning("store not usable, exploring as low: %s", exc)
            return
        if route:
            self.learned = {"route": route}
            self.log.info("maze solved before: following its best route (%d actions)", len(route))
        elif priority:
            self.learned = {"priority_list": priority}
            self.log.info("new maze: exploring with the best past priority %s", ", ".join(priority))
        else:
            self.log.info("no past runs: exploring as low with the configured priority")
        self.config = self._with_learned(self.config)

    def _with_maze(self, cfg: AppConfig) -> AppConfig:
        """The start, goal cells and pitch of this run's maze in the controller's configuration."""
        return dataclasses.replace(cfg, robot=for_maze(cfg.robot, self.world))

    def _with_learned(self, cfg: AppConfig) -> AppConfig:
        if not self.learned or cfg.robot.intelligence != "high":
            return cfg
        return dataclasses.replace(cfg, robot=msgspec.structs.replace(cfg.robot, **self.learned))

    def _robot(self, cfg: AppConfig) -> ControllerConfig:
        """The controller's configuration, with the robot-time budget of this maze."""
        return msgspec.structs.replace(cfg.robot, time_budget_s=robot_time_budget_s(world=self.world, config=cfg.robot))

    async def _wait_for_peers(self, control: Publisher) -> None:
        """Until the body and the controller are alive, the controller takes control messages,
        and the body senses (a body builds its world, or sets up its hardware, after it comes
        alive: the run starts with its first frame).

        An actor is alive before it subscribes (it waits for the logger first): a Start sent
        before the controller's subscription reached us would be lost, and the run would wait
        START_REPEAT_S for the next one. The controller subscribes to frames before control, so
        the frame awaited here has most likely reached it too, and Start is answered at once
        (else at the body's next re-publication). Any subscriber of the control key counts
        (``mp-record`` on ``mp/**``...): with one, a lost Start falls back to the repeat.
        """
        deadline = time.monotonic() + PEER_TIMEOUT_S
        while not set(WATCHED) <= self.alive:
            if time.monotonic() > deadline:
                missing = ", ".join(sorted(set(WATCHED) - self.alive))
                self.failure = f"{missing} not alive after {PEER_TIMEOUT_S:.0f} s"
                self.log.error(self.failure)
                return
            await self._wait_change(0.1)
        while not control.matching and self.failure is None and not self.stop_requested.is_set():
            if time.monotonic() > deadline:
                self.failure = f"controller takes no {self.keys.topic('control')} messages after {PEER_TIMEOUT_S:.0f} s"
                self.log.error(self.failure)
                return
            await asyncio.sleep(MATCH_POLL_S)
        frame = await self.first("frame", timeout_s=max(0.0, deadline - time.monotonic()),
                                 until=lambda: self.failure is not None or self.stop_requested.is_set())
        if frame is None and self.failure is None and not self.stop_requested.is_set():
            self.failure = f"body sends no frames after {PEER_TIMEOUT_S:.0f} s"
            self.log.error(self.failure)

    async def _follow(self, control: Publisher, start: Start) -> None:
        next_start = 0.0
        while self.result is None and self.failure is None:
            now = time.monotonic()
            if self.last_decision is None and now >= next_start:
                control.put(start)
                next_start = now + START_REPEAT_S
            for actor in WATCHED:
                if is_hung(self.last_beat, actor, now, HEARTBEAT_TIMEOUT_S):
                    self.failure = f"{actor} hung (no heartbeat for {HEARTBEAT_TIMEOUT_S:.0f} s)"
            await self._wait_change(0.1)
        if self.failure is not None:
            self.log.error("run failed: %s", self.failure)

    async def _wait_change(self, timeout_s: float) -> None:
        self._changed.clear()
        try:
            await asyncio.wait_for(self._changed.wait(), timeout_s)
        except asyncio.TimeoutError:
            pass

    # --- hot reload (SPEC §8) -------------------------------------------------------------

    async def _watch_config(self, control: Any, severity: Any) -> None:
        """Apply each edit of the config file from the controller's next cycle on.

        A key edited in the file wins over its command-line override; a bad edit is refused
        with one line and the run goes on with the values it had.
        """
        from watchfiles import awatch

        path = self.config.source
        file_cfg = load_config(path)
        async for _ in awatch(path.parent, watch_filter=lambda _c, p: Path(p) == path, debounce=50, step=50,
                              stop_event=self.stop_requested, recursive=False):
            try:
                new_file = load_config(path)
                kept = {opt: text for opt, text in self.overrides.items() if _same(file_cfg, new_file, opt)}
                cfg = self._with_maze(self._with_learned(apply_overrides(new_file, **kept)))
            except ConfigError as exc:
                self.log.warning("config edit refused, the run goes on with the old values: %s", exc)
                continue
            file_cfg = new_file
            if cfg.robot != self.config.robot:
                control.put(Configure(config=self._robot(cfg)))
                self.log.info("config reloaded: speed %g, rot_speed %g, priority %s, intelligence %s",
                              cfg.robot.speed, cfg.robot.rot_speed, ", ".join(cfg.robot.priority_list),
                              cfg.robot.intelligence)
            if cfg.severity != self.config.severity:
                severity.put(LogSeverity(severity=cfg.severity))  # type: ignore[arg-type]
                self.log.info("log severity now %s", cfg.severity)
            if (cfg.maze_file, cfg.corridor_m, cfg.wall_m) != (self.config.maze_file, self.config.corridor_m, self.config.wall_m):
                self.log.warning("[MAZE] edits apply to the next run, not this one")
            self.config = cfg

    # --- results -------------------------------------------------------------------------

    def _write_results(self, *, wall_time_s: float) -> dict[str, Any]:
        result = self.result or self._partial_result()
        truth = self.truths.newest
        record = build_run_record(
            result=result, config=self.config, maze_name=self.world.maze.name, body=self.body,
            wall_time_s=wall_time_s,
            distance_m=truth.distance_m if truth else float("nan"),
            shortest_path_m=self.world.shortest_path_m(),
            collisions=truth.contacts if truth else 0,
            failure_override=self.failure if self.result is None else None,
        )
        writes = ResultWrites(log=self.log)  # a failing disk: one line a file, the rest still tried
        writes.write(self.out, lambda: self.out.mkdir(parents=True, exist_ok=True))
        writes.write(self.out / "run.json", lambda: write_run_json(self.out / "run.json", record))
        if record["cell_map"] is not None:
            writes.write(self.out / "cell_map.txt", lambda: self._write_cell_map(record["cell_map"]))
        if record["solved"] and self.store is not None:
            try:
                writes.write(self.store.path, lambda: self.store.append(StoredRun.from_record(  # type: ignore[union-attr]
                    record, maze_hash=self.maze_hash, cells=self.world.maze.width * self.world.maze.height,
                    guided=bool(self.config.robot.route))), needed=False)
            except ValueError as exc:
                self.log.warning("run not added to the store %s: %s", self.store.path, exc)
        section = writes.write(self.analysis_file, lambda: append_data_analysis(
            self.analysis_file, maze_number=self.config.maze_number,
            section_values=data_analysis_values(record=record, config=self.config),
        ))
        self._draw(record, writes)
        writes.check()  # a needed file failed: the agent ends with that one line, exit status 1
        self.log.info("results written to %s (section %s): %s", self.out, section,
                      "solved" if record["solved"] else f"failed: {record['failure']}")
        return record

    def _partial_result(self) -> RunResult:
        """The run as far as the agent saw it, for a run the controller did not finish."""
        tree = self.tree
        return RunResult(
            solved=False, failure=self.failure, t_s=tree.t_s if tree else 0.0,
            number_of_nodes=tree.number_of_nodes if tree else 0,
            number_of_dead_end=tree.number_of_dead_end if tree else 0,
            tree_dict=tree.tree_dict if tree else {}, trajectory=[], performed_com_actions=[],
            rotations=0, balance_events=0,
            cycles=0 if self.last_decision is None else self.last_decision.cycle,
            cell_map=None if self.cell_map is None else {
                "visited": self.cell_map.visited, "walls": self.cell_map.walls, "openings": self.cell_map.openings},
        )

    def _write_cell_map(self, data: dict[str, Any]) -> None:
        """cell_map.txt: the sensed map in the micromouse layout, start S, goal cells G."""
        from actors.controller.cellmap import CellMap

        maze = self.world.maze
        marks = {**{cell: "G" for cell in maze.goal_cells}, maze.start: "S"}
        text = CellMap.from_dict(data).render(marks=marks, size=(maze.width, maze.height))
        (self.out / "cell_map.txt").write_text(text, encoding="utf-8")

    def _draw(self, record: dict[str, Any], writes: ResultWrites) -> None:
        from actors.agent.drawing import draw_trajectory, draw_tree

        title = f"{record['maze']} {''.join(p[0] for p in record['priority_list'])} ({record['body']})"
        try:
            writes.write(self.out / "tree.png", lambda: draw_tree(record["tree_dict"], self.out / "tree.png", title=title),
                         partial=True)
            truths = self.truths
            if truths.poses:
                if record["solved"] and truths.newest is not None:
                    truths.node_xy["FINAL"] = (truths.newest.x_m, truths.newest.y_m)
                types = {child: label.strip("()").split(",")[2].strip()
                         for children in record["tree_dict"].values() for child, label in children.items()}
                nodes = [(name, types.get(name, ""), x, y) for name, (x, y) in truths.node_xy.items()
                         if name == "root" or name in types]
                writes.write(self.out / "trajectory.png", lambda: draw_trajectory(
                    world=self.world, poses=truths.poses, nodes=nodes, path=self.out / "trajectory.png", title=title,
                    cell_map=record["cell_map"]), partial=True)
        except Exception as exc:  # a drawing problem must never lose the results
            self.log.warning("drawing failed: %s", exc)


_OVERRIDE_FIELD = {"priority": "priority_list", "speed": "speed", "intelligence": "intelligence", "seed": "seed",
                   "strategy": "strategy"}


def _same(old: AppConfig, new: AppConfig, option: str) -> bool:
    """Whether the file left the key behind a command-line option unchanged."""
    if option == "maze":
        return old.maze_file == new.maze_file
    field = _OVERRIDE_FIELD[option]
    return getattr(old.robot, field) == getattr(new.robot, field)
