"""Load and validate ``config.conf`` (SPEC §8) and apply command-line overrides.

Every key of the file is described once, in ``SPECS`` (kind and allowed range or choices), and
every command-line option that overrides a key once, in ``OVERRIDES``: launch and the agent add
those options from it and parse them through the same table, so a range is never typed twice.
A bad file or option raises ConfigError with a one-line message naming the file, section, key,
the bad value and what is allowed, e.g. ``config.conf: [ROBOT] speed = 12: out of range 5–10``.
"""

from __future__ import annotations

import argparse
import configparser
import dataclasses
import hashlib
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import msgspec

from actors.controller.strategies import strategies, strategy_class, strategy_names
from bridge.keys import check_name
from bridge.logs import SEVERITIES
from bridge.prologue import choices_help
from bridge.messages import ControllerConfig
from world.dimensions import CORRIDOR_RANGE_M, MIN_WALL_M, junction_distance_m
from world.enums import Compass

if TYPE_CHECKING:
    from world.geometry import World

COMPASS_NAMES: tuple[str, ...] = tuple(c.name for c in Compass)
MAX_WALL_M = 0.20
"""The thickest wall config.conf accepts (the report's documented range starts at MIN_WALL_M)."""

MAX_CONFIG_BYTES = 1024 * 1024
"""The largest config file read: config.conf is 3 KB; a bigger file is refused unread."""

_INT = re.compile(r"[+-]?\d+")
_FLOAT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_ENDPOINT = re.compile(r"[a-z][a-z0-9+\-]*/\S+")
_BY_LETTER = {c.letter: c.name for c in Compass}


class ConfigError(ValueError):
    """A bad configuration file or option; the message is one line naming what is at fault."""


class _Invalid(Exception):
    """Why a value was refused (the caller adds where it came from)."""


Kind = Literal["int", "float", "choice", "onoff", "priority", "file", "text", "name", "endpoints", "strategy", "realism"]


@dataclass(frozen=True, kw_only=True)
class Spec:
    """One key: how to parse it and what is allowed."""

    kind: Kind
    lo: float | None = None
    hi: float | None = None
    fmt: str = "g"
    """How float bounds are written in messages and in config.conf's comments."""
    choices: tuple[str, ...] = ()
    blank: bool = False
    """An empty value is allowed and means none (None)."""

    @property
    def expected(self) -> str:
        """What a value of this key must be, e.g. ``allowed 5–10`` or ``one of on, off``."""
        if self.kind in ("int", "float"):
            return f"allowed {self.range_text}"
        if self.kind in ("choice", "onoff"):
            return f"one of {', '.join(self.choices or ('on', 'off'))}"
        if self.kind == "strategy":
            return f"one of {', '.join(strategy_names())}, or package.module:Class"
        return {
            "priority": f"each of {', '.join(COMPASS_NAMES)} once",
            "file": "a file: absolute, or relative to this config file's folder, the current folder or the project's",
            "text": "a non-empty text",
            "name": "letters, digits, '_' or '-'",
            "endpoints": "comma-separated <protocol>/<address>, or nothing",
            "realism": "a realism profile NAME[,-EFFECT...] (docs/realism.md)",
        }[self.kind]

    @property
    def range_text(self) -> str:
        """The allowed range as messages write it, e.g. ``0.18–0.20``."""
        fmt = "d" if self.kind == "int" else self.fmt
        return f"{self.lo:{fmt}}–{self.hi:{fmt}}"

    def parse(self, text: str, *, base: Path) -> object:
        """The value of text, or _Invalid; a relative path is looked for in base, then in the
        current folder, then in the project's folder (``path_candidates``)."""
        if self.blank and not text:
            return None
        if self.kind in ("int", "float"):
            return self._number(text)
        if self.kind == "choice":
            if text not in self.choices:
                raise _Invalid(f"not one of {', '.join(self.choices)}")
            return text
        if self.kind == "onoff":
            if text not in ("on", "off"):
                raise _Invalid("not one of on, off")
            return text == "on"
        if self.kind == "priority":
            return _priority(text)
        if self.kind == "strategy":
            try:
                strategy_class(text)
            except ValueError as exc:
                raise _Invalid(str(exc)) from None
            return text
        if self.kind == "file":
            if not text:
                raise _Invalid("empty")
            tried = path_candidates(text, base=base)
            found = next((path for path in tried if path.is_file()), None)
            if found is None:
                raise _Invalid(f"no such file (tried {', '.join(map(str, tried))})")
            return found
        if self.kind == "realism":
            from actors.body.realism import parse_realism

            try:
                return parse_realism(text).name
            except ValueError as exc:
                raise _Invalid(str(exc)) from None
        if self.kind == "text":
            if not text:
                raise _Invalid("empty")
            return text
        if self.kind == "name":
            try:
                return check_name("name", text)
            except ValueError:
                raise _Invalid("must be letters, digits, '_' or '-' only") from None
        return _endpoints(text)

    def _number(self, text: str) -> int | float:
        allowed = f"(allowed {self.range_text})"
        if self.kind == "int":
            if not _INT.fullmatch(text):
                raise _Invalid(f"not an integer {allowed}")
            value: int | float = int(text)
        elif _FLOAT.fullmatch(text):
            value = float(text)
        elif text.lower().lstrip("+-") in ("nan", "inf", "infinity"):
            raise _Invalid(f"not a finite number {allowed}")
        else:
            raise _Invalid(f"not a number {allowed}")
        if not math.isfinite(value):
            raise _Invalid(f"not a finite number {allowed}")
        assert self.lo is not None and self.hi is not None
        if not self.lo <= value <= self.hi:
            raise _Invalid(f"out of range {self.range_text}")
        return value


SPECS: dict[tuple[str, str], Spec] = {
    ("ROBOT", "speed"): Spec(kind="float", lo=5, hi=10),
    ("ROBOT", "rot_speed"): Spec(kind="float", lo=2, hi=4),
    ("ROBOT", "safe_dist"): Spec(kind="float", lo=0.18, hi=0.20, fmt=".2f"),
    ("ROBOT", "safe_side_dist"): Spec(kind="float", lo=0.12, hi=0.15, fmt=".2f"),
    ("ROBOT", "max_rot_attempts"): Spec(kind="int", lo=1, hi=100),
    ("ROBOT", "priority_list"): Spec(kind="priority"),
    ("ROBOT", "intelligence"): Spec(kind="choice", choices=("low", "mid", "high")),
    ("ROBOT", "auto_balancing"): Spec(kind="onoff"),
    ("ROBOT", "seed"): Spec(kind="int", lo=0, hi=2**32 - 1),
    ("ROBOT", "strategy"): Spec(kind="strategy"),
    ("MAZE", "maze_number"): Spec(kind="int", lo=0, hi=9999, blank=True),
    ("MAZE", "file"): Spec(kind="file"),
    ("MAZE", "corridor_m"): Spec(kind="float", lo=CORRIDOR_RANGE_M[0], hi=CORRIDOR_RANGE_M[1], fmt=".2f"),
    ("MAZE", "wall_m"): Spec(kind="float", lo=MIN_WALL_M, hi=MAX_WALL_M, fmt=".2f"),
    ("MAZE", "realism"): Spec(kind="realism"),
    ("UTILITY", "log_folder"): Spec(kind="text"),
    ("UTILITY", "ext"): Spec(kind="name"),
    ("UTILITY", "severity"): Spec(kind="choice", choices=SEVERITIES),
    ("ZENOH", "mode"): Spec(kind="choice", choices=("peer", "client", "router")),
    ("ZENOH", "connect"): Spec(kind="endpoints"),
    ("ZENOH", "listen"): Spec(kind="endpoints"),
    ("ZENOH", "namespace"): Spec(kind="name"),
}
"""Every key of config.conf, in file order: the single table of kinds, ranges and choices.

The [ROBOT] keys are the field names of bridge.messages.ControllerConfig.
"""

SECTIONS: tuple[str, ...] = tuple(dict.fromkeys(section for section, _ in SPECS))

FIELDS: dict[tuple[str, str], str] = {
    ("MAZE", "maze_number"): "maze_number",
    ("MAZE", "file"): "maze_file",
    ("MAZE", "corridor_m"): "corridor_m",
    ("MAZE", "wall_m"): "wall_m",
    ("MAZE", "realism"): "realism",
    ("UTILITY", "log_folder"): "log_folder",
    ("UTILITY", "ext"): "log_ext",
    ("UTILITY", "severity"): "severity",
    ("ZENOH", "mode"): "zenoh_mode",
    ("ZENOH", "connect"): "zenoh_connect",
    ("ZENOH", "listen"): "zenoh_listen",
    ("ZENOH", "namespace"): "namespace",
}
"""Key -> the AppConfig field that holds it; a [ROBOT] key is the ControllerConfig field of its name."""


@dataclass(frozen=True, kw_only=True)
class Override:
    """A command-line option that overrides one key of the file, parsed as the file's value is."""

    section: str
    key: str
    help: str
    metavar: str | None = None
    described: Callable[[], Mapping[str, str]] | None = None
    """Choice -> its description, for --help (a registry's choices describe themselves)."""

    @property
    def spec(self) -> Spec:
        return SPECS[self.section, self.key]


OVERRIDES: dict[str, Override] = {
    "priority": Override(section="ROBOT", key="priority_list", help="priority list: SWEN or SOUTH,WEST,EAST,NORTH"),
    "speed": Override(section="ROBOT", key="speed", help="wheel speed, rad/s"),
    "intelligence": Override(section="ROBOT", key="intelligence", help="intelligence"),
    "seed": Override(section="ROBOT", key="seed", help="seed of intelligence mid and of the simulated sensor noise"),
    "strategy": Override(section="ROBOT", key="strategy", metavar="NAME|MODULE:CLASS",
                         help="exploration strategy: a registered one, or package.module:Class of your own on "
                              "PYTHONPATH (docs/strategies.md)",
                         described=lambda: {name: way.description for name, way in strategies().items()}),
    "maze": Override(section="MAZE", key="file", help="maze file in the micromouse text format", metavar="FILE"),
    "realism": Override(section="MAZE", key="realism", metavar="PROFILE",
                        help="the simulated car's imperfections: ideal, car, or car,-EFFECT... (docs/realism.md)"),
    "severity": Override(section="UTILITY", key="severity", help="log severity"),
}
"""Command-line option (without ``--``) -> the key it overrides: the one list of the options that
launch and the agent take. (Launch's Zenoh options, bridge.cli's, override the [ZENOH] keys.)"""


@dataclass(frozen=True, kw_only=True)
class AppConfig:
    """A validated configuration: the controller's parameters plus the agent's own."""

    robot: ControllerConfig
    maze_number: int | None
    """None (an empty value): the results are named after the maze file."""
    maze_file: Path
    """Absolute; in the file, relative to the config file's folder, else the current folder, else
    the project's (``path_candidates``)."""
    corridor_m: float
    wall_m: float
    realism: str = "ideal"
    """The simulated body's realism profile (actors.body.realism), as written."""
    log_folder: str
    """Relative to the run folder."""
    log_ext: str
    severity: str
    zenoh_mode: str
    """The Zenoh mode of the actors launch starts (its hub is a router)."""
    zenoh_connect: list[str]
    """Where launch's hub and actors connect besides the hub (empty: nowhere)."""
    zenoh_listen: list[str]
    """Where launch's hub listens (empty: the first free port from bridge.session.DEFAULT_HUB)."""
    namespace: str
    source: Path
    """The config file this was loaded from (absolute), for hot reload."""


SHIPPED_CONFIG = Path(__file__).resolve().parents[2] / "config.conf"
"""The shipped config.conf: a config file's missing keys take their values from it (its own
relative paths from its folder, the project's)."""


def path_candidates(text: str, *, base: Path) -> list[Path]:
    """Where a file named in a config or an option is looked for, in order: itself if absolute;
    else in base (the folder of the config file that names it, or the current folder for an
    option), the current folder, then the project's folder (beside the shipped config.conf)."""
    if Path(text).is_absolute():
        return [Path(text)]
    bases = (base, Path.cwd(), SHIPPED_CONFIG.parent)
    return list(dict.fromkeys((folder / text).resolve() for folder in bases))


def parse_priority(text: str) -> list[str]:
    """Compass names of a priority list: ``SWEN``, ``S,W,E,N`` or ``SOUTH, WEST, EAST, NORTH``."""
    try:
        return _priority(text)
    except _Invalid as exc:
        raise ConfigError(f"priority list {text!r}: {exc}") from None


def load_config(path: Path) -> AppConfig:
    """Read and validate a config file; ConfigError (one line) on any fault. A key (or a whole
    section) the file does not hold takes the shipped config.conf's value (SHIPPED_CONFIG), so
    a file need hold only what it changes."""
    path = Path(path)
    parser = _read(path)
    unknown = [s for s in parser.sections() if s not in SECTIONS]
    if parser.defaults():
        unknown.insert(0, parser.default_section)
    if unknown:
        raise ConfigError(f"{path}: [{unknown[0]}]: unknown section (expected {', '.join(SECTIONS)})")
    shipped = None if not SHIPPED_CONFIG.is_file() or path.resolve() == SHIPPED_CONFIG else SHIPPED_CONFIG
    defaults = _read(shipped) if shipped is not None else None
    values: dict[tuple[str, str], Any] = {}
    for section in SECTIONS:
        known = [key for s, key in SPECS if s == section]
        if parser.has_section(section):
            for key in parser.options(section):
                if key not in known:
                    raise ConfigError(
                        f"{path}: [{section}] {key}: unknown key (expected {', '.join(known)})"
                    )
        elif defaults is None:
            raise ConfigError(f"{path}: [{section}]: missing")
        for key in known:
            source, where = parser, path
            if not parser.has_option(section, key):
                if defaults is None or not defaults.has_option(section, key):
                    raise ConfigError(f"{where}: [{section}] {key}: missing ({SPECS[section, key].expected})")
                source, where = defaults, SHIPPED_CONFIG
            text = source.get(section, key).strip()
            try:
                values[section, key] = SPECS[section, key].parse(text, base=where.parent)
            except _Invalid as exc:
                raise ConfigError(f"{where}: [{section}] {key} = {text}: {exc}") from None
    return _build(values, source=path.resolve())


def add_override_args(parser: argparse.ArgumentParser) -> None:
    """One option per entry of OVERRIDES, as text (apply_overrides parses it as the file's value);
    a key of choices offers them, so that --help lists them."""
    for option, override in OVERRIDES.items():
        spec = override.spec
        allowed = f", {spec.range_text}" if spec.kind in ("int", "float") else ""
        if override.described is not None:
            allowed = ": " + choices_help(override.described())
        parser.add_argument(f"--{option}", default=None, choices=spec.choices or None, metavar=override.metavar,
                            help=f"{override.help}{allowed} (default: [{override.section}] {override.key} "
                                 "of the config file)")


def given_overrides(args: argparse.Namespace) -> dict[str, str]:
    """The override options given on a command line parsed with add_override_args: option -> text."""
    return {option: str(value) for option in OVERRIDES if (value := getattr(args, option)) is not None}


def override_argv(cfg: AppConfig) -> list[str]:
    """Every override option with cfg's value, as a command line: another process that loads
    the same file and applies these has the same configuration (launch -> agent)."""
    argv: list[str] = []
    for option, override in OVERRIDES.items():
        value = value_of(cfg, override.section, override.key)
        argv += [f"--{option}", ", ".join(value) if isinstance(value, list) else str(value)]
    return argv


def apply_overrides(cfg: AppConfig, /, **options: object) -> AppConfig:
    """cfg with the command-line options that were given (option name of OVERRIDES -> its value,
    None: not given); same parsing and ranges as the file.

    A relative ``maze`` path is taken from the current directory; another maze than the file's
    leaves the maze number empty (results named after the maze file). Pass the option text as typed
    so that an error quotes it, e.g. ``--speed 12: out of range 5–10``.
    """
    unknown = sorted(set(options) - set(OVERRIDES))
    if unknown:
        raise TypeError(f"apply_overrides: no option {unknown[0]!r} (known: {', '.join(OVERRIDES)})")
    changes: dict[tuple[str, str], object] = {}
    for option, raw in options.items():
        if raw is None:
            continue
        override = OVERRIDES[option]
        text = str(raw).strip()
        try:
            changes[override.section, override.key] = override.spec.parse(text, base=Path.cwd())
        except _Invalid as exc:
            raise ConfigError(f"--{option} {text}: {exc}") from None
    if changes.get(("MAZE", "file"), cfg.maze_file) != cfg.maze_file:
        changes["MAZE", "maze_number"] = None  # the file's number is its own maze's: name the results after the new one
    return _replace(cfg, changes)


def value_of(cfg: AppConfig, section: str, key: str) -> object:
    """The value of a key of the file in cfg."""
    return getattr(cfg.robot, key) if section == "ROBOT" else getattr(cfg, FIELDS[section, key])


def config_values(cfg: AppConfig) -> dict[str, dict[str, str]]:
    """Every key of cfg as the text a config file holds (section -> key -> value): written out
    as a file, it loads back to cfg (the maze file absolute)."""
    values: dict[str, dict[str, str]] = {}
    for section, key in SPECS:
        value = value_of(cfg, section, key)
        if isinstance(value, bool):
            text = "on" if value else "off"
        elif isinstance(value, list):
            text = ", ".join(map(str, value))
        else:
            text = str(value)
        values.setdefault(section, {})[key] = text
    return values


def config_text(values: Mapping[str, Mapping[str, str]]) -> str:
    """A config file of these values (``config_values``), one section after another."""
    return "".join(f"[{section}]\n" + "".join(f"{key} = {text}\n" for key, text in keys.items()) + "\n"
                   for section, keys in values.items())


def for_maze(robot: ControllerConfig, world: World) -> ControllerConfig:
    """The controller's configuration with what the maze and its world say: start cell, goal (G)
    cells, size (the longest straight), and the geometry the run drives in: junction distance and
    cell pitch (the cell-map strategies localise on that grid)."""
    maze = world.maze
    return msgspec.structs.replace(robot, start_cell=maze.start, goal_cells=sorted(maze.goal_cells),
                                   junction_distance_m=world.junction_distance_m, cell_pitch_m=world.pitch_m,
                                   maze_cells=(maze.width, maze.height))


def config_digest(path: Path) -> str:
    """SHA-256 of the file's bytes, to notice a change (hot reload)."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None


def _read(path: Path) -> configparser.ConfigParser:
    try:
        with path.open("rb") as f:
            data = f.read(MAX_CONFIG_BYTES + 1)  # a device or a FIFO that never ends is not read to its end
        if len(data) > MAX_CONFIG_BYTES:
            raise ConfigError(f"{path}: larger than {MAX_CONFIG_BYTES} bytes, not a config file (allowed at most 1 MiB)")
        text = data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")  # as read_text() reads
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text") from None
    parser = configparser.ConfigParser(interpolation=None, inline_comment_prefixes=("#", ";"))
    try:
        parser.read_string(text, source=str(path))
    except configparser.MissingSectionHeaderError as exc:
        line = text.splitlines()[exc.lineno - 1].strip()
        raise ConfigError(f"{path}: line {exc.lineno}: {line!r} before any [SECTION] header") from None
    except configparser.ParsingError as exc:
        lineno = exc.errors[0][0]
        line = text.splitlines()[lineno - 1].strip()
        raise ConfigError(f"{path}: line {lineno}: {line!r} is not 'key = value'") from None
    except configparser.DuplicateSectionError as exc:
        raise ConfigError(f"{path}: line {exc.lineno}: [{exc.section}]: duplicate section") from None
    except configparser.DuplicateOptionError as exc:
        raise ConfigError(
            f"{path}: line {exc.lineno}: [{exc.section}] {exc.option}: duplicate key"
        ) from None
    except configparser.Error as exc:
        raise ConfigError(f"{path}: {str(exc).splitlines()[0]}") from None
    return parser


def _build(values: dict[tuple[str, str], Any], *, source: Path) -> AppConfig:
    robot = ControllerConfig(
        **{key: value for (section, key), value in values.items() if section == "ROBOT"},
        junction_distance_m=junction_distance_m(corridor_m=values["MAZE", "corridor_m"]),
    )
    return AppConfig(robot=robot, **{FIELDS[key]: value for key, value in values.items() if key in FIELDS},
                     source=source)


def _replace(cfg: AppConfig, changes: Mapping[tuple[str, str], object]) -> AppConfig:
    """cfg with these keys of the file set to these (parsed) values."""
    robot = msgspec.structs.replace(cfg.robot, **{key: v for (section, key), v in changes.items() if section == "ROBOT"})
    fields = {FIELDS[key]: value for key, value in changes.items() if key in FIELDS}
    return dataclasses.replace(cfg, robot=robot, **fields)  # type: ignore[arg-type]  # SPECS parsed each to its field's type


def _priority(text: str) -> list[str]:
    tokens = [t for t in re.split(r"[\s,]+", text.strip().upper()) if t]
    if len(tokens) == 1 and set(tokens[0]) <= set(_BY_LETTER):
        tokens = list(tokens[0])  # one word of letters, e.g. SWEN
    names = []
    for token in tokens:
        name = _BY_LETTER.get(token, token)
        if name not in COMPASS_NAMES:
            raise _Invalid(
                f"unknown direction {token!r} (use {', '.join(COMPASS_NAMES)} or N, S, E, W)"
            )
        names.append(name)
    if sorted(names) != sorted(COMPASS_NAMES):
        raise _Invalid(f"must name each of {', '.join(COMPASS_NAMES)} exactly once")
    return names


def _endpoints(text: str) -> list[str]:
    if not text:
        return []
    items = [item.strip() for item in text.split(",")]
    for item in items:
        if not _ENDPOINT.fullmatch(item):
            raise _Invalid(f"endpoint {item!r} is not <protocol>/<address>, e.g. tcp/127.0.0.1:7447")
    return items
