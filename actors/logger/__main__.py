"""``python -m actors.logger``: run the logger actor alone."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bridge.actor import run_actor
from bridge.cli import add_actor_args, endpoints_from_args, keys_from_args
from bridge.session import DEFAULT_HUB
from actors.logger.actor import LoggerActor


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m actors.logger", description=__doc__)
    parser.add_argument("--log-folder", type=Path, default=Path("logs"), help="folder of the log files (default %(default)s)")
    parser.add_argument("--ext", default="log", help="log file extension (default %(default)s)")
    parser.add_argument("--echo", action=argparse.BooleanOptionalAction, default=None, help="echo records to the console (default: when it is a terminal)")
    add_actor_args(parser, default_connect=(DEFAULT_HUB,), role="logger")
    args = parser.parse_args(argv)
    actor = LoggerActor(
        folder=args.log_folder, ext=args.ext, echo=args.echo,
        keys=keys_from_args(args), endpoints=endpoints_from_args(args), severity=args.severity,
    )
    return run_actor(actor)


if __name__ == "__main__":
    sys.exit(main())
