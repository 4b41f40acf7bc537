"""``python -m actors.agent --config config.conf --out DIR``: run the mission alone.

Exit status: 0 solved, 1 failed (run.json says why), 2 bad input.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from bridge.actor import run_actor
from bridge import prologue
from bridge.cli import add_zenoh_args, endpoints_from_args, keys_from_args
from bridge.session import DEFAULT_HUB
from actors.agent.actor import AgentActor
from actors.agent.config import ConfigError, add_override_args, apply_overrides, given_overrides, load_config
from actors.agent.store import DEFAULT_STORE, RunStore


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m actors.agent", __doc__)
    parser.add_argument("--config", type=Path, default=Path("config.conf"), help="config file (default %(default)s)")
    parser.add_argument("--out", type=Path, required=True, help="results folder")
    parser.add_argument("--analysis-file", type=Path, default=None, help="data_analysis.conf to append to (default: in --out)")
    parser.add_argument("--body", default="unknown", help="body kind, for the results")
    parser.add_argument("--store", type=Path, default=DEFAULT_STORE,
                        help="store of solved runs, intelligence high learns from it (default %(default)s)")
    parser.add_argument("--command-line", default=None, metavar="TEXT",
                        help="the command line that started the run, for run.json (default: this one)")
    parser.add_argument("--serve", action="store_true",
                        help="explore each NewRun of a warm robot (metalphoenix.Robot) until stopped, not the config's maze once")
    add_override_args(parser)  # --severity among them: the agent's own log severity too
    add_zenoh_args(parser, default_connect=(DEFAULT_HUB,), role="agent")
    args = parser.parse_args(argv)
    overrides = given_overrides(args)
    try:
        from world.geometry import build_world
        from world.maze_file import load_maze

        cfg = apply_overrides(load_config(args.config), **overrides)
        world = build_world(load_maze(cfg.maze_file, allow_loops=True), corridor_m=cfg.corridor_m, wall_m=cfg.wall_m)
    except (ConfigError, ValueError, OSError) as exc:
        return prologue.refuse(exc, prog="agent")
    actor = AgentActor(config=cfg, world=world, out=args.out, body=args.body, analysis_file=args.analysis_file,
                       store=RunStore(path=args.store), overrides=overrides, serve=args.serve, hot_reload=not args.serve,
                       command_line=args.command_line or shlex.join([sys.executable, "-m", "actors.agent", *sys.argv[1:]]),
                       keys=keys_from_args(args), endpoints=endpoints_from_args(args), severity=cfg.severity)
    return run_actor(actor)


if __name__ == "__main__":
    sys.exit(main())
