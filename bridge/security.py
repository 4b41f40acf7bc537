"""Zenoh over TLS with user/password authentication, for a real car on a shared network.

By default every MetalPhoenix session listens on loopback only (bridge.session): nothing on the
network can reach it. A car on Wi-Fi must listen beyond loopback, so it listens on a ``tls/``
endpoint with a certificate signed by the lab's own CA, and admits only the users of a dictionary
file; the laptop connects with the CA certificate (so it knows it talks to the car) and its own
user and password. A peer without both can neither read the car's frames nor steer its wheels.
docs/security.md walks through the set-up.

Files, not command-line values, hold the secrets: a command line is visible to every local user.
"""

from __future__ import annotations

import ipaddress
import json
import re
from dataclasses import dataclass
from pathlib import Path

import zenoh

LOOPBACK_HOSTS = frozenset({"localhost", "127.0.0.1", "::1"})


@dataclass(frozen=True, kw_only=True)
class Security:
    """The TLS files and user/password credentials of one Zenoh session (each optional)."""

    tls_ca: Path | None = None
    """root_ca_certificate: the CA that signed the certificate of the peers this session connects to."""
    tls_certificate: Path | None = None
    tls_private_key: Path | None = None
    """listen_certificate / listen_private_key: what this session shows on its tls/ listen endpoints."""
    credentials: Path | None = None
    """A file of one line ``user:password``: who this session is to the peers it connects to."""
    users: Path | None = None
    """dictionary_file: ``user:password`` lines, the only peers this session admits."""

    def __post_init__(self) -> None:
        for label, path in (("TLS CA certificate", self.tls_ca), ("TLS certificate", self.tls_certificate),
                            ("TLS private key", self.tls_private_key), ("credentials file", self.credentials),
                            ("users file", self.users)):
            if path is not None and not Path(path).is_file():
                raise ValueError(f"{label} {path}: no such file")
        if (self.tls_certificate is None) != (self.tls_private_key is None):
            raise ValueError("a TLS certificate needs its private key and the other way round (--tls-cert with --tls-key)")
        if (self.credentials is None) != (self.users is None):
            # Zenoh authenticates a link only when both ends know user/password: a session with
            # credentials but no users file (or the other way round) cannot link to its like.
            raise ValueError("user/password authentication needs both --credentials (who this session is) "
                             "and --users (whom it admits)")
        if self.credentials is not None and self.users is not None:
            user, _ = read_credentials(self.credentials)
            if user not in _read_users(self.users):
                raise ValueError(f"users file {self.users} does not list {user!r} of {self.credentials}: "
                                 "the sessions of this machine could not admit each other")

    @property
    def can_listen_tls(self) -> bool:
        return self.tls_certificate is not None

    @property
    def can_connect_tls(self) -> bool:
        return self.tls_ca is not None


def read_credentials(path: Path) -> tuple[str, str]:
    """(user, password) from a file of one ``user:password`` line; ValueError in one line."""
    lines = _text(path).splitlines()
    if len(lines) != 1:
        raise ValueError(f"credentials file {path}: expected one line user:password, found {len(lines)} lines")
    return _pair(path, 1, lines[0])


def _read_users(path: Path) -> dict[str, str]:
    """Zenoh's dictionary file: every line ``user:password`` (no blank or comment line)."""
    users = dict(_pair(path, number, line) for number, line in enumerate(_text(path).splitlines(), start=1))
    if not users:
        raise ValueError(f"users file {path}: no user:password line")
    return users


def _text(path: Path) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None


def _pair(path: Path, number: int, line: str) -> tuple[str, str]:
    user, sep, password = line.partition(":")
    if not sep or not user or not password or any(c.isspace() for c in line):
        raise ValueError(f"{path}:{number}: expected user:password (no spaces, no blank or comment line)")
    return user, password


def apply_security(cfg: zenoh.Config, security: Security) -> None:
    """Insert the TLS and user/password settings of security into a Zenoh config."""
    tls = {
        "root_ca_certificate": security.tls_ca,
        "listen_certificate": security.tls_certificate,
        "listen_private_key": security.tls_private_key,
    }
    for key, path in tls.items():
        if path is not None:
            cfg.insert_json5(f"transport/link/tls/{key}", json.dumps(str(Path(path).resolve())))
    if security.credentials is not None:
        user, password = read_credentials(security.credentials)
        cfg.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        cfg.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    if security.users is not None:
        cfg.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(Path(security.users).resolve())))


def endpoint_host(endpoint: str) -> str:
    """The host of ``proto/host:port`` (``[::1]`` -> ``::1``)."""
    address = re.split(r"[?#]", endpoint.split("/", 1)[1], maxsplit=1)[0]
    host = address.rsplit(":", 1)[0] if address.count(":") == 1 or address.startswith("[") else address
    return host.strip("[]")


def is_loopback(endpoint: str) -> bool:
    """Whether an endpoint is reachable from this machine only."""
    host = endpoint_host(endpoint)
    if host in LOOPBACK_HOSTS:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def exposure_warning(listen: tuple[str, ...], security: Security | None) -> str | None:
    """A one-line warning when a session listens beyond loopback without TLS and a users file."""
    exposed = [e for e in listen if not is_loopback(e)]
    if not exposed:
        return None
    if security is not None and security.users is not None and all(e.startswith("tls/") for e in exposed):
        return None
    return (f"listening on {', '.join(exposed)} without TLS and a users file: anyone on that network can read "
            "the frames and steer the wheels (see docs/security.md)")
