"""Every Zenoh key expression of MetalPhoenix, built from a namespace and a robot name.

All keys of one robot live under ``<namespace>/<robot>/``, so two robots (or two simulations)
on the same Zenoh network never see each other's traffic. This module is the only place a key
string is spelled; each topic (``Topic``, the members of ``Topics``) also names the message types
it carries, so that a publisher, a subscriber and a tool agree on them without saying them again.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Final, Generic, TypeVar, Union

from bridge import messages as m

DEFAULT_NAMESPACE = "mp"
DEFAULT_ROBOT = "robot1"
_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")

M = TypeVar("M", bound=m.Message)


@dataclass(frozen=True, kw_only=True)
class Topic(Generic[M]):
    """A named topic of a robot: its key under the robot and the message types it carries
    (one, or the members of a tagged union such as ``AgentCommand``)."""

    name: str
    suffix: str
    """The key under ``<namespace>/<robot>/``."""
    carries: tuple[type[M], ...]

    @property
    def schema(self) -> object:
        """The carried type, or the union of them (what ``messages.decode`` takes)."""
        return self.carries[0] if len(self.carries) == 1 else Union[self.carries]

    def decode(self, payload: bytes) -> M:
        """A payload as one of the carried messages; SchemaError otherwise (messages.decode)."""
        return m.decode_as(payload, self.carries)


class Topics:
    """The robot's named topics."""

    FRAME: Final = Topic(name="frame", suffix="body/frame", carries=(m.Frame,))
    TRUTH: Final = Topic(name="truth", suffix="body/truth", carries=(m.TruthBatch,))
    WHEELS: Final = Topic(name="wheels", suffix="controller/wheels", carries=(m.WheelCommand,))
    DECISION: Final = Topic(name="decision", suffix="controller/decision", carries=(m.Decision,))
    TREE: Final = Topic(name="tree", suffix="controller/tree", carries=(m.TreeSnapshot,))
    MAP: Final = Topic(name="map", suffix="controller/map", carries=(m.CellMapSnapshot,))
    RESULT: Final = Topic(name="result", suffix="controller/result", carries=(m.RunResult,))
    CONTROL: Final[Topic[m.AgentCommand]] = Topic(name="control", suffix="agent/control",
                                                  carries=(m.Start, m.Configure, m.Abort))
    SEVERITY: Final = Topic(name="severity", suffix="agent/severity", carries=(m.LogSeverity,))
    STOP: Final = Topic(name="stop", suffix="launch/stop", carries=(m.Abort,))
    RUN: Final = Topic(name="run", suffix="launch/run", carries=(m.NewRun,))
    DONE: Final = Topic(name="done", suffix="agent/done", carries=(m.RunDone,))
    RUN_LOGS: Final = Topic(name="run_logs", suffix="launch/run_logs", carries=(m.NewRun,))
    """The logger's copy of a NewRun, sent (and its folder seen switched) before ``RUN``."""


TOPICS: dict[str, Topic[Any]] = {t.name: t for t in vars(Topics).values() if isinstance(t, Topic)}
"""Topic name -> topic, every one of ``Topics``."""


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

    def topic(self, topic: Topic[Any] | str) -> str:
        """The key of a topic (or of the topic of TOPICS so named)."""
        return f"{self.root}/{(TOPICS[topic] if isinstance(topic, str) else topic).suffix}"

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
    for topic in TOPICS.values():
        if suffix == topic.suffix:
            return topic.schema
    if suffix.startswith("log/"):
        return m.LogRecord
    if suffix.startswith("heartbeat/"):
        return m.Heartbeat
    return None
