"""What an exploration returns: its run.json as a typed, frozen record, and the errors it raises."""

from __future__ import annotations

from pathlib import Path

import msgspec

from actors.agent.results import RunRecord, read_run_json


class BadInput(ValueError):
    """An option, config file, maze file or folder that no run can use (launch.py's exit status 2);
    the message is one line naming the thing at fault."""


class NoResults(RuntimeError):
    """A run ended and its run.json could not be written (the message says why); ``status`` is
    launch.py's exit status for it."""

    def __init__(self, message: str, *, status: int) -> None:
        super().__init__(message)
        self.status = status


class ExploreResult(RunRecord, frozen=True, kw_only=True):
    """One run: the fields of its run.json (actors.agent.results.RunRecord), the run folder and
    the exit status launch.py gives it (0 solved, 1 failed or an actor died, 130 interrupted)."""

    out: Path
    """The run folder: run.json, data_analysis.conf, the drawings, logs/."""
    exit_status: int

    @classmethod
    def from_folder(cls, out: Path, *, exit_status: int) -> ExploreResult:
        """The result of the run whose run.json is in out; ValueError: not a run record."""
        record = read_run_json(out / "run.json")
        return cls(**msgspec.structs.asdict(record), out=out, exit_status=exit_status)
