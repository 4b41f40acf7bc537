"""``python -m actors.controller``: run the controller actor alone."""

from __future__ import annotations

import sys

from bridge.actor import run_actor
from bridge import prologue
from bridge.cli import actor_options, add_actor_args
from bridge.session import DEFAULT_HUB
from actors.controller.actor import ControllerActor


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m actors.controller", __doc__)
    add_actor_args(parser, default_connect=(DEFAULT_HUB,), role="controller")
    return run_actor(ControllerActor(**actor_options(parser.parse_args(argv))))


if __name__ == "__main__":
    sys.exit(main())
