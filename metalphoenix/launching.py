"""A launch: check the options, open the hub, start and supervise the actors, keep the results.

``launch.py`` and ``metalphoenix.explore`` are this module: ``plan`` refuses bad input before
anything is made (``BadInput``, one line), ``run`` opens the hub (without ``listen``, nor a
[ZENOH] listen key, the first free loopback port from 7447), starts the logger, body, controller
and agent under bridge.supervisor, registers the launch for the tools, and writes the results
from what the hub heard when the agent could not. ``open_hub_for``, ``actor_specs`` and
``make_supervisor`` are the pieces a ``metalphoenix.Robot`` reuses to keep the same actors for
many runs.
"""

from __future__ import annotations

import argparse
import atexit
import dataclasses
import logging
import math
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from actors.agent.config import OVERRIDES, AppConfig, ConfigError, apply_overrides, load_config, override_argv
from actors.agent.store import DEFAULT_STORE
from actors.body.registry import DEFAULT_BODY, bodies, get_body
from bridge.access import LaunchSecrets, make_secrets
from bridge.cli import security_argv, security_from_args
from bridge.keys import DEFAULT_ROBOT, Keys, Topics
from bridge.launches import RegistryError, register_launch, registry_dir
from bridge.prologue import one_line
from bridge.security import Security
from bridge.session import DEFAULT_HUB, Endpoints, hub_line, open_hub
from bridge.supervisor import ActorSpec, Outcome, Supervisor, release_stop_signals, run_supervisor
from bridge.tap import Tap
from bridge.watchdog import HANG_TIMEOUT_S, REMOTE_TIMEOUT_S
from metalphoenix.result import BadInput, ExploreResult, NoResults
from world.geometry import World

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CONFIG = ROOT / "config.conf"
MAX_TIMEOUT_S = 3600.0
"""The longest start-up timeout: an actor that is not alive after an hour will not come."""
MAX_NOISE_M = 1.0
"""The largest noise sigma: beyond a metre the readings say nothing about the walls."""
RECORDED_TOPICS = (Topics.TRUTH, Topics.DECISION, Topics.TREE, Topics.MAP, Topics.RESULT)
"""What a launch keeps of a run on the hub, to write its results if the agent cannot."""
INSECURE_WARNING = ("--insecure: no authentication, no access control: any process on this machine can "
                    "read this run, steer the robot and forge its results")
Report = Callable[[str], None]

log = logging.getLogger("metalphoenix")


@dataclass(frozen=True, kw_only=True)
class Options:
    """launch.py's options, by the same names (``launch.py --help`` documents each); those of
    actors.agent.config.OVERRIDES (maze, priority, speed, ...) in ``overrides``."""

    config: Path = DEFAULT_CONFIG
    body: str = DEFAULT_BODY
    out: Path | None = None
    overrides: Mapping[str, str] = field(default_factory=dict)
    """OVERRIDES option -> its text, as typed: what launch's command line gave."""
    noise: float = 0.0
    fault: tuple[str, ...] = ()
    gui: bool = False
    realtime: bool = False
    hardware: str = "real"
    foxglove: bool = False
    store: Path = DEFAULT_STORE
    timeout: float = 30.0
    hang_timeout: float = HANG_TIMEOUT_S
    remote_timeout: float = REMOTE_TIMEOUT_S
    insecure: bool = False
    robot: str = DEFAULT_ROBOT
    namespace: str | None = None
    """None: [ZENOH] namespace of the config file (as mode, connect and listen)."""
    listen: tuple[str, ...] | None = None
    connect: tuple[str, ...] | None = None
    mode: str | None = None
    tls_ca: Path | None = None
    tls_certificate: Path | None = None
    tls_private_key: Path | None = None
    credentials: Path | None = None
    users: Path | None = None
    command_line: str | None = None
    """The command line that started the run, for run.json (None: the Python API)."""


OPTION_NAMES: tuple[str, ...] = (*(f.name for f in dataclasses.fields(Options) if f.name not in ("overrides", "command_line")),
                                 *OVERRIDES)
"""Every option of a launch, by launch.py's names."""


@dataclass(kw_only=True)
class Plan:
    """A launch whose input passed every check: nothing is made yet but its credentials."""

    options: Options
    """With the Zenoh options the config file gave (``with_config_network``)."""
    cfg: AppConfig
    world: World
    keys: Keys
    planned: Path
    """The run folder it will make."""
    explicit: Security | None
    """Security the options gave (None: the launch's own credentials, or --insecure)."""
    secrets: LaunchSecrets | None = None

    @property
    def security(self) -> Security | None:
        """What the hub session authenticates with."""
        secrets = self.secrets
        if secrets is None:
            return self.explicit
        return Security(credentials=secrets.credentials("launch"), users=secrets.users, access=secrets.access,
                        zid=secrets.zid("launch"))


def options_of(**kwargs: Any) -> Options:
    """Options from keyword arguments by launch.py's names (None: not given); BadInput naming an
    unknown one."""
    unknown = sorted(set(kwargs) - set(OPTION_NAMES))
    if unknown:
        raise BadInput(f"unknown option {unknown[0]!r} (known: {', '.join(sorted(OPTION_NAMES))})")
    overrides = {name: str(value) for name, value in kwargs.items() if name in OVERRIDES and value is not None}
    given = {name: value for name, value in kwargs.items() if name not in OVERRIDES and value is not None}
    paths = {name: Path(value) for name, value in given.items() if name in ("config", "out", "store")}
    lists = {name: (value,) if isinstance(value, str) else tuple(value)
             for name, value in given.items() if name in ("fault", "listen", "connect")}
    return Options(**{**given, **paths, **lists}, overrides=overrides)


def options_from_args(args: argparse.Namespace) -> Options:
    """The Options of launch.py's parsed command line."""
    return options_of(**{name: getattr(args, name) for name in OPTION_NAMES})


def with_config_network(options: Options, cfg: AppConfig) -> Options:
    """The Zenoh options that were not given set to the config's [ZENOH] keys: an option
    overrides its key. listen stays None when neither names one (the hub then searches a free
    port from DEFAULT_HUB)."""
    return dataclasses.replace(
        options, namespace=options.namespace or cfg.namespace, mode=options.mode or cfg.zenoh_mode,
        connect=options.connect or tuple(cfg.zenoh_connect) or None,
        listen=options.listen or tuple(cfg.zenoh_listen) or None)


def run_config(options: Options) -> tuple[AppConfig, World]:
    """The configuration and the world of a run (the config file, the overrides, the maze);
    BadInput in one line."""
    from world.geometry import build_world
    from world.maze_file import MazeError, load_maze

    try:
        cfg = apply_overrides(load_config(options.config), **options.overrides)
        world = build_world(load_maze(cfg.maze_file, allow_loops=True), corridor_m=cfg.corridor_m, wall_m=cfg.wall_m)
    except (ConfigError, MazeError, ValueError, OSError) as exc:
        raise BadInput(str(exc)) from None
    return cfg, world


def check_body(options: Options, cfg: AppConfig | None) -> None:
    """Refuse the body options no actor could use (with cfg: its realism too); BadInput naming the
    option and what is allowed."""
    from actors.body.faults import parse_fault

    kinds = bodies()
    if options.body not in kinds:
        raise BadInput(f"--body {options.body}: choose from {', '.join(kinds)}")
    if options.fault and not get_body(options.body).simulated:
        simulated = ", ".join(name for name, kind in kinds.items() if kind.simulated)
        raise BadInput(f"--fault needs a simulated body ({simulated}), not --body {options.body}")
    try:
        for fault in options.fault:
            parse_fault(fault)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    if cfg is not None and cfg.realism != "ideal" and not get_body(options.body).simulated:
        raise BadInput(f"--realism {cfg.realism} needs a simulated body, not --body {options.body}")


def check_numbers(options: Options) -> None:
    """Refuse the numeric options no actor could use; BadInput naming the option and what is allowed."""
    if not (math.isfinite(options.timeout) and 0.0 < options.timeout <= MAX_TIMEOUT_S):
        raise BadInput(f"--timeout {options.timeout:g}: allowed seconds > 0 and <= {MAX_TIMEOUT_S:g}")
    if not (math.isfinite(options.noise) and 0.0 <= options.noise <= MAX_NOISE_M):
        raise BadInput(f"--noise {options.noise:g}: allowed a sigma of 0-{MAX_NOISE_M:g} m")


def check_run_folder(options: Options, cfg: AppConfig) -> Path:
    """The run folder a run will make (absolute), refused now if it could not be made."""
    planned = (options.out or default_out(cfg.maze_file, cfg.robot.priority_list, claim=False)).absolute()
    if (fault := folder_fault(planned)) is not None:
        raise BadInput(f"--out {planned}: {fault}" if options.out else
                       f"run folder {planned}: {fault} (choose one with --out)")
    if (fault := folder_fault(planned / cfg.log_folder)) is not None:
        raise BadInput(f"{cfg.source}: [UTILITY] log_folder = {cfg.log_folder}: {fault}")
    return planned


def plan(options: Options) -> Plan:
    """Every check a launch makes before it makes anything, in launch.py's order; BadInput in one line."""
    cfg, world = run_config(options)
    listen_where = "--listen" if options.listen else f"{cfg.source}: [ZENOH] listen ="
    options = with_config_network(options, cfg)
    check_body(options, cfg)
    try:
        assert options.namespace is not None
        keys = Keys(robot=options.robot, namespace=options.namespace)
        hub = (options.listen or (DEFAULT_HUB,))[0]
        if hub.endswith(":0"):
            raise ValueError(f"{listen_where} {hub}: the hub needs a fixed port for the actors to connect to")
        explicit = security_of(options)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    check_numbers(options)
    return Plan(options=options, cfg=cfg, world=world, keys=keys, planned=check_run_folder(options, cfg),
                explicit=explicit)


def security_of(options: Options) -> Security | None:
    """The Security the options give (bridge.cli.security_from_args); ValueError: a bad file."""
    return security_from_args(argparse.Namespace(**dataclasses.asdict(options)), environ={})


def take_secrets(plan: Plan, *, report: Report) -> None:
    """The launch's own credentials (unless --insecure or security options were given)."""
    if plan.options.insecure:
        report(INSECURE_WARNING)
    elif plan.explicit is None:
        try:
            plan.secrets = launch_secrets(plan.keys)
        except OSError as exc:
            raise BadInput(f"cannot make this launch's credentials folder: {exc.strerror or exc}") from None


def launch_secrets(keys: Keys) -> LaunchSecrets:
    """This launch's credentials folder, in the launch registry (else the system's temporary
    folder, if the registry is refused); removed when the process exits. OSError: it cannot be made."""
    try:
        parent = registry_dir(create=True)
    except RegistryError:
        parent = None
    secrets = make_secrets(parent=parent, keys=keys)
    atexit.register(secrets.remove)
    return secrets


def default_out(maze: Path, priority: list[str], *, claim: bool = True) -> Path:
    """A new folder under runs/, made here (claim): two launches started in the same second get
    two; claim=False: only its name, to check before anything is made."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    initials = "".join(p[0] for p in priority)
    base = ROOT / "runs" / f"{stamp}_{maze.stem}_{initials}"
    if not claim:
        return base
    base.parent.mkdir(parents=True, exist_ok=True)
    out, k = base, 1
    while True:
        try:
            out.mkdir()
            return out
        except FileExistsError:
            k += 1
            out = base.with_name(f"{base.name}_{k}")


def folder_fault(path: Path) -> str | None:
    """Why a folder cannot be made or written into (None: it can), found without making it: the
    nearest part of the path that exists must be a folder this process can create a file in."""
    try:
        existing = path.absolute()
        while not existing.exists():
            if existing.is_symlink():
                return f"{existing} is a broken symbolic link"
            existing = existing.parent
    except OSError as exc:
        return exc.strerror or str(exc)
    if not existing.is_dir():
        return "exists and is not a folder" if existing == path.absolute() else f"{existing} is not a folder"
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        return f"cannot write in {existing} ({exc.strerror})"
    return None


def make_run_folder(options: Options, cfg: AppConfig, planned: Path) -> Path:
    """Make the run folder (resolved); BadInput if it cannot be made."""
    try:
        out = options.out.absolute() if options.out else default_out(cfg.maze_file, cfg.robot.priority_list)
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"--out {planned}: cannot be created ({exc.strerror})") from None
    return out.resolve()


def actor_specs(options: Options, *, cfg: AppConfig, out: Path, hub: str, secrets: LaunchSecrets | None = None,
                serve: bool = False) -> list[ActorSpec]:
    """The command lines of the actors, all connected to the hub (options: after
    ``with_config_network``); with secrets, each gets its role's files through its environment.
    serve: the agent waits for NewRun messages and runs each (a metalphoenix.Robot) instead of
    running cfg's maze once."""
    py = sys.executable
    network = ["--robot", options.robot, "--namespace", str(options.namespace), "--mode", str(options.mode),
               "--connect", hub, *security_argv(security_of(options))]
    for endpoint in options.connect or ():
        network += ["--connect", endpoint]
    common = [*network, "--severity", cfg.severity]
    kind = get_body(options.body)
    specs = [
        ActorSpec(
            name="logger",
            argv=[py, "-m", "actors.logger", "--log-folder", str(out / cfg.log_folder), "--ext", cfg.log_ext,
                  "--no-echo", *common],  # launch's live status prints the key events
        ),
        ActorSpec(name="controller", argv=[py, "-m", "actors.controller", *common]),
    ]
    if kind.local:
        body = [py, "-m", "actors.body", "--kind", options.body, "--maze", str(cfg.maze_file),
                "--corridor-m", str(cfg.corridor_m), "--wall-m", str(cfg.wall_m),
                "--noise", str(options.noise), "--seed", str(cfg.robot.seed), *common]
        if options.gui:
            body.append("--gui")
        if options.realtime:
            body.append("--realtime")
        for fault in options.fault:
            body += ["--fault", fault]
        if cfg.realism != "ideal":
            body += ["--realism", cfg.realism]
        if kind.hardware:
            body += ["--hardware", options.hardware]
        specs.append(ActorSpec(name="body", argv=body))
    if options.foxglove:
        specs.append(ActorSpec(name="foxglove", argv=[
            py, "-m", "actors.foxglove", "--maze", str(cfg.maze_file), "--corridor-m", str(cfg.corridor_m),
            "--wall-m", str(cfg.wall_m), *common]))
    # The agent loads the same file with every override at launch's value (--maze, --severity...):
    # its configuration is launch's, whatever the file says by the time it reads it.
    agent = [py, "-m", "actors.agent", "--config", str(cfg.source), "--out", str(out), "--body", options.body,
             "--store", str(options.store.resolve()), *override_argv(cfg), *network]
    if serve:
        agent.append("--serve")
    if options.command_line is not None:
        agent += ["--command-line", options.command_line]
    specs.append(ActorSpec(name="agent", argv=agent))
    if secrets is None:
        return specs
    return [ActorSpec(name=spec.name, argv=spec.argv, env=secrets.environ(spec.name)) for spec in specs]


def open_hub_for(plan: Plan) -> tuple[zenoh.Session, str, bool]:
    """The hub session, its endpoint and whether it was searched for; BadInput if it cannot open."""
    options = plan.options
    try:
        endpoints = Endpoints(mode="router", listen=tuple(options.listen or (DEFAULT_HUB,)),
                              connect=tuple(options.connect or ()), security=plan.security)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    try:  # without listen, the first free port from 7447: a second launch just works
        session, hub = open_hub(endpoints, search=options.listen is None)
    except ConnectionError as exc:
        raise BadInput(one_line(exc)) from None
    return session, hub, options.listen is None


def make_supervisor(plan: Plan, *, session: zenoh.Session, hub: str, out: Path, watchers: tuple[Any, ...],
                    report: Report, serve: bool = False) -> Supervisor:
    """The supervisor of a launch's actors around its hub session."""
    options = plan.options
    return Supervisor(
        specs=actor_specs(options, cfg=plan.cfg, out=out, hub=hub, secrets=plan.secrets, serve=serve),
        keys=plan.keys, hub=session, final="agent", startup_timeout_s=options.timeout,
        hang_timeout_s=options.hang_timeout, remote_timeout_s=options.remote_timeout,
        remote=() if get_body(options.body).local else ("body",), watchers=watchers, report=report,
        handle_signals=not serve,
    )


def write_backup(out: Path, *, tap: Tap, cfg: AppConfig, world: World, body: str, reason: str,
                 wall_time_s: float, command: str | None = None) -> str | None:
    """The results of a run whose agent wrote none (it died): the run as far as the hub heard it.
    None, or why run.json could not be written (a full disk: the reason, in one line)."""
    from actors.agent.config import for_maze
    from actors.agent.recorder import RunRecorder
    from actors.agent.results import ResultWrites, run_provenance

    recorder = RunRecorder(world=world)
    for msg in tap.messages():
        recorder.take(msg)
    recorder.finish()
    config = dataclasses.replace(cfg, robot=for_maze(cfg.robot, world))
    record = recorder.record(config=config, body=body, wall_time_s=wall_time_s, failure=reason,
                             provenance=run_provenance(cfg, command_line=command))
    writes = ResultWrites(log=logging.getLogger("launch"))
    recorder.write(record, out=out, config=config, writes=writes)
    failed = writes.failed.get(out / "run.json")
    return None if failed is None else f"cannot write {out / 'run.json'}: {failed} (the run failed: {reason})"


def run(plan: Plan, *, report: Report, live: bool = False, report_hub: Report | None = None) -> ExploreResult:
    """Open the hub, run the actors, write what the agent could not: the run's result. report
    is told the supervisor's verdicts, report_hub (else report) the hub's line.
    BadInput: the hub or the run folder cannot be made; NoResults: run.json cannot be written
    or read."""
    from actors.agent.console import LiveStatus

    options, cfg = plan.options, plan.cfg
    session, hub, searched = open_hub_for(plan)
    try:  # only now: every check passed and the hub is ours
        out = make_run_folder(options, cfg, plan.planned)
    except BadInput:
        session.close()
        raise
    (report_hub or report)(hub_line(hub, searched=searched))
    tap = Tap(keys=plan.keys, topics=RECORDED_TOPICS)
    watchers: tuple[Any, ...] = (LiveStatus(keys=plan.keys), tap) if live else (tap,)
    supervisor = make_supervisor(plan, session=session, hub=hub, out=out, watchers=watchers, report=report)
    register_launch(prog="launch", hub=hub, robot=options.robot, namespace=plan.keys.namespace, out=out,
                    secrets=plan.secrets.folder if plan.secrets is not None else None,
                    maze=cfg.maze_file, corridor_m=cfg.corridor_m, wall_m=cfg.wall_m)
    started = time.time()
    try:
        return _after(plan, outcome=run_supervisor(supervisor), out=out, tap=tap, started=started)
    except ConnectionError as exc:
        raise BadInput(str(exc)) from None
    finally:
        release_stop_signals()


def _after(plan: Plan, *, outcome: Outcome, out: Path, tap: Tap, started: float) -> ExploreResult:
    """The run's result once its actors are gone: run.json, written from the hub's record if the
    agent wrote none."""
    options, cfg = plan.options, plan.cfg
    interrupted = outcome.status == 130
    run_json = out / "run.json"
    if not run_json.exists() or run_json.stat().st_mtime < started:
        # The agent wrote no results (it died, or was killed writing them): the hub heard the
        # whole run, and they are written from that.
        unwritten = write_backup(out, tap=tap, cfg=cfg, world=plan.world, body=options.body,
                                 wall_time_s=time.time() - started,
                                 reason=outcome.message or "the agent ended without results",
                                 command=options.command_line)
        if unwritten is not None:
            raise NoResults(unwritten, status=130 if interrupted else 1)
    if interrupted:
        status = 130
    elif outcome.failed_actor is not None:
        status = 1
    else:
        status = outcome.final_status if outcome.final_status is not None else outcome.status
    try:
        return ExploreResult.from_folder(out, exit_status=status)
    except (ValueError, OSError) as exc:
        raise NoResults(str(exc), status=130 if interrupted else 1) from None


def explore_with(options: Options, *, report: Report | None = None, live: bool = False,
                 report_hub: Report | None = None) -> ExploreResult:
    """One launch of options (the credentials removed at the end)."""
    say = report or log.warning
    checked = plan(options)
    take_secrets(checked, report=say)
    try:
        return run(checked, report=say, live=live, report_hub=report_hub or log.info)
    finally:
        if checked.secrets is not None:
            checked.secrets.remove()
