"""Every Zenoh key expression of MetalPhoenix, built from a namespace and a robot name.

All keys of one robot live under ``<namespace>/<robot>/``, so two robots (or two simulations)
on the same Zenoh network never see each other's traffic. This module is the only place a key
string is spelled; each topic also names the one message type it carries.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from bridge import messages as m

DEFAULT_NAMESPACE = "mp"
DEFAULT_ROBOT = "robot1"
_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")

TOPICS: dict[str, tuple[str, type[m.Message] | object]] = {
    "frame": ("body/frame", m.Frame),
    "truth": ("body/truth", m.TruthBatch),
    "wheels": ("controller/wheels", m.WheelCommand),
    "decision": ("controller/decision", m.Decision),
    "tree": ("controller/tree", m.TreeSnapshot),
    "map": ("controller/map", m.CellMapSnapshot),
    "result": ("controller/result", m.RunResult),
    "control": ("agent/control", m.AgentCommand),
    "severity": ("agent/severity", m.LogSeverity),
    "stop": ("launch/stop", m.Abort),
    "run": ("launch/run", m.NewRun),
    "done": ("agent/done", m.RunDone),
}
"""Topic name -> (key suffix under the robot, message type or union)."""


def check_name(kind: str, value: str) -> str:
    """Refuse a namespace/robot/actor name that would not be a single key chunk."""
    if not _NAME.match(value):
        raise ValueError(f"{kind} {value!r} must be letters, digits, '_' or '-' only")
    return value


@dataclass(frozen=True, kw_only=True)
class Keys:
    """The key expressions of one robot."""

    robot: str = DEFAULT_ROBOT
    namespace: str = DEFAULT_NAMESPACE

    def __post_init__(self) -> None:
        check_name("namespace", self.namespace)
        check_name("robot", self.robot)

    @property
    def root(self) -> str:
        """The prefix of every key of this robot."""
        return f"{self.namespace}/{self.robot}"

    @property
    def all(self) -> str:
        """A key expression matching every key of this robot."""
        return f"{self.root}/**"

    def topic(self, name: str) -> str:
        """The key of a topic of TOPICS."""
        return f"{self.root}/{TOPICS[name][0]}"

    def log(self, component: str) -> str:
        """Where a component publishes its log records."""
        return f"{self.root}/log/{check_name('component', component)}"

    @property
    def logs(self) -> str:
        """Every component's log records."""
        return f"{self.root}/log/*"

    def heartbeat(self, actor: str) -> str:
        """Where an actor publishes its heartbeat."""
        return f"{self.root}/heartbeat/{check_name('actor', actor)}"

    @property
    def heartbeats(self) -> str:
        return f"{self.root}/heartbeat/*"

    def alive(self, actor: str) -> str:
        """An actor's liveliness token."""
        return f"{self.root}/alive/{check_name('actor', actor)}"

    @property
    def alive_all(self) -> str:
        return f"{self.root}/alive/*"

    def info(self, actor: str) -> str:
        """An actor's queryable: what it tells about itself (pid, counters)."""
        return f"{self.root}/info/{check_name('actor', actor)}"


def actor_of(key: str) -> str:
    """The last chunk of a per-actor key (alive/heartbeat/log)."""
    return key.rsplit("/", 1)[-1]


def type_for_key(key: str) -> object | None:
    """The message type carried on a key, or None if the key is not one of ours."""
    parts = key.split("/", 2)
    if len(parts) < 3:
        return None
    suffix = parts[2]
    for sfx, typ in TOPICS.values():
        if suffix == sfx:
            return typ
    if suffix.startswith("log/"):
        return m.LogRecord
    if suffix.startswith("heartbeat/"):
        return m.Heartbeat
    return None
