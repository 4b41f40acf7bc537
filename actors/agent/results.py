"""A run's results on disk: ``run.json`` and the original's ``data_analysis.conf`` (SPEC §6).

Everything is written by names (``SOUTH``, ``ROTATE``), never as enum reprs, and atomically
(a temporary file then ``os.replace``), so that a crash never leaves half a file behind.
``RunRecord`` is run.json's schema: the agent or launch writes it, launch, the store and the
benchmarks read it back typed. ``ResultWrites`` writes a run's files so that a failing disk
costs one line a file.
"""

from __future__ import annotations

import configparser
import contextlib
import io
import json
import logging
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TypeVar

import msgspec

from actors.agent.config import AppConfig, config_values, parse_priority
from bridge.messages import CommandPair, RunResult


class RunRecord(msgspec.Struct, frozen=True, kw_only=True):
    """run.json: one run's results, its keys in this order; a metric that was not measured
    (no ground truth, no path) is null."""

    solved: bool
    failure: str | None
    """Why the run failed (None: solved)."""
    maze: str
    body: str
    priority_list: list[str]
    intelligence: str
    seed: int
    speed: float
    number_of_nodes: int
    number_of_dead_end: int
    tree_dict: dict[str, dict[str, str]]
    """The report's build_tree_dict format."""
    trajectory: list[str]
    performed_com_actions: list[CommandPair]
    """Every [command, action] performed, consecutive duplicates dropped."""
    sim_time_s: float | None
    """Robot time."""
    wall_time_s: float | None
    distance_m: float | None
    shortest_path_m: float | None
    rotations: int
    balance_events: int
    collisions: int
    strategy: str
    cell_map: dict[str, list[list[int | str]]] | None
    """The cell-map strategies' sensed map (CellMap.to_dict); null for the tree strategy."""
    realism: str = "ideal"
    """The simulated body's realism profile (its draws come from ``seed``)."""
    search_time_s: float | None = None
    search_distance_m: float | None = None
    """Contest scoring: the search is the run until its speed run began (the whole run without one)."""
    speed_run_time_s: float | None = None
    speed_run_distance_m: float | None = None
    """The speed run, from its first decision to the end; null for a run without one."""
    maze_file: str | None = None
    """The maze file's absolute path (this and the keys below: null in a record of an older run)."""
    maze_sha256: str | None = None
    """sha256 (hex) of the maze file's bytes when the run started."""
    config: dict[str, dict[str, str]] | None = None
    """The effective configuration, file and options together: section -> key -> value, what the
    run folder's config.conf holds (``launch.py --config <run>/config.conf`` runs it again)."""
    software_version: str | None = None
    """The installed metalphoenix package's version."""
    git_revision: str | None = None
    """The project's git commit, ``-dirty`` when tracked files differ from it (null: not a git checkout)."""
    command_line: str | None = None
    """The command line that started the run."""


class Provenance(msgspec.Struct, frozen=True, kw_only=True):
    """Where a run came from: the trailing keys of run.json (``run_provenance``)."""

    maze_file: str
    maze_sha256: str | None
    config: dict[str, dict[str, str]]
    software_version: str | None
    git_revision: str | None
    command_line: str | None


PROJECT = Path(__file__).resolve().parents[2]


def run_provenance(config: AppConfig, *, command_line: str | None) -> Provenance:
    """The provenance of a run of config, taken now (call it when the run starts)."""
    import hashlib
    from importlib import metadata

    try:
        digest: str | None = hashlib.sha256(config.maze_file.read_bytes()).hexdigest()
    except OSError:
        digest = None
    try:
        version: str | None = metadata.version("metalphoenix")
    except metadata.PackageNotFoundError:
        version = None
    return Provenance(maze_file=str(config.maze_file), maze_sha256=digest, config=config_values(config),
                      software_version=version, git_revision=git_revision(PROJECT), command_line=command_line)


def git_revision(folder: Path) -> str | None:
    """The commit checked out in folder, ``-dirty`` if tracked files changed; None without git."""
    import subprocess

    if not (folder / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(folder), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        changed = subprocess.run(["git", "-C", str(folder), "status", "--porcelain", "--untracked-files=no"],
                                 capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{head}-dirty" if changed else head


RUN_KEYS: tuple[str, ...] = RunRecord.__struct_fields__
"""The keys of run.json, in order."""

DATA_ANALYSIS_KEYS: tuple[str, ...] = (
    "maze_solved",
    "execution_time_sec",
    "speed",
    "rotation_speed",
    "safe_distance",
    "safe_side_distance",
    "max_rotations_attempts",
    "intelligence",
    "auto_balancing",
    "priority_list",
    "number_of_nodes",
    "number_of_dead_end",
    "tree_dict",
    "trajectory",
    "performed_commands",
    "performed_com_actions",
)
"""The original's keys of one data_analysis.conf section, in order."""


def section_name(
    *, maze_number: int | None, priority_list: list[str], intelligence: str, existing_sections: Iterable[str],
    maze: str = "",
) -> str:
    """``Maze_<n>_<initials>_<k>`` (``_RANDOM`` for mid), k the first index not yet used; without
    a maze number, the maze file's name stands for ``Maze_<n>`` (``loops_16x16_k20_s3_NEWS_0``)."""
    tag = "RANDOM" if intelligence == "mid" else "".join(name[0] for name in priority_list)
    head = f"Maze_{maze_number}" if maze_number is not None else Path(maze).stem
    taken = set(existing_sections)
    k = 0
    while f"{head}_{tag}_{k}" in taken:
        k += 1
    return f"{head}_{tag}_{k}"


def build_run_record(
    *,
    result: RunResult,
    config: AppConfig,
    maze_name: str,
    body: str,
    wall_time_s: float,
    distance_m: float,
    shortest_path_m: float,
    collisions: int,
    failure_override: str | None = None,
    provenance: Provenance | None = None,
    speed_run_from: tuple[float, float] | None = None,
) -> RunRecord:
    """run.json's content from the controller's result.

    failure_override marks the run failed with that reason whatever the controller said (e.g.
    the agent aborted it). speed_run_from is (robot time s, distance m) where the speed run
    began, None without one. A non-finite metric (e.g. no path known) is written as null.
    """
    failed = failure_override is not None
    search = speed_run_from or (result.t_s, distance_m)
    speed_run = None if speed_run_from is None else (result.t_s - search[0], distance_m - search[1])
    return RunRecord(
        solved=result.solved and not failed,
        failure=failure_override if failed else result.failure,
        maze=maze_name,
        body=body,
        priority_list=list(config.robot.priority_list),
        intelligence=config.robot.intelligence,
        seed=config.robot.seed,
        speed=config.robot.speed,
        number_of_nodes=result.number_of_nodes,
        number_of_dead_end=result.number_of_dead_end,
        tree_dict={node: dict(children) for node, children in result.tree_dict.items()},
        trajectory=list(result.trajectory),
        performed_com_actions=list(result.performed_com_actions),
        sim_time_s=_finite(result.t_s),
        wall_time_s=_finite(wall_time_s),
        distance_m=_finite(distance_m),
        shortest_path_m=_finite(shortest_path_m),
        rotations=result.rotations,
        balance_events=result.balance_events,
        collisions=collisions,
        strategy=config.robot.strategy,
        cell_map=result.cell_map,
        **(msgspec.structs.asdict(provenance) if provenance is not None else {}),
        search_time_s=_finite(search[0]),
        search_distance_m=_finite(search[1]),
        speed_run_time_s=None if speed_run is None else _finite(speed_run[0]),
        speed_run_distance_m=None if speed_run is None else _finite(speed_run[1]),
        realism=config.realism,
    )


def build_failure_record(
    *,
    reason: str,
    config: AppConfig,
    maze_name: str,
    body: str,
    sim_time_s: float,
    wall_time_s: float,
    distance_m: float,
    shortest_path_m: float,
    collisions: int,
) -> RunRecord:
    """run.json's content for a run that ended without a controller result (e.g. a dead actor)."""
    empty = RunResult(
        solved=False,
        failure=reason,
        t_s=sim_time_s,
        number_of_nodes=0,
        number_of_dead_end=0,
        tree_dict={},
        trajectory=[],
        performed_com_actions=[],
        rotations=0,
        balance_events=0,
        cycles=0,
    )
    return build_run_record(
        result=empty,
        config=config,
        maze_name=maze_name,
        body=body,
        wall_time_s=wall_time_s,
        distance_m=distance_m,
        shortest_path_m=shortest_path_m,
        collisions=collisions,
    )


def data_analysis_values(*, record: RunRecord, config: AppConfig) -> dict[str, str]:
    """One data_analysis.conf section (DATA_ANALYSIS_KEYS) from a run record, as INI text.

    Lists of names are comma-separated (``SOUTH, WEST, EAST, NORTH``); tree_dict and
    performed_com_actions are JSON. execution_time_sec is robot time, comparable with the
    original's simulated seconds.
    """
    pairs = record.performed_com_actions
    commands = [command for i, (command, _) in enumerate(pairs) if i == 0 or pairs[i - 1][0] != command]
    robot = config.robot
    return {
        "maze_solved": str(record.solved),
        "execution_time_sec": str(record.sim_time_s),
        "speed": str(record.speed),
        "rotation_speed": str(robot.rot_speed),
        "safe_distance": str(robot.safe_dist),
        "safe_side_distance": str(robot.safe_side_dist),
        "max_rotations_attempts": str(robot.max_rot_attempts),
        "intelligence": record.intelligence,
        "auto_balancing": "on" if robot.auto_balancing else "off",
        "priority_list": ", ".join(record.priority_list),
        "number_of_nodes": str(record.number_of_nodes),
        "number_of_dead_end": str(record.number_of_dead_end),
        "tree_dict": json.dumps(record.tree_dict),
        "trajectory": ", ".join(record.trajectory),
        "performed_commands": ", ".join(commands),
        "performed_com_actions": json.dumps([list(pair) for pair in pairs]),
    }


def write_run_json(path: Path, record: RunRecord) -> None:
    """Write a run record as indented JSON (keys in RUN_KEYS order), atomically."""
    _write_atomic(Path(path), json.dumps(msgspec.to_builtins(record), indent=2, allow_nan=False) + "\n")


def read_run_json(path: Path) -> RunRecord:
    """The run record of a run.json; ValueError naming the file and what is wrong, in one line
    (OSError if it cannot be read)."""
    path = Path(path)
    try:
        return msgspec.json.decode(path.read_bytes(), type=RunRecord)
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise ValueError(f"{path}: not a run record: {exc}") from None


def append_data_analysis(path: Path, *, maze_number: int | None, section_values: Mapping[str, str],
                         maze: str = "") -> str:
    """Append one run's section to data_analysis.conf (created if absent); return its name.

    The section is named from maze_number (else the maze file's name) and the values'
    priority_list and intelligence.
    The existing content is kept byte for byte; the file is replaced atomically.
    """
    path = Path(path)
    existing = path.read_text(encoding="utf-8") if path.exists() else ""
    parser = configparser.ConfigParser(interpolation=None)
    try:
        parser.read_string(existing, source=str(path))
    except configparser.Error as exc:
        raise ValueError(f"{path}: not an INI file: {str(exc).splitlines()[0]}") from None
    name = section_name(
        maze_number=maze_number,
        priority_list=parse_priority(section_values["priority_list"]),
        intelligence=section_values["intelligence"],
        existing_sections=parser.sections(),
        maze=maze,
    )
    section = configparser.ConfigParser(interpolation=None)
    section[name] = dict(section_values)
    text = io.StringIO()
    section.write(text)
    head = existing.rstrip("\n") + "\n\n" if existing.strip() else ""
    _write_atomic(path, head + text.getvalue())
    return name


T = TypeVar("T")


class ResultsNotWritten(RuntimeError):
    """Some of a run's files could not be written; the message names them and the OS error."""


class ResultWrites:
    """Writes a run's files so that a failing disk (full, gone, read-only) costs one line a file.

    Each write that raises OSError is reported once, naming the file and the OS error, and that
    file is not tried again; the other files are still tried (a small file may fit where a
    drawing did not). ``check()`` then raises ResultsNotWritten if a needed file failed.
    """

    def __init__(self, *, log: logging.Logger) -> None:
        self._log = log
        self.failed: dict[Path, str] = {}
        """file -> the OS error it failed with."""
        self._needed: list[Path] = []

    def write(self, path: Path, write: Callable[[], T], *, needed: bool = True, partial: bool = False) -> T | None:
        """write() (which writes path); None if it raised OSError, or if path failed before.

        ``needed=False``: a file the run does not depend on (the store), reported the same but
        not failing check(). ``partial=True``: write() may leave a truncated file behind, which
        is removed on failure (a drawing saved in place).
        """
        path = Path(path)
        if path in self.failed:
            return None
        try:
            return write()
        except OSError as exc:
            reason = exc.strerror or str(exc)
            self.failed[path] = reason
            if needed:
                self._needed.append(path)
            self._log.error("cannot write %s: %s", path, reason)
            if partial:
                with contextlib.suppress(OSError):
                    path.unlink()
            return None

    def check(self) -> None:
        """Raise ResultsNotWritten naming the needed files that failed, if any."""
        if self._needed:
            names = ", ".join(p.name for p in self._needed)
            raise ResultsNotWritten(f"results not written ({names}): {self.failed[self._needed[0]]}")


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = path.stat().st_mode & 0o777 if path.exists() else 0o644
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
