"""``mp-pub``: send one control message to a running robot (ros2 topic pub, once).

    mp-pub --control control Abort '{"reason": "stopped by hand"}'
    mp-pub --control control Configure '{"config": {"speed": 9, "priority_list": ["SOUTH", "WEST", "EAST", "NORTH"]}}'

The message is given as JSON of its fields (``mp-interface show Abort``); omitted fields take
their defaults (a Configure replaces the controller's whole configuration, so give every field
that is not at its default). Only what the ``control`` role may send can be sent (bridge.access:
``agent/control``), and only with ``--control``: without it a tool is read-only, and this one
refuses to start. With it, the tool joins a secure launch with that launch's ``control``
credentials (docs/security.md), as a Zenoh client of its hub (default ``--mode client``): the
actors admit a control message from the hub, never on a link they dialled to a tool. It waits for a subscriber of the key (the controller) and sends
once; none within --wait seconds is one line and exit status 1.
"""

from __future__ import annotations

import sys
import time

import msgspec
import zenoh

from bridge import messages as m
from bridge.access import PUTS
from bridge.cli import add_zenoh_args, keys_from_args
from bridge.keys import TOPICS
from bridge.prologue import fail, one_line
from bridge.prologue import parser as entry_parser
from bridge.session import DEFAULT_HUB
from bridge.tools import join

ROLE = "control"
"""The role whose files mp-pub joins a launch with (bridge.access.ROLES)."""


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    sendable = PUTS[ROLE]
    parser = entry_parser("mp-pub", __doc__)
    parser.add_argument("topic", choices=sendable, help="the topic to send on")
    parser.add_argument("message", help=f"the message type: {', '.join(sorted({k.__name__ for t in sendable for k in TOPICS[t].carries}))}")
    parser.add_argument("fields", nargs="?", default="{}", help="its fields as a JSON object (default {})")
    parser.add_argument("--control", action="store_true",
                        help="send control messages: join with the launch's control credentials (required)")
    parser.add_argument("--wait", type=float, default=3.0, help="seconds to wait for a subscriber (default %(default)s)")
    add_zenoh_args(parser, default_connect=(DEFAULT_HUB,), attach=True, role=ROLE)
    parser.set_defaults(mode="client")
    for action in parser._actions:
        if "--mode" in action.option_strings:
            action.help = "Zenoh mode (default client: all it sends goes through the hub)"
    args = parser.parse_args(argv)
    prog = parser.prog
    if not args.control:
        fail(prog, f"sending on {args.topic} needs --control (tools are read-only unless told: docs/security.md)")
    topic = TOPICS[args.topic]
    kinds = {kind.__name__: kind for kind in topic.carries}
    if args.message not in kinds:
        fail(prog, f"{args.topic} carries {', '.join(kinds)}, not {args.message!r}")
    try:
        fields = msgspec.json.decode(args.fields.encode())
    except msgspec.DecodeError as exc:
        fail(prog, f"fields {args.fields!r}: not JSON ({exc})")
    if not isinstance(fields, dict):
        fail(prog, f"fields {args.fields!r}: not a JSON object")
    try:
        msg = m.decode(msgspec.json.encode({**fields, "type": args.message}), kinds[args.message])
    except m.SchemaError as exc:
        fail(prog, f"{args.message} {args.fields}: {exc}")
    try:
        key = keys_from_args(args).topic(topic)
    except ValueError as exc:
        fail(prog, exc)
    session = join(prog, args)
    try:
        publisher = session.declare_publisher(key, encoding=zenoh.Encoding(m.encoding_of(type(msg))),
                                              congestion_control=zenoh.CongestionControl.BLOCK)
        deadline = time.monotonic() + args.wait
        while not publisher.matching_status:
            if time.monotonic() > deadline:
                print(f"{prog}: nobody subscribes to {key} within {args.wait:g} s (is the run's controller up?)",
                      file=sys.stderr)
                return 1
            time.sleep(0.02)
        publisher.put(m.encode(msg))
        print(f"{prog}: sent {type(msg).__name__} on {key}", file=sys.stderr)
        publisher.undeclare()
    except zenoh.ZError as exc:
        print(f"{prog}: {key}: {one_line(exc)}", file=sys.stderr)
        return 1
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
