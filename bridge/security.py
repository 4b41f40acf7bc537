"""Zenoh over TLS with user/password authentication, for a real car on a shared network.

By default every MetalPhoenix session listens on loopback only (bridge.session): nothing on the
network can reach it. A car on Wi-Fi must listen beyond loopback, so it listens on a ``tls/``
endpoint with a certificate signed by the lab's own CA, and admits only the users of a dictionary
file; the laptop connects with the CA certificate (so it knows it talks to the car) and its own
user and password. A peer without both can neither read the car's frames nor steer its wheels.
docs/security.md walks through the set-up.

Files, not command-line values, hold the secrets: a command line is visible to every local user.
``check_tls_files`` refuses, in one line naming the option and the file, TLS files Zenoh could not
load and a key that is not its certificate's, before Zenoh sees them (bridge.cli runs it wherever
a command line becomes a Security).
"""

from __future__ import annotations

import base64
import binascii
import ipaddress
import json
import re
import ssl
from dataclasses import dataclass
from pathlib import Path

import zenoh

from bridge.access import read_access

LOOPBACK_HOSTS = frozenset({"localhost", "127.0.0.1", "::1"})
OPTIONS: dict[str, str] = {
    "tls_ca": "--tls-ca",
    "tls_certificate": "--tls-cert",
    "tls_private_key": "--tls-key",
    "credentials": "--credentials",
    "users": "--users",
}
"""Security field -> the command-line option that sets it (what error messages name)."""
_PEM_BLOCK = re.compile(rb"-----BEGIN ([A-Z0-9 ]+)-----(.*?)-----END \1-----", re.DOTALL)
CERTIFICATE_LABELS = frozenset({"CERTIFICATE"})
PRIVATE_KEY_LABELS = frozenset({"PRIVATE KEY", "RSA PRIVATE KEY", "EC PRIVATE KEY"})
"""The PEM blocks Zenoh's TLS link loads: X.509 certificates; PKCS#8, PKCS#1 or SEC1 keys."""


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
    access: Path | None = None
    """A launch's access file (bridge.access): the access control this session applies to what it
    receives."""
    zid: str | None = None
    """The Zenoh id launch drew for this session's role (bridge.access): how the access control
    knows it on the links it dials itself. None: a random one (tools, sessions of the user's own)."""

    def __post_init__(self) -> None:
        for field, option in OPTIONS.items():
            path = getattr(self, field)
            if path is not None and not Path(path).is_file():
                raise ValueError(f"{option} {path}: no such file")
        if self.access is not None:
            read_access(self.access, user=None)  # a bad access file is one line, before Zenoh reads it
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


def _is_der(data: bytes) -> bool:
    """Whether data is exactly one DER SEQUENCE (what a certificate or a key encodes to)."""
    if len(data) < 2 or data[0] != 0x30:
        return False
    size, header = data[1], 2
    if size & 0x80:
        count = size & 0x7F
        if not 1 <= count <= 4 or len(data) < 2 + count:
            return False
        size, header = int.from_bytes(data[2:2 + count], "big"), 2 + count
    return header + size == len(data)


def _pem_labels(option: str, path: Path) -> list[str]:
    """The labels of the PEM blocks of a file; ValueError (one line) if one is not PEM-encoded DER."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"{option} {path}: cannot read: {exc.strerror or exc}") from None
    labels = []
    begun = re.findall(rb"-----BEGIN ([A-Z0-9 ]+)-----", data)
    ended = re.findall(rb"-----END ([A-Z0-9 ]+)-----", data)
    if len(begun) != len(ended):
        label = begun[-1].decode("ascii") if begun else "?"
        raise ValueError(f"{option} {path}: a {label} block without its END line (truncated?)")
    for match in _PEM_BLOCK.finditer(data):
        label = match.group(1).decode("ascii")
        if b"Proc-Type: 4,ENCRYPTED" in match.group(2):  # OpenSSL's legacy encrypted PEM key
            labels.append(f"ENCRYPTED {label}")
            continue
        try:
            der = base64.b64decode(b"".join(match.group(2).split()), validate=True)
        except binascii.Error:
            raise ValueError(f"{option} {path}: the {label} block is not valid base64") from None
        if not _is_der(der):
            raise ValueError(f"{option} {path}: the {label} block does not hold DER data (truncated or corrupt)")
        labels.append(label)
    return labels


def _ssl_reason(exc: ssl.SSLError) -> str:
    """An OpenSSL error in a few words (it names no reason when the DER data does not parse)."""
    return exc.reason.lower().replace("_", " ") if exc.reason else "its DER data does not parse"


_ENCRYPTED = "the key is encrypted; Zenoh needs it unencrypted (keep the file readable by its owner only)"


def _no_password() -> bytes:
    """OpenSSL's password callback: never prompt on the terminal, Zenoh cannot use an encrypted key."""
    raise ValueError(_ENCRYPTED)


def check_tls_files(security: Security | None) -> None:
    """Refuse TLS files Zenoh could not load, and a key that is not its certificate's, before Zenoh
    fails a link with them (a bad CA is only noticed at each connect attempt, which Zenoh retries
    forever without a word; an unused certificate not at all). Runs in milliseconds.
    ValueError names the option, the file and what is wrong, in one line."""
    if security is None:
        return
    for option, path in (("--tls-ca", security.tls_ca), ("--tls-cert", security.tls_certificate)):
        if path is None:
            continue
        if not CERTIFICATE_LABELS & set(_pem_labels(option, path)):
            raise ValueError(f"{option} {path}: not a PEM certificate (no -----BEGIN CERTIFICATE----- block)")
        try:
            ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT).load_verify_locations(cafile=str(path))
        except ssl.SSLError as exc:
            raise ValueError(f"{option} {path}: not a valid X.509 certificate ({_ssl_reason(exc)})") from None
    key, cert = security.tls_private_key, security.tls_certificate
    if key is None:
        return
    labels = set(_pem_labels("--tls-key", key))
    if not PRIVATE_KEY_LABELS & labels:
        if any(label.startswith("ENCRYPTED ") for label in labels):
            raise ValueError(f"--tls-key {key}: {_ENCRYPTED}")
        raise ValueError(f"--tls-key {key}: not a PEM private key (no -----BEGIN PRIVATE KEY----- block)")
    if cert is None:
        return
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.set_ciphers("DEFAULT:@SECLEVEL=0")  # pairing and parsing only: Zenoh's TLS sets the policy
    try:
        context.load_cert_chain(str(cert), str(key), password=_no_password)
    except ssl.SSLError as exc:
        if exc.reason == "KEY_VALUES_MISMATCH":
            raise ValueError(f"--tls-key {key}: not the private key of --tls-cert {cert}") from None
        raise ValueError(f"--tls-key {key}: not a valid private key ({_ssl_reason(exc)})") from None
    except ValueError:
        raise ValueError(f"--tls-key {key}: {_ENCRYPTED}") from None


def apply_security(cfg: zenoh.Config, security: Security) -> None:
    """Insert the TLS, user/password and access-control settings of security into a Zenoh config
    (with user/password, also how authenticating peers dial each other)."""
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
        # Two authenticating peers that learn of each other by gossip dial each other at once,
        # and now and then that pair ends with no working link (eclipse-zenoh/zenoh#2577; 1
        # launch in 8 to 14 here): only the peer of the greater id dials the other.
        cfg.insert_json5("scouting/gossip/autoconnect_strategy",
                         json.dumps({"peer": {"to_router": "always", "to_peer": "greater-zid"}}))
    if security.users is not None:
        cfg.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(Path(security.users).resolve())))
    if security.access is not None:
        cfg.insert_json5("access_control", json.dumps(read_access(security.access, user=None).access_control))
    if security.zid is not None:
        cfg.insert_json5("id", json.dumps(security.zid))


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
