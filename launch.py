"""Explore a maze: start the logger, body, controller and agent actors and supervise them.

The run itself is metalphoenix.launching's (as ``metalphoenix.explore``); this is its command line.

Exit status: 0 the maze was solved, 1 the run failed (the reason is in run.json) or an actor
died, 2 bad input (config, maze file, options), 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from actors.body.registry import bodies
from bridge.cli import add_zenoh_args
from bridge.prologue import choices_help
from bridge.supervisor import ActorSpec
from bridge.watchdog import HANG_TIMEOUT_S, REMOTE_TIMEOUT_S
from metalphoenix import launching

if TYPE_CHECKING:
    from actors.agent.config import AppConfig
    from bridge.access import LaunchSecrets

HERE = Path(__file__).resolve().parent
DEFAULT_CONFIG = HERE / "config.conf"
"""Beside launch.py, whichever copy of the project it is run from."""
RESULT_FILES = ("run.json", "config.conf", "data_analysis.conf", "tree.png", "trajectory.png", "cell_map.txt", "logs/")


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
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG,
                        help="config file (default: config.conf beside launch.py)")
    parser.add_argument(
        "--body", default=DEFAULT_BODY, choices=tuple(kinds),
        help="body kind: " + choices_help({name: kind.description for name, kind in kinds.items()}, default=DEFAULT_BODY),
    )
    parser.add_argument("--out", type=Path, default=None, help="results folder (default: a new folder under runs/)")
    add_override_args(parser)
    parser.add_argument("--noise", type=float, default=launching.Options.noise, metavar="SIGMA_M", help="simulated sensor noise sigma in metres (default 0)")
    parser.add_argument("--fault", action="append", default=[], metavar="SPEC",
                        help="inject a sensor fault into a simulated body (repeatable): KIND:SENSORS[=VALUE][@START_S[+DURATION_S]], "
                        "e.g. stuck:front=0.3@20, dropout:all@30+1, noise:all=0.01")
    parser.add_argument("--gui", action="store_true", help="open the PyBullet window (pybullet body)")
    parser.add_argument("--realtime", action="store_true", help="simulate at wall-clock rate instead of lockstep")
    parser.add_argument("--hardware", default=launching.Options.hardware, choices=("real", "fake"),
                        help=f"{' or '.join(n for n, k in kinds.items() if k.hardware)} body: the car's hardware "
                        "(default) or its hardware-free double")
    parser.add_argument("--foxglove", action="store_true", help="stream the run live to the Foxglove app on ws://127.0.0.1:8765 "
                        "(a free port when 8765 is taken; the URL is printed)")
    parser.add_argument("--store", type=Path, default=HERE / "runs" / "store.jsonl",
                        help="store of solved runs that intelligence high learns from (default: runs/store.jsonl)")
    parser.add_argument("--timeout", type=float, default=launching.Options.timeout, help="seconds to wait for every actor to come alive (default %(default)s)")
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


def actor_specs(args: argparse.Namespace, *, cfg: AppConfig, out: Path, hub: str,
                secrets: LaunchSecrets | None = None) -> list[ActorSpec]:
    """The command lines of the actors of a parsed command line (metalphoenix.launching.actor_specs)."""
    options = launching.with_config_network(launching.options_from_args(args), cfg)
    return launching.actor_specs(options, cfg=cfg, out=out, hub=hub, secrets=secrets)


def report(message: str) -> None:
    """A verdict or warning of the launch, on stderr as it is made."""
    print(f"launch: {message}", file=sys.stderr, flush=True)


def _exit_on_sigterm(signum: int, _frame: object) -> None:
    """Exit now, through the exit handlers (the registry entry, the credentials). Not by raising
    SystemExit: a signal that lands in a finaliser or a weakref callback would have it printed
    and swallowed, and launch would go on."""
    import atexit
    import os
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    from metalphoenix.result import BadInput, NoResults

    import atexit
    import dataclasses
    import shlex
    import signal

    # A SIGTERM ends launch through its exit handlers (its registry entry and credentials are
    # removed); while the actors run the supervisor handles it, and stops them first.
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    atexit.register(signal.signal, signal.SIGTERM, signal.SIG_IGN)  # the last exit handler: no death after

    options = dataclasses.replace(launching.options_from_args(build_parser().parse_args(argv)),
                                  command_line=shlex.join(["python", "launch.py", *(sys.argv[1:] if argv is None else argv)]))
    try:
        result = launching.explore_with(options, report=report, live=True,
                                        report_hub=lambda line: print(line, file=sys.stderr, flush=True))
    except BadInput as exc:
        report(str(exc))
        return 2
    except NoResults as exc:
        report(str(exc))
        return exc.status
    print("\n".join(summary(result.out)))
    return result.exit_status


if __name__ == "__main__":
    sys.exit(main())
