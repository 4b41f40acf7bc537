"""Explore a maze: start the logger, body, controller and agent actors and supervise them.

Exit status: 0 the maze was solved, 1 the run failed (the reason is in run.json) or an actor
died, 2 bad input (config, maze file, options), 130 interrupted.
"""

from __future__ import annotations

import argparse
import atexit
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from actors.agent.console import LiveStatus
from actors.body.registry import bodies, get_body
from bridge.access import LaunchSecrets, make_secrets
from bridge.cli import add_zenoh_args, security_argv, security_from_args
from bridge.keys import Keys, Topics
from bridge.prologue import choices_help, one_line
from bridge.launches import RegistryError, register_launch, registry_dir
from bridge.security import Security
from bridge.session import DEFAULT_HUB, Endpoints, hub_line, open_hub
from bridge.supervisor import ActorSpec, Supervisor, run_supervisor
from bridge.tap import Tap
from bridge.watchdog import HANG_TIMEOUT_S, REMOTE_TIMEOUT_S

if TYPE_CHECKING:
    from actors.agent.config import AppConfig
    from world.geometry import World

HERE = Path(__file__).resolve().parent
DEFAULT_CONFIG = HERE / "config.conf"
RESULT_FILES = ("run.json", "data_analysis.conf", "tree.png", "trajectory.png", "cell_map.txt", "logs/")
MAX_TIMEOUT_S = 3600.0
"""The longest --timeout: an actor that is not alive after an hour will not come."""
MAX_NOISE_M = 1.0
"""The largest --noise sigma: beyond a metre the readings say nothing about the walls."""


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a bad option is one line on stderr (exit 2), as every other bad input."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"launch: {message} (see --help)\n")




def build_parser() -> argparse.ArgumentParser:
    from actors.agent.config import add_override_args
    from actors.body.registry import DEFAULT_BODY

    kinds = bodies()
    parser = OneLineParser(
        prog="python launch.py",
        description="Explore a maze with the MetalPhoenix robot: logger, body, controller and agent "
        "actors over Zenoh. Results (run.json, data_analysis.conf, tree.png, logs/) go to --out.",
        epilog="Exit status: 0 solved, 1 run failed or an actor died, 2 bad input, 130 interrupted.",
    )
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="config file (default: config.conf beside launch.py)")
    parser.add_argument(
        "--body", default=DEFAULT_BODY, choices=tuple(kinds),
        help="body kind: " + choices_help({name: kind.description for name, kind in kinds.items()}, default=DEFAULT_BODY),
    )
    parser.add_argument("--out", type=Path, default=None, help="results folder (default: a new folder under runs/)")
    add_override_args(parser)
    parser.add_argument("--noise", type=float, default=0.0, metavar="SIGMA_M", help="simulated sensor noise sigma in metres (default 0)")
    parser.add_argument("--fault", action="append", default=[], metavar="SPEC",
                        help="inject a sensor fault into a simulated body (repeatable): KIND:SENSORS[=VALUE][@START_S[+DURATION_S]], "
                        "e.g. stuck:front=0.3@20, dropout:all@30+1, noise:all=0.01")
    parser.add_argument("--gui", action="store_true", help="open the PyBullet window (pybullet body)")
    parser.add_argument("--realtime", action="store_true", help="simulate at wall-clock rate instead of lockstep")
    parser.add_argument("--hardware", default="real", choices=("real", "fake"),
                        help=f"{' or '.join(n for n, k in kinds.items() if k.hardware)} body: the car's hardware "
                        "(default) or its hardware-free double")
    parser.add_argument("--foxglove", action="store_true", help="stream the run live to the Foxglove app on ws://127.0.0.1:8765")
    parser.add_argument("--store", type=Path, default=HERE / "runs" / "store.jsonl",
                        help="store of solved runs that intelligence high learns from (default: runs/store.jsonl)")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for every actor to come alive (default %(default)s)")
    parser.add_argument("--hang-timeout", type=float, default=HANG_TIMEOUT_S, metavar="S",
                        help="an actor on this machine whose event loop makes no progress for S seconds while it "
                        "could run is hung (one waiting for a CPU never is; default %(default)s)")
    parser.add_argument("--remote-timeout", type=float, default=REMOTE_TIMEOUT_S, metavar="S",
                        help="an actor on another machine (--body remote) that sends no heartbeat for S seconds "
                        "ends the run (default %(default)s)")
    parser.add_argument("--insecure", action="store_true",
                        help="no per-launch credentials nor access control: any process on this machine can read "
                        "and steer the run (the behaviour before they existed; see docs/security.md)")
    add_zenoh_args(parser, config_section="ZENOH")
    return parser


INSECURE_WARNING = ("launch: --insecure: no authentication, no access control: any process on this machine can "
                    "read this run, steer the robot and forge its results")


def launch_secrets(keys: Keys) -> LaunchSecrets:
    """This launch's credentials folder, in the launch registry (else the system's temporary
    folder, if the registry is refused); removed when launch exits. OSError: it cannot be made."""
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
    base = HERE / "runs" / f"{stamp}_{maze.stem}_{initials}"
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


def check_options(args: argparse.Namespace) -> None:
    """Refuse the numeric options no actor could use; ValueError naming the option and what is allowed."""
    if not (math.isfinite(args.timeout) and 0.0 < args.timeout <= MAX_TIMEOUT_S):
        raise ValueError(f"--timeout {args.timeout:g}: allowed seconds > 0 and <= {MAX_TIMEOUT_S:g}")
    if not (math.isfinite(args.noise) and 0.0 <= args.noise <= MAX_NOISE_M):
        raise ValueError(f"--noise {args.noise:g}: allowed a sigma of 0-{MAX_NOISE_M:g} m")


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


def actor_specs(args: argparse.Namespace, *, cfg: AppConfig, out: Path, hub: str,
                secrets: LaunchSecrets | None = None) -> list[ActorSpec]:
    """The command lines of the four actors, all connected to the hub (args: after
    take_config_network); with secrets, each gets its role's files through its environment."""
    from actors.agent.config import override_argv

    py = sys.executable
    network = ["--robot", args.robot, "--namespace", args.namespace, "--mode", args.mode, "--connect", hub,
               *security_argv(security_from_args(args, environ={}))]
    for endpoint in args.connect or ():
        network += ["--connect", endpoint]
    common = [*network, "--severity", cfg.severity]
    kind = get_body(args.body)
    specs = [
        ActorSpec(
            name="logger",
            argv=[py, "-m", "actors.logger", "--log-folder", str(out / cfg.log_folder), "--ext", cfg.log_ext,
                  "--no-echo", *common],  # launch's live status prints the key events
        ),
        ActorSpec(name="controller", argv=[py, "-m", "actors.controller", *common]),
    ]
    if kind.local:
        body = [py, "-m", "actors.body", "--kind", args.body, "--maze", str(cfg.maze_file),
                "--corridor-m", str(cfg.corridor_m), "--wall-m", str(cfg.wall_m),
                "--noise", str(args.noise), "--seed", str(cfg.robot.seed), *common]
        if args.gui:
            body.append("--gui")
        if args.realtime:
            body.append("--realtime")
        for fault in args.fault:
            body += ["--fault", fault]
        if cfg.realism != "ideal":
            body += ["--realism", cfg.realism]
        if kind.hardware:
            body += ["--hardware", args.hardware]
        specs.append(ActorSpec(name="body", argv=body))
    if args.foxglove:
        specs.append(ActorSpec(name="foxglove", argv=[
            py, "-m", "actors.foxglove", "--maze", str(cfg.maze_file), "--corridor-m", str(cfg.corridor_m),
            "--wall-m", str(cfg.wall_m), *common]))
    # The agent loads the same file with every override at launch's value (--maze, --severity...):
    # its configuration is launch's, whatever the file says by the time it reads it.
    agent = [py, "-m", "actors.agent", "--config", str(cfg.source), "--out", str(out), "--body", args.body,
             "--store", str(args.store.resolve()), *override_argv(cfg), *network]
    specs.append(ActorSpec(name="agent", argv=agent))
    if secrets is None:
        return specs
    return [ActorSpec(name=spec.name, argv=spec.argv, env=secrets.environ(spec.name)) for spec in specs]


RECORDED_TOPICS = (Topics.TRUTH, Topics.DECISION, Topics.TREE, Topics.MAP, Topics.RESULT)
"""What launch keeps of a run on the hub, to write its results if the agent cannot."""


def write_backup(out: Path, *, tap: Tap, cfg: AppConfig, world: World, body: str, reason: str,
                 wall_time_s: float) -> str | None:
    """The results of a run whose agent wrote none (it died): the run as far as launch heard it.
    None, or why run.json could not be written (a full disk: the reason, in one line)."""
    import dataclasses
    import logging

    from actors.agent.config import for_maze
    from actors.agent.recorder import RunRecorder
    from actors.agent.results import ResultWrites

    recorder = RunRecorder(world=world)
    for msg in tap.messages():
        recorder.take(msg)
    recorder.finish()
    config = dataclasses.replace(cfg, robot=for_maze(cfg.robot, world))
    record = recorder.record(config=config, body=body, wall_time_s=wall_time_s, failure=reason)
    writes = ResultWrites(log=logging.getLogger("launch"))
    recorder.write(record, out=out, config=config, writes=writes)
    failed = writes.failed.get(out / "run.json")
    return None if failed is None else f"cannot write {out / 'run.json'}: {failed} (the run failed: {reason})"


def summary(out: Path) -> list[str]:
    """The three-line summary of a run from its run.json (ValueError: not a run record)."""
    from actors.agent.results import read_run_json

    record = read_run_json(out / "run.json")
    verdict = "SOLVED" if record.solved else f"FAILED: {record.failure}"
    priority = "".join(p[0] for p in record.priority_list)

    def num(value: float | None, decimals: int) -> str:
        return "-" if value is None else f"{value:.{decimals}f}"  # None: not measured (e.g. the agent died)

    return [
        f"{record.maze} on the {record.body} body, {record.strategy}, priority {priority}, "
        f"intelligence {record.intelligence}: "
        f"{verdict} ({num(record.sim_time_s, 1)} s robot time, {num(record.wall_time_s, 1)} s wall)",
        f"nodes {record.number_of_nodes}, dead ends {record.number_of_dead_end}, distance {num(record.distance_m, 2)} m "
        f"(shortest {num(record.shortest_path_m, 2)} m), rotations {record.rotations}, balance {record.balance_events}, "
        f"collisions {record.collisions}",
        f"results: {out}/ ({', '.join(f for f in RESULT_FILES if (out / f).exists())})",
    ]


def take_config_network(args: argparse.Namespace, cfg: AppConfig) -> None:
    """Set the Zenoh options that were not given to the config's [ZENOH] keys: an option
    overrides its key. args.listen stays None when neither names one (launch then searches a
    free hub port from DEFAULT_HUB)."""
    args.namespace = args.namespace or cfg.namespace
    args.mode = args.mode or cfg.zenoh_mode
    args.connect = args.connect or list(cfg.zenoh_connect) or None
    args.listen = args.listen or list(cfg.zenoh_listen) or None


def main(argv: list[str] | None = None) -> int:
    from actors.agent.config import ConfigError, apply_overrides, given_overrides, load_config
    from actors.body.faults import parse_fault
    from world.geometry import build_world
    from world.maze_file import MazeError, load_maze

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        cfg = apply_overrides(load_config(args.config), **given_overrides(args))
        listen_where = "--listen" if args.listen else f"{cfg.source}: [ZENOH] listen ="
        take_config_network(args, cfg)
        world = build_world(load_maze(cfg.maze_file, allow_loops=True), corridor_m=cfg.corridor_m, wall_m=cfg.wall_m)
        if args.fault and not get_body(args.body).simulated:
            simulated = ", ".join(name for name, kind in bodies().items() if kind.simulated)
            raise ValueError(f"--fault needs a simulated body ({simulated}), not --body {args.body}")
        for fault in args.fault:
            parse_fault(fault)
        if cfg.realism != "ideal" and not get_body(args.body).simulated:
            raise ValueError(f"--realism {cfg.realism} needs a simulated body, not --body {args.body}")
        keys = Keys(robot=args.robot, namespace=args.namespace)
        hub = (args.listen or [DEFAULT_HUB])[0]
        if hub.endswith(":0"):
            raise ValueError(f"{listen_where} {hub}: the hub needs a fixed port for the actors to connect to")
        explicit = security_from_args(args, environ={})
        check_options(args)
        planned = (args.out or default_out(cfg.maze_file, cfg.robot.priority_list, claim=False)).absolute()
        if (fault := folder_fault(planned)) is not None:
            raise ValueError(f"--out {planned}: {fault}" if args.out else f"run folder {planned}: {fault} (choose one with --out)")
        if (fault := folder_fault(planned / cfg.log_folder)) is not None:
            raise ConfigError(f"{cfg.source}: [UTILITY] log_folder = {cfg.log_folder}: {fault}")
    except (ConfigError, MazeError, ValueError, OSError) as exc:
        print(f"launch: {exc}", file=sys.stderr)
        return 2
    secrets = None
    if args.insecure:
        print(INSECURE_WARNING, file=sys.stderr, flush=True)
    elif explicit is None:
        try:
            secrets = launch_secrets(keys)
        except OSError as exc:
            print(f"launch: cannot make this launch's credentials folder: {exc.strerror or exc}", file=sys.stderr)
            return 2
    try:
        return _run(args, cfg=cfg, world=world, keys=keys, planned=planned, secrets=secrets,
                    security=explicit if secrets is None else Security(
                        credentials=secrets.credentials("launch"), users=secrets.users, access=secrets.access,
                        zid=secrets.zid("launch")))
    finally:
        if secrets is not None:
            secrets.remove()


def _run(args: argparse.Namespace, *, cfg: AppConfig, world: World, keys: Keys, planned: Path,
         secrets: LaunchSecrets | None, security: Security | None) -> int:
    """Open the hub, run the actors, write what the agent could not; the exit status."""
    try:
        hub_endpoints = Endpoints(mode="router", listen=tuple(args.listen or [DEFAULT_HUB]),
                                  connect=tuple(args.connect or ()), security=security)
    except ValueError as exc:
        print(f"launch: {exc}", file=sys.stderr)
        return 2
    try:  # without --listen, the first free port from 7447: a second launch just works
        hub_session, hub = open_hub(hub_endpoints, search=args.listen is None)
    except ConnectionError as exc:
        print(f"launch: {one_line(exc)}", file=sys.stderr)
        return 2
    try:  # only now: every check passed and the hub is ours
        out = (args.out.absolute() if args.out else default_out(cfg.maze_file, cfg.robot.priority_list))
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        hub_session.close()
        print(f"launch: --out {planned}: cannot be created ({exc.strerror})", file=sys.stderr)
        return 2
    out = out.resolve()
    print(hub_line(hub, searched=args.listen is None), file=sys.stderr, flush=True)
    status = LiveStatus(keys=keys)
    tap = Tap(keys=keys, topics=RECORDED_TOPICS)
    supervisor = Supervisor(
        specs=actor_specs(args, cfg=cfg, out=out, hub=hub, secrets=secrets), keys=keys, hub=hub_session,
        final="agent", startup_timeout_s=args.timeout, hang_timeout_s=args.hang_timeout,
        remote_timeout_s=args.remote_timeout, remote=() if get_body(args.body).local else ("body",),
        watchers=(status, tap), report=lambda message: print(f"launch: {message}", file=sys.stderr, flush=True),
    )
    register_launch(prog="launch", hub=hub, robot=args.robot, namespace=args.namespace, out=out,
                    secrets=secrets.folder if secrets is not None else None)
    started = time.time()
    try:
        outcome = run_supervisor(supervisor)
    except ConnectionError as exc:
        print(f"launch: {exc}", file=sys.stderr)
        return 2
    run_json = out / "run.json"
    if not run_json.exists() or run_json.stat().st_mtime < started:
        # The agent wrote no results (it died, or was killed writing them): launch heard the
        # whole run on the hub and writes them.
        unwritten = write_backup(out, tap=tap, cfg=cfg, world=world, body=args.body, wall_time_s=time.time() - started,
                                 reason=outcome.message or "the agent ended without results")
        if unwritten is not None:
            print(f"launch: {unwritten}", file=sys.stderr)
            return 130 if outcome.status == 130 else 1
    if (out / "run.json").exists():
        try:
            print("\n".join(summary(out)))
        except ValueError as exc:
            print(f"launch: {exc}", file=sys.stderr)
            return 130 if outcome.status == 130 else 1
    if outcome.status == 130:
        return 130
    if outcome.failed_actor is not None:
        return 1
    return outcome.final_status if outcome.final_status is not None else outcome.status


if __name__ == "__main__":
    sys.exit(main())
