"""Per-launch credentials and least-privilege access control: a launch is closed by default.

At start, launch makes a folder of its own (0700, inside the launch registry, bridge.launches)
holding a random password for each role (``ROLES``), the Zenoh users dictionary of them all and
one credentials file per role (all 0600), and an access file: the Zenoh ``access_control`` of the
run and the Zenoh id of each actor role. Every session of the run (the hub, each actor, the tools
that attach to it) authenticates with its role's file, and applies the access control to what it
receives (ingress), so a rule holds on the direct links between actors too, not only on the hub.

What each role may send is derived from bridge.keys (``PUTS``, ``ACTOR_ROLES``): nobody spells a
key here. Everyone admitted may subscribe and query (read); a role may put only its own topics,
its own log, heartbeat and liveliness token, and answer queries on its own info key.

Zenoh's user/password authentication tells only the listening end of a link who dialled it. On
a link an actor dialled itself (to the hub, or to a peer it heard of), the rules name the other
end by its Zenoh id, which launch sets for each actor role and keeps in the access file.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bridge.keys import Keys

ACTOR_ROLES = ("logger", "body", "controller", "agent", "foxglove")
"""Roles that are actors: each has its own log, heartbeat, liveliness token and info key."""
ROLES = ("launch", *ACTOR_ROLES, "tools", "control")
"""Every user of a launch: its hub, its actors, the read-only tools, a tool that may control."""
PUTS: dict[str, tuple[str, ...]] = {
    "body": ("frame", "truth"),
    "controller": ("wheels", "decision", "tree", "map", "result"),
    "agent": ("control", "severity", "done"),
    "launch": ("stop", "run", "run_logs"),
    "logger": ("stop",),  # a log file that cannot be written stops the run
    "control": ("control",),
}
"""Role -> the topics of bridge.keys.TOPICS it may publish."""
READS = ("declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query")
"""What every admitted session may do: read anything, ask anything."""
ALL_MESSAGES = ("put", "delete", "query", "reply", "declare_subscriber", "declare_queryable",
                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query")
LINK_PROTOCOLS = ("tcp", "tls")
"""The links MetalPhoenix sessions use; any other kind of link is refused everything."""
RELAY = "launch"
"""The hub's role: a router that checks every user on its own links, so what it forwards passed."""

ENV_CREDENTIALS = "MP_CREDENTIALS"
ENV_USERS = "MP_USERS"
ENV_ACCESS = "MP_ACCESS"
ENV_ZID = "MP_ZID"
"""The environment variables naming an actor's credentials, users and access files, and giving
the Zenoh id launch drew for it."""
USERS_FILE = "users.txt"
ACCESS_FILE = "access.json"


def credentials_file(folder: Path, role: str) -> Path:
    """The credentials file of a role in a launch's folder."""
    return folder / f"{role}.txt"


def _rules_of(role: str, keys: Keys) -> list[dict[str, Any]]:
    """The ingress allow rules of one role (without the reads everyone has)."""
    puts = [keys.topic(topic) for topic in PUTS.get(role, ())]
    rules: list[dict[str, Any]] = []
    if role in ACTOR_ROLES:
        puts += [keys.log(role), keys.heartbeat(role)]
        rules += [
            {"id": f"{role} token", "messages": ["liveliness_token"], "key_exprs": [keys.alive(role)]},
            {"id": f"{role} info", "messages": ["declare_queryable", "reply"], "key_exprs": [keys.info(role)]},
        ]
    if puts:
        rules.insert(0, {"id": f"{role} puts", "messages": ["put"], "key_exprs": puts})
    return [{**rule, "permission": "allow", "flows": ["ingress"]} for rule in rules]


def access_control(keys: Keys, zids: Mapping[str, str]) -> dict[str, Any]:
    """The Zenoh ``access_control`` of a launch: default deny; everyone reads and sends on; each
    role may put what PUTS and its actor keys give it; the hub relays what every role may send.

    zids: role -> Zenoh id, for the roles whose sessions launch starts (their links they dial)."""
    rules: list[dict[str, Any]] = [
        {"id": "read", "permission": "allow", "flows": ["ingress"], "messages": list(READS), "key_exprs": ["**"]},
        # Default deny filters what a session sends too: sending is not what this guards.
        {"id": "send", "permission": "allow", "flows": ["egress"], "messages": list(ALL_MESSAGES),
         "key_exprs": ["**", "@/**"]},
    ]
    subjects: list[dict[str, Any]] = [{"id": "any link", "link_protocols": list(LINK_PROTOCOLS)}]
    policies: list[dict[str, Any]] = [{"id": "everyone", "rules": ["read", "send"], "subjects": ["any link"]}]
    by_role = {role: _rules_of(role, keys) for role in ROLES}
    every = [rule["id"] for rules_of in by_role.values() for rule in rules_of]
    for role in ROLES:
        rules += by_role[role]
        names = [f"{role} user"]
        subjects.append({"id": f"{role} user", "usernames": [role]})
        if role in zids:
            subjects.append({"id": f"{role} zid", "zids": [zids[role]]})
            names.append(f"{role} zid")
        own = every if role == RELAY else [rule["id"] for rule in by_role[role]]
        if own:
            policies.append({"id": role, "rules": own, "subjects": names})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def new_zid() -> str:
    """A random Zenoh identifier of 16 bytes in hex, never starting with a 0 (which Zenoh refuses)."""
    while True:
        zid = secrets.token_hex(16)
        if not zid.startswith("0"):
            return zid


@dataclass(frozen=True, kw_only=True)
class LaunchSecrets:
    """The folder of one launch's credentials, users dictionary and access file."""

    folder: Path

    @property
    def users(self) -> Path:
        return self.folder / USERS_FILE

    @property
    def access(self) -> Path:
        return self.folder / ACCESS_FILE

    def credentials(self, role: str) -> Path:
        return credentials_file(self.folder, role)

    def zid(self, role: str) -> str | None:
        """The Zenoh id launch drew for a role of its own (None: tools, control)."""
        return read_access(self.access, user=role).zid

    def environ(self, role: str) -> dict[str, str]:
        """The environment that hands an actor its files and id (never a password on a command line)."""
        env = {ENV_CREDENTIALS: str(self.credentials(role)), ENV_USERS: str(self.users), ENV_ACCESS: str(self.access)}
        zid = self.zid(role)
        return env if zid is None else {**env, ENV_ZID: zid}

    def remove(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as stream:
        stream.write(text)


def make_secrets(*, parent: Path | None, keys: Keys) -> LaunchSecrets:
    """Make a launch's folder (0700) in parent (else the system's temporary folder) with a random
    password per role, the users dictionary, one credentials file per role and the access file
    (each 0600). OSError: the folder or a file cannot be made."""
    folder = Path(tempfile.mkdtemp(prefix="launch-", suffix=".secrets", dir=parent))
    os.chmod(folder, 0o700)
    made = LaunchSecrets(folder=folder)
    try:
        passwords = {role: secrets.token_urlsafe(24).replace("-", "A").replace("_", "B") for role in ROLES}
        _write_private(made.users, "\n".join(f"{role}:{password}" for role, password in passwords.items()) + "\n")
        for role, password in passwords.items():
            _write_private(made.credentials(role), f"{role}:{password}\n")
        zids = {role: new_zid() for role in ROLES if role not in ("tools", "control")}
        access = {"zids": zids, "access_control": access_control(keys, zids)}
        _write_private(made.access, json.dumps(access, indent=1))
    except BaseException:
        made.remove()
        raise
    return made


@dataclass(frozen=True, kw_only=True)
class Access:
    """What a session takes from an access file: its Zenoh id (if its role has one) and the
    access control it applies to what it receives."""

    zid: str | None
    access_control: dict[str, Any]


def read_access(path: Path, *, user: str | None) -> Access:
    """The access file of a launch for a session of user; ValueError in one line."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        zids, acl = data["zids"], data["access_control"]
        if not isinstance(zids, dict) or not isinstance(acl, dict):
            raise TypeError("zids and access_control must be objects")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read access file {path}: {exc}") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"access file {path}: not a MetalPhoenix access file ({exc})") from None
    zid = zids.get(user) if user is not None else None
    return Access(zid=str(zid) if zid is not None else None, access_control=acl)


def peer_body_access(keys: Keys) -> dict[str, Any]:
    """The access control of a body started alone with the user's own users file (the car on
    Wi-Fi): its peers, all of one user, may put what the other roles may, never the body's own
    topics, log, heartbeat, token or info replies."""
    others = [role for role in ROLES if role != "body"]
    rules = [rule for role in others for rule in _rules_of(role, keys)]
    return {"enabled": True, "default_permission": "deny",
            "rules": [*access_control(keys, {})["rules"][:2], *rules],
            "subjects": [{"id": "any link", "link_protocols": list(LINK_PROTOCOLS)}],
            "policies": [{"id": "everyone", "rules": ["read", "send"], "subjects": ["any link"]},
                         {"id": "peers", "rules": [rule["id"] for rule in rules], "subjects": ["any link"]}]}


def write_access_file(access: dict[str, Any], *, zids: Mapping[str, str] | None = None) -> Path:
    """An access file of access control (0600, in the system's temporary folder, removed at exit)."""
    import atexit

    fd, name = tempfile.mkstemp(prefix="metalphoenix-access-", suffix=".json")
    with os.fdopen(fd, "w", encoding="utf-8") as stream:
        json.dump({"zids": dict(zids or {}), "access_control": access}, stream)
    path = Path(name)
    atexit.register(path.unlink, missing_ok=True)
    return path
