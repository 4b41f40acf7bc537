"""``python -m actors.controller``: run the controller actor alone."""

from __future__ import annotations

import argparse
import sys

from bridge.actor import run_actor
from bridge.cli import add_actor_args, endpoints_from_args, keys_from_args
from bridge.session import DEFAULT_HUB
from actors.controller.actor import ControllerActor


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m actors.controller", description=__doc__)
    add_actor_args(parser, default_connect=(DEFAULT_HUB,), role="controller")
    args = parser.parse_args(argv)
    actor = ControllerActor(keys=keys_from_args(args), endpoints=endpoints_from_args(args), severity=args.severity)
    return run_actor(actor)


if __name__ == "__main__":
    sys.exit(main())
