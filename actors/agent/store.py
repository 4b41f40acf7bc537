"""The agent's memory of solved runs, for intelligence high (docs/intelligence.md).

A JSON-lines file (default ``runs/store.jsonl``), one solved run a line, keyed by the sha256 of
the maze file's content. Each line is appended with one ``O_APPEND`` write and fsynced, so that
two runs finishing together never interleave and a crash never garbles the lines before.
``best_route`` answers the way to the exit of a maze solved before; ``best_priority`` the
priority list to explore an unseen maze with.
"""

from __future__ import annotations

import errno
import hashlib
import math
import os
from collections import Counter
from collections.abc import Mapping
from pathlib import Path
import msgspec

from actors.agent.results import RunRecord
from actors.controller.tree import parse_edges

DEFAULT_STORE = Path(__file__).resolve().parents[2] / "runs" / "store.jsonl"
"""The default store: runs/store.jsonl in the project folder, whatever the working folder."""
FASTEST_FRACTION = 0.25
"""best_priority votes among this fraction of the eligible runs, the fastest by robot time per
cell (at least one run)."""



class StoreError(ValueError):
    """An unreadable store; the message is one line naming the file and line."""


class StoredRun(msgspec.Struct, frozen=True, kw_only=True):
    """One solved run as the store keeps it."""

    maze_hash: str
    """sha256 (hex) of the maze file's bytes."""
    maze: str
    cells: int
    """width x height of the maze, to compare robot times across maze sizes."""
    priority_list: list[str]
    intelligence: str
    guided: bool
    """The run was given a route (intelligence high on a known maze): its priority list did not
    steer it, so best_priority ignores it."""
    sim_time_s: float
    distance_m: float | None
    """None when the body reported no ground truth."""
    number_of_dead_end: int
    route: list[str]
    """The FINAL branch: compass actions root -> FINAL."""

    @classmethod
    def from_record(cls, record: RunRecord, *, maze_hash: str, cells: int, guided: bool) -> StoredRun:
        """The entry of a solved run from its run.json record (ValueError if not solved)."""
        if not record.solved:
            raise ValueError(f"run of {record.maze} is not solved: the store keeps solved runs only")
        if record.sim_time_s is None:
            raise ValueError(f"run of {record.maze} has no robot time: the store compares runs by it")
        return cls(maze_hash=maze_hash, maze=record.maze, cells=cells,
                   priority_list=list(record.priority_list), intelligence=record.intelligence,
                   guided=guided, sim_time_s=record.sim_time_s, distance_m=record.distance_m,
                   number_of_dead_end=record.number_of_dead_end, route=final_route(record.tree_dict))


def maze_hash(path: Path) -> str:
    """The store's key of a maze: sha256 (hex) of the file's content."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def final_route(tree_dict: Mapping[str, Mapping[str, str]]) -> list[str]:
    """The compass actions root -> FINAL: up the chain of edges from FINAL, each edge's action.
    ValueError if there is no FINAL (or a label is not one)."""
    parent = {child: (node, edge) for node, kids in parse_edges(tree_dict).items() for child, edge in kids.items()}
    if "FINAL" not in parent:
        if "FINAL" in tree_dict:  # the exit was seen at the start: nothing to follow
            return []
        raise ValueError("tree_dict has no FINAL node: the run did not reach the exit")
    route: list[str] = []
    node = "FINAL"
    while node in parent and len(route) <= len(parent):
        node, edge = parent[node]
        route.append(edge.action.name)
    return route[::-1]


class RunStore:
    """The store file: read on each question (it is small), appended after each solved run."""

    def __init__(self, *, path: Path) -> None:
        self.path = Path(path)

    def runs(self) -> list[StoredRun]:
        """Every stored run, oldest first ([] if the file does not exist yet)."""
        if not self.path.exists():
            return []
        decoder = msgspec.json.Decoder(StoredRun)
        runs = []
        with self.path.open("rb") as f:
            for number, line in enumerate(f, start=1):
                if not line.strip():
                    continue
                try:
                    runs.append(decoder.decode(line))
                except (msgspec.DecodeError, msgspec.ValidationError) as exc:
                    raise StoreError(f"{self.path} line {number}: {exc}") from None
        return runs

    def append(self, run: StoredRun) -> None:
        """Add a run with a single appending write (created with its folder if absent).

        OSError if it cannot be written; a line only partly written (a full disk) is taken back,
        so that the store stays readable."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        line = msgspec.json.encode(run) + b"\n"
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            before = os.fstat(fd).st_size
            written = os.write(fd, line)
            if written != len(line):
                if os.fstat(fd).st_size == before + written:  # no other run appended meanwhile
                    os.ftruncate(fd, before)
                raise OSError(errno.ENOSPC, f"{os.strerror(errno.ENOSPC)} (wrote {written} of {len(line)} bytes)")
            os.fsync(fd)
        finally:
            os.close(fd)

    def best_route(self, maze_hash: str) -> list[str] | None:
        """The route of this maze's shortest-distance solved run (robot time breaks ties and
        stands in for an unknown distance); None if the maze was never solved."""
        runs = [r for r in self.runs() if r.maze_hash == maze_hash]
        if not runs:
            return None
        best = min(runs, key=lambda r: (r.distance_m is None, r.distance_m or 0.0, r.sim_time_s))
        return list(best.route)

    def best_priority(self) -> list[str] | None:
        """The priority list for an unseen maze: the most common one among the fastest quarter
        (robot time per cell) of the runs it steered, across all mazes; a tie goes to the list
        of the fastest run. None if no run qualifies.

        A run qualifies if its priority list steered the whole exploration: intelligence low,
        or high without a route (mid permutes the list; a guided run followed a route)."""
        runs = sorted((r for r in self.runs() if not r.guided and r.intelligence in ("low", "high")),
                      key=lambda r: r.sim_time_s / max(r.cells, 1))
        if not runs:
            return None
        fastest = [tuple(r.priority_list) for r in runs[:max(1, math.ceil(FASTEST_FRACTION * len(runs)))]]
        counts = Counter(fastest)
        top = max(counts.values())
        return list(next(p for p in fastest if counts[p] == top))
