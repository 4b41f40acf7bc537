"""``Robot``: the actors of a launch started once, and run after run on them.

``with Robot(body="pybullet") as robot:`` starts the logger, body, controller and agent under the
same supervisor, hub and credentials as a launch (metalphoenix.launching), the agent serving
NewRun messages. Each ``robot.explore(maze=..., priority=...)`` checks its options as a launch
does, makes its run folder and sends NewRun: the body loads the world, the controller starts
afresh on that world's frames, the logger writes into the run's ``logs/``, and the agent writes
the results, then says RunDone. A run is the run a separate launch makes of the same options.
"""

from __future__ import annotations

import dataclasses
import tempfile
import threading
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import msgspec
import zenoh

from actors.agent.config import OVERRIDES
from actors.body.registry import bodies, get_body
from bridge import messages as m
from bridge.keys import Topics
from bridge.launches import register_launch
from bridge.publisher import Publisher
from bridge.subscriber import Subscription
from bridge.supervisor import Outcome, Supervisor, run_supervisor
from metalphoenix.launching import (ROOT, Plan, Report, check_body, check_run_folder, log, make_run_folder,
                                    make_supervisor, open_hub_for, options_of, plan, run_config, take_secrets)
from metalphoenix.result import BadInput, ExploreResult

ROBOT_OPTIONS = ("body", "gui", "hardware", "severity", "timeout", "hang_timeout", "remote_timeout", "insecure",
                 "robot", "namespace", "listen", "connect", "mode", "tls_ca", "tls_certificate",
                 "tls_private_key", "credentials", "users")
"""The options of the robot itself (its processes and its hub), given to Robot(); the others are
a run's, given to explore()."""
RUN_OPTIONS = ("config", "maze", "out", "priority", "speed", "intelligence", "seed", "strategy", "noise", "fault",
               "store")
POLL_S = 0.02
LOG_FOLDER_TIMEOUT_S = 10.0
"""How long a run waits for the logger to write into its log folder, and to have written the
run's records there."""


class RobotStopped(RuntimeError):
    """The robot's actors are no longer running (one died or hung, or the robot was closed)."""


class Robot:
    """A robot whose actors stay up across runs: a context manager (``start`` / ``close``)."""

    def __init__(self, *, body: str = "pybullet", out: str | Path | None = None, report: Report | None = None,
                 **options: Any) -> None:
        """Robot options (ROBOT_OPTIONS), by launch.py's names; out: the folder of the logs
        written before the first run (default: a folder under runs/). BadInput on a bad one."""
        unknown = sorted(set(options) - set(ROBOT_OPTIONS))
        if unknown:
            raise BadInput(f"{unknown[0]!r} is not an option of Robot() (a run's option goes to explore())")
        self.options = options_of(body=body, **options)
        check_body(self.options, None)
        if not get_body(self.options.body).simulated:
            simulated = ", ".join(name for name, kind in bodies().items() if kind.simulated)
            raise BadInput(f"body {self.options.body!r}: a Robot needs a simulated body ({simulated})")
        self.out = None if out is None else Path(out)
        self.report = report or log.warning
        self.runs = 0
        self._plan: Plan | None = None
        self._supervisor: Supervisor | None = None
        self._thread: threading.Thread | None = None
        self._outcome: Outcome | None = None
        self._session: zenoh.Session | None = None
        self._done: dict[int, m.RunDone] = {}
        self._done_changed = threading.Condition()
        self._registered: Path | None = None
        self.hub: str | None = None
        """The hub's endpoint, once started."""

    # --- the actors -----------------------------------------------------------------------

    def __enter__(self) -> Robot:
        self.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    @property
    def pids(self) -> dict[str, int]:
        """The process id of each actor."""
        supervisor = self._supervisor
        return {} if supervisor is None else {name: proc.pid for name, proc in supervisor.procs.items()}

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Start the actors and wait until every one is alive; RobotStopped if one is not."""
        if self._thread is not None:
            raise RuntimeError("this Robot was started already")
        if self.out is None:
            runs = ROOT / "runs"
            runs.mkdir(parents=True, exist_ok=True)
            self.out = Path(tempfile.mkdtemp(prefix=time.strftime("%Y%m%d-%H%M%S_robot_"), dir=runs))
        checked = self._plan = plan(dataclasses.replace(self.options, out=self.out))
        take_secrets(checked, report=self.report)
        session, hub, _ = open_hub_for(checked)
        self._session = session
        self.hub = hub
        try:
            out = make_run_folder(checked.options, checked.cfg, checked.planned)
        except BadInput:
            session.close()
            raise
        self._done_sub = Subscription(session=session, key=checked.keys.topic(Topics.DONE), kinds=Topics.DONE.carries,
                                      handler=self._on_done)
        self._runs = _publisher(session, checked.keys.topic(Topics.RUN), Topics.RUN.carries)
        self._run_logs = _publisher(session, checked.keys.topic(Topics.RUN_LOGS), Topics.RUN_LOGS.carries)
        supervisor = self._supervisor = make_supervisor(checked, session=session, hub=hub, out=out, watchers=(),
                                                        report=self.report, serve=True)
        self._registered = register_launch(prog="robot", hub=hub, robot=checked.options.robot,
                                           namespace=checked.keys.namespace, out=out,
                                           secrets=checked.secrets.folder if checked.secrets is not None else None)
        self._thread = threading.Thread(target=self._supervise, args=(supervisor,), name="robot-supervisor", daemon=True)
        self._thread.start()
        while not supervisor.started.wait(POLL_S):
            if not self._thread.is_alive():
                self.close()
                raise RobotStopped(f"the robot did not start: {self._why()}")

    def _supervise(self, supervisor: Supervisor) -> None:
        self._outcome = run_supervisor(supervisor)
        with self._done_changed:
            self._done_changed.notify_all()

    def _on_done(self, msg: m.RunDone) -> None:
        with self._done_changed:
            self._done[msg.run] = msg
            self._done_changed.notify_all()

    def _info(self, actor: str, *, timeout_s: float = 1.0) -> dict[str, Any]:
        """What an actor says of itself (its info queryable); {} if it does not answer in time."""
        assert self._session is not None and self._plan is not None
        for reply in self._session.get(self._plan.keys.info(actor), timeout=timeout_s):
            if reply.ok is not None:
                info = msgspec.json.decode(reply.ok.payload.to_bytes())
                return info if isinstance(info, dict) else {}
        return {}

    def _wait_for_log_folder(self, message: m.NewRun) -> None:
        """Until the logger says (its info) that it writes into the run's log folder;
        RobotStopped if it does not within LOG_FOLDER_TIMEOUT_S."""
        deadline = time.monotonic() + LOG_FOLDER_TIMEOUT_S
        while time.monotonic() < deadline and self.running:
            if self._info("logger").get("folder") == message.log_folder:
                return
            time.sleep(POLL_S / 10)
        raise RobotStopped(f"the logger did not take the log folder of run {message.run}: {self._why()}")

    def _wait_for_logs(self, number: int) -> None:
        """Until every record the actors had logged when run number ended is on disk in its
        log folder: the run's logs are whole when its result is handed over, and none of its
        records is written into the next run's. A warning if the logger is not there within
        LOG_FOLDER_TIMEOUT_S (the result itself is written)."""
        logged = {name: int(self._info(name, timeout_s=LOG_FOLDER_TIMEOUT_S).get("log_seq", 0))
                  for name in self.pids if name != "logger"}
        deadline = time.monotonic() + LOG_FOLDER_TIMEOUT_S
        while time.monotonic() < deadline and self.running:
            settled = self._info("logger").get("settled", {})
            if all(settled.get(name, 0) >= seq for name, seq in logged.items()):
                return
            time.sleep(POLL_S / 2)
        self.report(f"run {number}: the logger had not written every record of the run within "
                    f"{LOG_FOLDER_TIMEOUT_S:.0f} s")

    def _why(self) -> str:
        outcome = self._outcome
        return "closed" if outcome is None or outcome.message is None else outcome.message

    def close(self) -> None:
        """Stop the actors in order (the logger last) and remove the robot's credentials."""
        supervisor, thread = self._supervisor, self._thread
        if supervisor is not None and thread is not None:
            supervisor.stop()
            thread.join()
        if self._plan is not None and self._plan.secrets is not None:
            self._plan.secrets.remove()
        if self._registered is not None:
            self._registered.unlink(missing_ok=True)
            self._registered = None

    # --- runs -----------------------------------------------------------------------------

    def explore(self, *, draw: bool = True, **run: Any) -> ExploreResult:
        """One run on the robot's actors, with launch.py's run options (RUN_OPTIONS: maze,
        priority, speed, intelligence, seed, strategy, noise, fault, config, store, out); its
        result, as soon as run.json is written. draw: tree.png and trajectory.png follow while
        the next run goes on (False: none). BadInput: an option no run can use; RobotStopped:
        the actors are gone."""
        wrong = sorted(set(run) - set(RUN_OPTIONS))
        if wrong:
            raise BadInput(f"{wrong[0]!r} is not an option of a run (a robot's option goes to Robot())")
        if self._plan is None or not self.running:
            raise RobotStopped(f"the robot is not running ({self._why()})")
        robot = {name: getattr(self.options, name) for name in ROBOT_OPTIONS if name not in OVERRIDES}
        options = options_of(**robot, **{**self.options.overrides, **run})
        cfg, _ = run_config(options)  # the agent and the body build the world themselves
        check_body(options, cfg)
        out = make_run_folder(options, cfg, check_run_folder(options, cfg))
        self.runs += 1
        number = self.runs
        message = m.NewRun(
            run=number, out=str(out), config=str(cfg.source), maze_file=str(cfg.maze_file), corridor_m=cfg.corridor_m,
            wall_m=cfg.wall_m, store=str(options.store.resolve()), log_folder=str(out / cfg.log_folder),
            overrides={name: text for name, text in options.overrides.items() if name != "maze"},
            noise_sigma_m=options.noise, seed=cfg.robot.seed, faults=list(options.fault), realism=cfg.realism,
            draw=draw)
        # The logger first: every record of the run, from its first, goes to the run's logs/.
        self._run_logs.put(message)
        self._wait_for_log_folder(message)
        self._runs.put(message)
        with self._done_changed:
            while number not in self._done:
                if not self.running:
                    raise RobotStopped(f"the robot stopped during run {number}: {self._why()}")
                self._done_changed.wait(POLL_S * 10)
            done = self._done.pop(number)
        self._wait_for_logs(number)
        return ExploreResult.from_folder(Path(done.out), exit_status=0 if done.solved else 1)


def _publisher(session: zenoh.Session, key: str, carries: tuple[type[m.NewRun], ...]) -> Publisher[m.NewRun]:
    """A NewRun publisher that waits for room rather than drop a run."""
    pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
    return Publisher(pub=pub, key=key, carries=carries)
