"""``python -m actors.logger``: run the logger actor alone."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bridge.actor import run_actor
from bridge import prologue
from bridge.cli import actor_options, add_actor_args
from bridge.session import DEFAULT_HUB
from actors.logger.actor import LoggerActor


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m actors.logger", __doc__)
    parser.add_argument("--log-folder", type=Path, default=Path("logs"), help="folder of the log files (default %(default)s)")
    parser.add_argument("--ext", default="log", help="log file extension (default %(default)s)")
    parser.add_argument("--echo", action=argparse.BooleanOptionalAction, default=None, help="echo records to the console (default: when it is a terminal)")
    add_actor_args(parser, default_connect=(DEFAULT_HUB,), role="logger")
    args = parser.parse_args(argv)
    return run_actor(LoggerActor(folder=args.log_folder, ext=args.ext, echo=args.echo, **actor_options(args)))


if __name__ == "__main__":
    sys.exit(main())
