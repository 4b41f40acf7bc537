"""Command-line options every actor and tool shares: robot, namespace, Zenoh endpoints, security.

Security files are checked where the options become a Security (``security_from_args``), so every
actor, tool and launch refuses a bad TLS file before Zenoh loads it; ``endpoints_from_args`` turns
such a mistake into one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TypedDict

from bridge.access import ACCESS_FILE, ENV_ACCESS, ENV_CREDENTIALS, ENV_USERS, ENV_ZID, USERS_FILE, credentials_file
from bridge.keys import DEFAULT_NAMESPACE, DEFAULT_ROBOT, Keys
from bridge.launches import LaunchEntry, attach, launch_of_hub
from bridge.logs import SEVERITIES
from bridge.prologue import fail
from bridge.security import OPTIONS, Security, check_tls_files
from bridge.session import DEFAULT_HUB, EPHEMERAL_LOOPBACK, Endpoints

SECURITY_OPTIONS: dict[str, str] = OPTIONS
"""Security field -> its command-line option (launch forwards them to the actors it starts)."""


def add_zenoh_args(parser: argparse.ArgumentParser, *, default_connect: tuple[str, ...] = (),
                   attach: bool = False, role: str = "tools", config_section: str | None = None) -> None:
    """--robot, --namespace, --connect, --listen, --mode.

    With attach, no --connect means the hub of the newest running launch (bridge.launches), and
    default_connect only when none runs. A session that joins a registered launch without
    security options of its own takes that launch's files of role (bridge.access). With
    config_section, --namespace, --connect, --listen and --mode default to None: the keys of that
    name in that section of a config file give them (launch's [ZENOH]), and their help says so.
    """
    group = parser.add_argument_group("zenoh")
    default = ", ".join(default_connect) or "none"
    if attach:
        default = f"the hub of the newest running launch, else {default}"
    defaults = {"namespace": f"default {DEFAULT_NAMESPACE}", "connect": f"default {default}",
                "listen": f"default {EPHEMERAL_LOOPBACK}: loopback only", "mode": "default peer"}
    if config_section is not None:
        defaults = {option: f"default: [{config_section}] {option} of the config file" for option in defaults}
    group.add_argument("--robot", default=DEFAULT_ROBOT, help="robot name: every key is <namespace>/<robot>/... (default %(default)s)")
    group.add_argument("--namespace", default=DEFAULT_NAMESPACE, help=f"key namespace ({defaults['namespace']})")
    group.add_argument(
        "--connect", action="append", default=None, metavar="ENDPOINT",
        help=f"Zenoh endpoint to connect to, e.g. tcp/192.168.1.20:7447 (repeatable; {defaults['connect']})",
    )
    group.add_argument(
        "--listen", action="append", default=None, metavar="ENDPOINT",
        help=f"Zenoh endpoint to listen on (repeatable; {defaults['listen']})",
    )
    group.add_argument("--mode", default="peer", choices=("peer", "client", "router"), help=f"Zenoh mode ({defaults['mode']})")
    if config_section is not None:
        parser.set_defaults(namespace=None, mode=None)
    secure = parser.add_argument_group("security (a car on Wi-Fi: see docs/security.md)")
    secure.add_argument("--tls-ca", type=Path, default=None, dest="tls_ca", metavar="FILE",
                        help="CA certificate (PEM) that signed the certificate of the tls/ peers to connect to")
    secure.add_argument("--tls-cert", type=Path, default=None, dest="tls_certificate", metavar="FILE",
                        help="this session's certificate (PEM), to listen on tls/ endpoints")
    secure.add_argument("--tls-key", type=Path, default=None, dest="tls_private_key", metavar="FILE",
                        help="the private key (PEM) of --tls-cert")
    secure.add_argument("--credentials", type=Path, default=None, metavar="FILE",
                        help="file of one line user:password: who this session is to its peers")
    secure.add_argument("--users", type=Path, default=None, metavar="FILE",
                        help="file of user:password lines: the only peers this session admits")
    parser.set_defaults(_default_connect=default_connect, _attach=attach, _prog=parser.prog, _role=role)


def key_tool_parser(prog: str, description: str, *, duration_help: str = "exit after this many seconds",
                    default_key: str | None = f"{DEFAULT_NAMESPACE}/**") -> argparse.ArgumentParser:
    """The parser of a tool on a key expression (mp-echo, mp-hz, mp-record): KEYEXPR, --duration
    and the Zenoh options, joining the newest running launch by default. default_key None: every
    key of --robot, and a key that does not start with the namespace is the robot's (bridge.tools)."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    key_help = ("key expression; relative to the robot unless it starts with the namespace, or a topic name "
                "(default: every key of --robot)") if default_key is None else "key expression (default %(default)s)"
    parser.add_argument("keyexpr", nargs="?", default=default_key, help=key_help)
    parser.add_argument("--duration", type=float, default=None, help=duration_help)
    add_zenoh_args(parser, default_connect=(DEFAULT_HUB,), attach=True)
    return parser


def add_actor_args(parser: argparse.ArgumentParser, *, default_connect: tuple[str, ...] = (),
                   attach: bool = False, role: str = "tools") -> None:
    """Zenoh options plus --severity for an actor process."""
    add_zenoh_args(parser, default_connect=default_connect, attach=attach, role=role)
    parser.add_argument("--severity", default="mid", choices=SEVERITIES, help="log severity (default %(default)s)")


def security_from_args(args: argparse.Namespace, *, environ: Mapping[str, str] = os.environ) -> Security | None:
    """The Security the parsed options describe, else the one the environment names (launch hands
    its actors their files so, bridge.access), else None; its TLS files are checked
    (bridge.security.check_tls_files). ValueError: a bad file, in one line."""
    given = {field: getattr(args, field, None) for field in SECURITY_OPTIONS}
    if all(v is None for v in given.values()):
        named = {field: environ.get(var) for field, var in
                 (("credentials", ENV_CREDENTIALS), ("users", ENV_USERS), ("access", ENV_ACCESS))}
        if not any(named.values()):
            return None
        return Security(**{field: Path(value) for field, value in named.items() if value},
                        zid=environ.get(ENV_ZID) or None)
    security = Security(**given)
    check_tls_files(security)
    return security


def launch_security(entry: LaunchEntry, *, role: str) -> Security | None:
    """The files of role in a registered launch's folder (None: it runs without)."""
    if not entry.secrets:
        return None
    folder = Path(entry.secrets)
    return Security(credentials=credentials_file(folder, role), users=folder / USERS_FILE, access=folder / ACCESS_FILE)


def security_argv(security: Security | None) -> list[str]:
    """The command-line options that describe security (to start another process with it)."""
    argv: list[str] = []
    for field, option in SECURITY_OPTIONS.items():
        value = getattr(security, field, None)
        if value is not None:
            argv += [option, str(Path(value).resolve())]
    return argv


def endpoints_from_args(args: argparse.Namespace) -> Endpoints:
    """The Endpoints the parsed options describe. A bad security file or endpoint is a user error,
    like a bad option to argparse: one line ``<prog>: <what is wrong>`` on stderr, exit status 2."""
    prog = getattr(args, "_prog", None) or sys.argv[0]
    connect = tuple(args.connect) if args.connect else tuple(args._default_connect)
    listen = tuple(args.listen) if args.listen else (EPHEMERAL_LOOPBACK,)
    try:
        security = security_from_args(args)
        endpoints = Endpoints(mode=args.mode, listen=listen, connect=connect, security=security)
        entry = None
        if not args.connect and getattr(args, "_attach", False):
            # Only once the options are good: a tool says which running launch it attaches to.
            entry = attach(prog=prog)
            if entry is not None:
                connect = (entry.hub,)
        elif security is None and args.connect:
            entry = launch_of_hub(connect)  # --connect to a registered launch's hub: its files too
        if entry is not None and security is None:
            security = launch_security(entry, role=getattr(args, "_role", "tools"))
        if entry is not None:
            endpoints = Endpoints(mode=args.mode, listen=listen, connect=connect, security=security)
    except ValueError as exc:
        fail(prog, exc)
    return endpoints


class ActorOptions(TypedDict):
    """What every actor's constructor takes from the command line (``Actor(**actor_options(args))``)."""

    keys: Keys
    endpoints: Endpoints
    severity: str


def actor_options(args: argparse.Namespace) -> ActorOptions:
    """The robot, endpoints and severity of the options of ``add_actor_args``."""
    return ActorOptions(keys=keys_from_args(args), endpoints=endpoints_from_args(args), severity=args.severity)


def keys_from_args(args: argparse.Namespace) -> Keys:
    """The Keys of the robot the parsed options name."""
    return Keys(robot=args.robot, namespace=args.namespace)
