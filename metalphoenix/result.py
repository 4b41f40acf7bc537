"""What an exploration returns: its run.json as a typed, frozen record, and the errors it raises."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import msgspec

ComPair = tuple[str, str | None]


class BadInput(ValueError):
    """An option, config file, maze file or folder that no run can use (launch.py's exit status 2);
    the message is one line naming the thing at fault."""


class NoResults(RuntimeError):
    """A run ended and its run.json could not be written (the message says why); ``status`` is
    launch.py's exit status for it."""

    def __init__(self, message: str, *, status: int) -> None:
        super().__init__(message)
        self.status = status


class ExploreResult(msgspec.Struct, frozen=True, kw_only=True):
    """One run: the fields of its run.json (actors.agent.results.RUN_KEYS), the run folder and the
    exit status launch.py gives it (0 solved, 1 failed or an actor died, 130 interrupted)."""

    solved: bool
    failure: str | None
    maze: str
    body: str
    priority_list: list[str]
    intelligence: str
    seed: int
    speed: float
    number_of_nodes: int
    number_of_dead_end: int
    tree_dict: dict[str, dict[str, str]]
    trajectory: list[str]
    performed_com_actions: list[ComPair]
    sim_time_s: float | None
    wall_time_s: float | None
    distance_m: float | None
    shortest_path_m: float | None
    rotations: int
    balance_events: int
    collisions: int
    strategy: str | None
    cell_map: dict[str, list[list[int | str]]] | None
    out: Path
    """The run folder: run.json, data_analysis.conf, the drawings, logs/."""
    exit_status: int

    @classmethod
    def from_folder(cls, out: Path, *, exit_status: int) -> ExploreResult:
        """The result of the run whose run.json is in out."""
        record: dict[str, Any] = msgspec.json.decode((out / "run.json").read_bytes())
        return msgspec.convert({**record, "out": str(out), "exit_status": exit_status}, cls, dec_hook=_path)


def _path(kind: type, value: Any) -> Any:
    if kind is Path and isinstance(value, str):
        return Path(value)
    raise NotImplementedError(f"cannot read {kind.__name__} from {value!r}")
