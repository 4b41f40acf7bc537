"""Command-line options every actor and tool shares: robot, namespace, Zenoh endpoints."""

from __future__ import annotations

import argparse

from bridge.keys import DEFAULT_NAMESPACE, DEFAULT_ROBOT, Keys
from bridge.logs import SEVERITIES
from bridge.session import EPHEMERAL_LOOPBACK, Endpoints


def add_zenoh_args(parser: argparse.ArgumentParser, *, default_connect: tuple[str, ...] = ()) -> None:
    """--robot, --namespace, --connect, --listen, --mode."""
    group = parser.add_argument_group("zenoh")
    group.add_argument("--robot", default=DEFAULT_ROBOT, help="robot name: every key is <namespace>/<robot>/... (default %(default)s)")
    group.add_argument("--namespace", default=DEFAULT_NAMESPACE, help="key namespace (default %(default)s)")
    group.add_argument(
        "--connect", action="append", default=None, metavar="ENDPOINT",
        help=f"Zenoh endpoint to connect to, e.g. tcp/192.168.1.20:7447 (repeatable; default {', '.join(default_connect) or 'none'})",
    )
    group.add_argument(
        "--listen", action="append", default=None, metavar="ENDPOINT",
        help=f"Zenoh endpoint to listen on (repeatable; default {EPHEMERAL_LOOPBACK}: loopback only)",
    )
    group.add_argument("--mode", default="peer", choices=("peer", "client", "router"), help="Zenoh mode (default %(default)s)")
    parser.set_defaults(_default_connect=default_connect)


def add_actor_args(parser: argparse.ArgumentParser, *, default_connect: tuple[str, ...] = ()) -> None:
    """Zenoh options plus --severity for an actor process."""
    add_zenoh_args(parser, default_connect=default_connect)
    parser.add_argument("--severity", default="mid", choices=SEVERITIES, help="log severity (default %(default)s)")


def endpoints_from_args(args: argparse.Namespace) -> Endpoints:
    """The Endpoints the parsed options describe."""
    connect = tuple(args.connect) if args.connect else tuple(args._default_connect)
    listen = tuple(args.listen) if args.listen else (EPHEMERAL_LOOPBACK,)
    return Endpoints(mode=args.mode, listen=listen, connect=connect)


def keys_from_args(args: argparse.Namespace) -> Keys:
    """The Keys of the robot the parsed options name."""
    return Keys(robot=args.robot, namespace=args.namespace)
