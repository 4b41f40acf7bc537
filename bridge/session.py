"""Zenoh session setup: peer mode, no multicast scouting, loopback unless configured.

Nothing listens beyond 127.0.0.1 unless the user passes a ``--listen`` endpoint that does; such a
session should use TLS and user/password authentication (bridge.security), and is warned about
otherwise.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import logging
import socket
from dataclasses import dataclass
from typing import TypeAlias

import zenoh

from bridge.security import Security, apply_security, exposure_warning

log = logging.getLogger("zenoh-session")

HUB_HOST = "127.0.0.1"
DEFAULT_HUB_PORT = 7447
DEFAULT_HUB = f"tcp/{HUB_HOST}:{DEFAULT_HUB_PORT}"
"""Where launch's hub listens and where tools connect by default."""
HUB_PORTS = range(DEFAULT_HUB_PORT, DEFAULT_HUB_PORT + 32)
"""The ports launch tries for its hub, in order, when no --listen names one (7447-7478)."""
EPHEMERAL_LOOPBACK = "tcp/127.0.0.1:0"

Session: TypeAlias = zenoh.Session
"""An open Zenoh session, for code outside bridge/ that is handed one (launch's hub)."""


@dataclass(frozen=True, kw_only=True)
class Endpoints:
    """How a session joins the Zenoh network."""

    mode: str = "peer"
    listen: tuple[str, ...] = (EPHEMERAL_LOOPBACK,)
    connect: tuple[str, ...] = ()
    lease_ms: int = 10_000
    """Link lease (Zenoh's default): a link whose peer says nothing for this long is closed. A dead
    process closes its links at once; a frozen one is found by bridge.watchdog; so the lease only
    has to ride out a starved process or a flaky Wi-Fi link, never to detect anything."""
    security: Security | None = None
    """TLS files and user/password credentials (None: plain TCP, no authentication)."""

    def __post_init__(self) -> None:
        if self.mode not in ("peer", "client", "router"):
            raise ValueError(f"zenoh mode {self.mode!r} is not one of peer, client, router")
        for endpoint in (*self.listen, *self.connect):
            if "/" not in endpoint:
                raise ValueError(f"zenoh endpoint {endpoint!r} is not of the form tcp/HOST:PORT")
        sec = self.security
        if any(e.startswith("tls/") for e in self.listen) and not (sec and sec.can_listen_tls):
            raise ValueError("a tls/ listen endpoint needs a certificate and its key (--tls-cert, --tls-key)")
        if any(e.startswith("tls/") for e in self.connect) and not (sec and sec.can_connect_tls):
            raise ValueError("a tls/ connect endpoint needs the CA certificate that signed the peer's (--tls-ca)")


def zenoh_config(endpoints: Endpoints) -> zenoh.Config:
    """A Zenoh config for these endpoints with multicast scouting off."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(endpoints.mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    # Zenoh's open waits scouting/delay (500 ms) in router mode for peers to show up, even with
    # multicast scouting off; connect endpoints are retried in the background anyway.
    cfg.insert_json5("scouting/delay", "0")
    # Every message here is a small JSON payload: no shared memory, so no /dev/shm segments per
    # process and link (which a process killed mid-handshake left behind) and no SHM handshake.
    cfg.insert_json5("transport/shared_memory/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(list(endpoints.listen)))
    cfg.insert_json5("connect/endpoints", json.dumps(list(endpoints.connect)))
    cfg.insert_json5("transport/link/tx/lease", str(endpoints.lease_ms))
    # Retry a connect endpoint instead of failing at open: a body may come up after the hub.
    cfg.insert_json5("connect/timeout_ms", "-1")
    cfg.insert_json5("connect/exit_on_failure", "false")
    if endpoints.security is not None:
        apply_security(cfg, endpoints.security)
    return cfg


class AddressInUse(ConnectionError):
    """A listen endpoint is already bound by another process (EADDRINUSE)."""


def open_session(endpoints: Endpoints) -> zenoh.Session:
    """Open a session; a listen endpoint already in use is a one-line error (AddressInUse)."""
    warning = exposure_warning(endpoints.listen, endpoints.security)
    if warning is not None:
        log.warning(warning)
    try:
        return zenoh.open(zenoh_config(endpoints))
    except zenoh.ZError as exc:
        text = str(exc)
        kind = AddressInUse if f"os error {errno.EADDRINUSE})" in text or "Address already in use" in text else ConnectionError
        raise kind(f"cannot open a Zenoh session listening on {', '.join(endpoints.listen) or '-'}: {text}") from None


def hub_endpoint(port: int) -> str:
    """The loopback TCP endpoint of a hub port."""
    return f"tcp/{HUB_HOST}:{port}"


def open_hub(endpoints: Endpoints, *, search: bool, ports: range = HUB_PORTS) -> tuple[zenoh.Session, str]:
    """Open launch's hub session and return it with the endpoint it listens on.

    With search, the hub listens on the first of ports that it can bind, tried by opening the
    session itself (a separate probe socket would race with another launch starting at the same
    moment); endpoints.listen is ignored. Without, it listens on endpoints.listen, the first of
    which is returned, and a taken port is an error. ConnectionError: no port could be bound.
    """
    if not search:
        return open_session(endpoints), endpoints.listen[0]
    for port in ports:
        endpoint = hub_endpoint(port)
        try:
            return open_session(dataclasses.replace(endpoints, listen=(endpoint,))), endpoint
        except AddressInUse:
            continue
    raise ConnectionError(f"no free hub port on {HUB_HOST}: {ports.start}-{ports.stop - 1} are all in use "
                          "(pass --listen tcp/127.0.0.1:PORT)")


def hub_line(endpoint: str, *, searched: bool) -> str:
    """What launch prints first: the hub it uses, and which default ports were taken before it."""
    port = int(endpoint.rsplit(":", 1)[1]) if searched else DEFAULT_HUB_PORT
    if port == DEFAULT_HUB_PORT:
        return f"hub {endpoint}"
    taken = f"{DEFAULT_HUB_PORT}" if port == DEFAULT_HUB_PORT + 1 else f"{DEFAULT_HUB_PORT}-{port - 1}"
    return f"hub {endpoint} ({taken} in use)"


def free_loopback_endpoint() -> str:
    """A loopback TCP endpoint on a currently free port (for tests and parallel runs)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{sock.getsockname()[1]}"
