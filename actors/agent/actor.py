"""The agent actor: the mission. Configure, start, watch and end a run; write its results.

It waits until the body and the controller are alive, sends Start (repeated until the
controller answers), then follows the run: the controller's RunResult ends it, and so does a
body or controller whose liveliness token goes, launch's stop request (an actor died or hung:
launch's watchdog is the one judge of that), or a stop signal. A run that ends early is aborted
and the controller's result awaited a moment, so that it holds everything the run did. Whatever
ends it, run.json and data_analysis.conf say how, with the tree, actions and poses as far as it
got (actors.agent.recorder), and both drawings.
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgspec

from bridge.actor import BATCH_PERIOD_S, Actor
from bridge.keys import Topics
from bridge.publisher import Publisher
from bridge.messages import (Abort, AgentCommand, ControllerConfig, Configure, Decision, LogSeverity, Message, NewRun,
                             RunDone, Start, TruthBatch)
from actors.agent.budget import robot_time_budget_s
from actors.agent.config import FIELDS, OVERRIDES, AppConfig, ConfigError, apply_overrides, for_maze, load_config, value_of
from actors.agent.recorder import RunRecorder
from actors.agent.results import ResultWrites, RunRecord, run_provenance
from actors.agent.store import RunStore, StoredRun, StoreError, maze_hash
from actors.body.realism import parse_realism, with_rangers
from world.geometry import World

START_REPEAT_S = 0.5
MATCH_POLL_S = 0.01
"""How often the agent looks whether the controller has subscribed to its control messages."""
PEER_TIMEOUT_S = 30.0
TRUTH_WAIT_S = 1.0
"""After the result, how long the agent waits for the body's ground truth to reach it."""
ABORT_RESULT_S = 1.0
"""After aborting a run, how long the agent waits for the controller's result of it."""
LOST_GRACE_S = 0.5
"""A peer's token went: how long launch has to say why (its process died...) before "lost" stands."""
WATCHED = ("body", "controller")


class AgentActor(Actor):
    """Runs one exploration and writes run.json, data_analysis.conf and the drawings."""

    name = "agent"
    observer = True
    stop_grace_s = 60.0
    """A stop request ends the run: the results are written however long that takes (launch waits)."""

    def __init__(self, *, config: AppConfig, world: World, out: Path, body: str,
                 analysis_file: Path | None = None, overrides: dict[str, str] | None = None,
                 hot_reload: bool = True, store: RunStore | None = None, command_line: str | None = None,
                 serve: bool = False, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.serving = serve
        """Run each NewRun of a warm robot, one after another, instead of config's maze once."""
        self.run_number = 0
        """The NewRun being explored (0: the run of the command line)."""
        self._runs: asyncio.Queue[NewRun] = asyncio.Queue()
        self.world = world
        self.provenance = run_provenance(config, command_line=command_line)
        """Where the run comes from (run.json's maze hash, configuration, version, command line), as it starts."""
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
        self.recorder = RunRecorder(world=world)
        self._result_at: float | None = None
        self._lost: dict[str, float] = {}
        """Watched actors whose token went (monotonic time), until launch says why or the grace ends."""
        self.failure: str | None = None
        self._changed = asyncio.Event()
        self.record: RunRecord | None = None
        self._drains: tuple[Callable[[], None], ...] = ()

    # --- what the agent hears ------------------------------------------------------------

    def _on_alive(self, actor: str, alive: bool) -> None:
        if alive:
            self.alive.add(actor)
            self._lost.pop(actor, None)
        else:
            if actor in self.alive and actor in WATCHED and self.recorder.result is None:
                self._lost.setdefault(actor, time.monotonic())
            self.alive.discard(actor)
        self._changed.set()

    def _on_stop_request(self, abort: Abort) -> None:
        """launch ends the run (an actor died or hung, or Ctrl-C): record why."""
        if self.recorder.result is None and self.failure is None:
            self.failure = abort.reason
            self._changed.set()

    def _on_message(self, msg: Message) -> None:
        if isinstance(msg, TruthBatch) and msg.run != self.run_number:
            return  # the poses of another world
        first_decision = isinstance(msg, Decision) and self.recorder.last_decision is None
        had_result = self.recorder.result is not None
        self.recorder.take(msg)
        self.robot_time_s = self.recorder.robot_time_s
        if self.recorder.result is not None and not had_result:
            self._result_at = time.monotonic()
            self._changed.set()
        if first_decision:  # the controller answers: Start is no longer repeated
            self._changed.set()

    async def _truth_up_to_result(self) -> None:
        """Wait (up to TRUTH_WAIT_S) for the truth of the result's frame, if the body sends truths."""
        deadline = time.monotonic() + TRUTH_WAIT_S
        result, truths = self.recorder.result, self.recorder.truths
        while result is not None and truths.newest is not None and time.monotonic() < deadline:
            for drain in self._drains:
                drain()
            if truths.newest.t_s >= result.t_s:
                return
            await asyncio.sleep(BATCH_PERIOD_S / 5)

    # --- the run -------------------------------------------------------------------------

    async def main(self) -> int:
        self.watch_alive(self._on_alive)
        self.subscribe_topic(Topics.RESULT, self._on_message)
        self.subscribe_topic(Topics.TREE, self._on_message)
        self.subscribe_topic(Topics.MAP, self._on_message)
        # A lockstep run sends truth batches 20 times a second and decisions up to hundreds of
        # times a second: both taken in batches (the pose log takes them in either order).
        self._drains = (self.batch_topic(Topics.TRUTH, self._on_message),
                        self.batch_topic(Topics.DECISION, self._on_message))
        self.subscribe_topic(Topics.STOP, self._on_stop_request)
        control = self.topic_publisher(Topics.CONTROL, block=True)
        if self.serving:
            return await self._serve(control, self.topic_publisher(Topics.DONE, block=True))
        if self.hot_reload:
            self.spawn(self._watch_config(control, self.topic_publisher(Topics.SEVERITY, block=True)))
        return await self._explore(control)

    def declare(self) -> None:
        # Before the token: a warm robot sends its first NewRun once it sees the agent alive.
        if self.serving:
            self.subscribe_topic(Topics.RUN, self._runs.put_nowait)

    async def _serve(self, control: Publisher[AgentCommand], done: Publisher[RunDone]) -> int:
        """Each NewRun in turn: explore it, write its results, say so (RunDone), then draw them
        while the next run goes on; until stopped."""
        drawings: list[asyncio.Task[Any]] = []
        while not self.stop_requested.is_set():
            waiting = asyncio.ensure_future(self._runs.get())
            stopping = asyncio.ensure_future(self.stop_requested.wait())
            await asyncio.wait((waiting, stopping), return_when=asyncio.FIRST_COMPLETED)
            stopping.cancel()
            if not waiting.done():
                waiting.cancel()
                break
            msg = waiting.result()
            try:
                self._begin(msg)
            except (ConfigError, ValueError, OSError) as exc:
                self.log.error("run %d refused: %s", msg.run, exc)
                done.put(RunDone(run=msg.run, out=msg.out, solved=False))
                continue
            await self._explore(control, draw=False)
            done.put(RunDone(run=msg.run, out=msg.out, solved=self.record is not None and self.record.solved))
            if msg.draw and self.record is not None:  # off the next run's path: it starts meanwhile
                drawings.append(self.spawn(self.at_base_priority(functools.partial(
                    self.recorder.draw, self.record, out=self.out, writes=ResultWrites(log=self.log)))))
        await asyncio.gather(*drawings, return_exceptions=True)
        return 0

    def _begin(self, msg: NewRun) -> None:
        """A fresh mission for a NewRun: its configuration, world, run folder and recorder."""
        from world.geometry import build_world
        from world.maze_file import load_maze

        cfg = apply_overrides(load_config(Path(msg.config)), **msg.overrides, maze=msg.maze_file)
        self.world = build_world(load_maze(cfg.maze_file, allow_loops=True), corridor_m=cfg.corridor_m,
                                 wall_m=cfg.wall_m)
        self.config = self._with_maze(cfg)
        self.provenance = run_provenance(cfg, command_line=None)  # a warm robot's run: no command line
        self.overrides = dict(msg.overrides)
        self.out = Path(msg.out)
        self.analysis_file = self.out / "data_analysis.conf"
        self.store = RunStore(path=Path(msg.store))
        self.maze_hash = maze_hash(cfg.maze_file)
        self.learned = {}
        self.recorder = RunRecorder(world=self.world)
        self._result_at = None
        self._lost = {}
        self.failure = None
        self.record = None
        self.run_number = msg.run

    async def _explore(self, control: Publisher[AgentCommand], *, draw: bool = True) -> int:
        """One run: wait for the peers, Start, follow it to its end, write the results (without
        the drawings unless draw)."""
        wall_start = time.monotonic()
        try:
            await self._wait_for_peers(control)
            if self.failure is None:
                self._learn()
                run_id = f"{self.out.name}-{int(time.time())}"
                self.log.info("starting run %s: maze %s, priority %s, intelligence %s", run_id,
                              self.world.maze.name, ", ".join(self.config.robot.priority_list), self.config.robot.intelligence)
                wall_start = time.monotonic()  # the run's wall time: from Start to its result
                await self._follow(control, Start(config=self._robot(self.config), run_id=run_id, run=self.run_number))
        finally:
            if self.recorder.result is None and self.failure is None:
                self.failure = "interrupted"
            if self.failure is not None and self.recorder.result is None and "controller" in self.alive:
                control.put(Abort(reason=self.failure))
                await self._result_after_abort()
            wall_end = self._result_at if self._result_at is not None else time.monotonic()
            await self._truth_up_to_result()
            for drain in self._drains:  # the poses and decisions up to the result
                drain()
            self.recorder.finish()
            # In a thread: drawing imports matplotlib, which must not stall the heartbeat; at the
            # base priority: the run is over, and at nice +10 beside other work it crawls.
            self.record = await self.at_base_priority(functools.partial(self._write_results, wall_time_s=wall_end - wall_start,
                                                                        draw=draw))
        return 0 if self.record.solved else 1

    async def _result_after_abort(self) -> None:
        """Wait (up to ABORT_RESULT_S) for the controller's result of the aborted run: it holds
        the actions, commands and counts up to the end (a lockstep body steps it once more)."""
        deadline = time.monotonic() + ABORT_RESULT_S
        while self.recorder.result is None and "controller" in self.alive and time.monotonic() < deadline:
            await self._wait_change(BATCH_PERIOD_S)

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
        """The start, goal cells and pitch of this run's maze in the controller's configuration,
        and the beam of the simulated rangers (the realism profile's)."""
        realism = parse_realism(cfg.realism)
        robot = with_rangers(for_maze(cfg.robot, self.world), realism)
        return dataclasses.replace(cfg, robot=robot)

    def _with_learned(self, cfg: AppConfig) -> AppConfig:
        if not self.learned or cfg.robot.intelligence != "high":
            return cfg
        return dataclasses.replace(cfg, robot=msgspec.structs.replace(cfg.robot, **self.learned))

    def _robot(self, cfg: AppConfig) -> ControllerConfig:
        """The controller's configuration, with the robot-time budget of this maze."""
        return msgspec.structs.replace(cfg.robot, time_budget_s=robot_time_budget_s(world=self.world, config=cfg.robot))

    async def _wait_for_peers(self, control: Publisher[AgentCommand]) -> None:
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
            if self.stop_requested.is_set() or self.failure is not None:
                return
            if time.monotonic() > deadline:
                missing = ", ".join(sorted(set(WATCHED) - self.alive))
                self.failure = f"{missing} not alive after {PEER_TIMEOUT_S:.0f} s"
                self.log.error(self.failure)
                return
            await self._wait_change(0.1)
        while not control.matching and self.failure is None and not self.stop_requested.is_set():
            if time.monotonic() > deadline:
                self.failure = f"controller takes no {self.keys.topic(Topics.CONTROL)} messages after {PEER_TIMEOUT_S:.0f} s"
                self.log.error(self.failure)
                return
            await asyncio.sleep(MATCH_POLL_S)
        frame = None
        while frame is None or frame.run != self.run_number:  # a frame of this run's world
            frame = await self.first(Topics.FRAME, timeout_s=max(0.0, deadline - time.monotonic()),
                                     until=lambda: self.failure is not None or self.stop_requested.is_set())
            if frame is None:
                break
        if frame is None and self.failure is None and not self.stop_requested.is_set():
            self.failure = f"body sends no frames after {PEER_TIMEOUT_S:.0f} s"
            self.log.error(self.failure)

    async def _follow(self, control: Publisher[AgentCommand], start: Start) -> None:
        next_start = 0.0
        while self.recorder.result is None and self.failure is None:
            now = time.monotonic()
            if self.stop_requested.is_set():
                self.failure = "interrupted"
                break
            if self.recorder.last_decision is None and now >= next_start:
                control.put(start)
                next_start = now + START_REPEAT_S
            for actor, since in self._lost.items():
                if now - since >= LOST_GRACE_S:
                    self.failure = f"{actor} lost (liveliness token gone)"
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

    async def _watch_config(self, control: Publisher[AgentCommand], severity: Publisher[LogSeverity]) -> None:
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
                severity.put(LogSeverity(severity=cfg.severity))  # type: ignore[arg-type]  # SPECS let only SEVERITIES in
                self.log.info("log severity now %s", cfg.severity)
            if (cfg.maze_file, cfg.corridor_m, cfg.wall_m) != (self.config.maze_file, self.config.corridor_m, self.config.wall_m):
                self.log.warning("[MAZE] edits apply to the next run, not this one")
            if any(value_of(cfg, "ZENOH", key) != value_of(self.config, "ZENOH", key) for s, key in FIELDS if s == "ZENOH"):
                self.log.warning("[ZENOH] edits apply to the next launch, not this one")
            self.config = cfg

    # --- results -------------------------------------------------------------------------

    def _write_results(self, *, wall_time_s: float, draw: bool = True) -> RunRecord:
        record = self.recorder.record(config=self.config, body=self.body, wall_time_s=wall_time_s, failure=self.failure,
                                      provenance=self.provenance)
        writes = ResultWrites(log=self.log)  # a failing disk: one line a file, the rest still tried
        if record.solved and self.store is not None:
            store = self.store
            try:
                writes.write(store.path, lambda: store.append(StoredRun.from_record(
                    record, maze_hash=self.maze_hash, cells=self.world.maze.width * self.world.maze.height,
                    guided=bool(self.config.robot.route))), needed=False)
            except ValueError as exc:
                self.log.warning("run not added to the store %s: %s", store.path, exc)
        section = self.recorder.write(record, out=self.out, config=self.config, analysis_file=self.analysis_file,
                                      writes=writes, draw=draw)
        writes.check()  # a needed file failed: the agent ends with that one line, exit status 1
        self.log.info("results written to %s (section %s): %s", self.out, section,
                      "solved" if record.solved else f"failed: {record.failure}")
        return record


def _same(old: AppConfig, new: AppConfig, option: str) -> bool:
    """Whether the file left the key behind a command-line option unchanged."""
    override = OVERRIDES[option]
    return value_of(old, override.section, override.key) == value_of(new, override.section, override.key)
