"""The per-user registry of running launches, so that tools find a launch's hub without --connect.

Each launch.py writes one small JSON file while it runs (``launch-<pid>.json``: pid, hub
endpoint, robot, namespace, run folder, start time, maze file and dimensions) into ``$XDG_RUNTIME_DIR/metalphoenix/`` or,
when XDG_RUNTIME_DIR is unset, ``/tmp/metalphoenix-<uid>/``; the folder is made 0700 and the
files 0600. A folder that is not the user's own, or that group or others may write, is refused:
anyone who can write there could steer the user's tools to another hub. A launch removes its file
when it ends (at exit: every way out but SIGKILL); readers ignore and delete the files of pids
that are gone, and their credentials folders (bridge.access).
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import stat
import sys
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

FOLDER = "metalphoenix"


class RegistryError(ValueError):
    """The registry folder cannot be used (wrong owner or permissions, not a folder); one line."""


@dataclass(frozen=True, kw_only=True)
class LaunchEntry:
    """One running launch, as its registry file records it."""

    pid: int
    hub: str
    robot: str
    namespace: str
    out: str
    started: float
    """Wall-clock start time (time.time()): the newest launch is the one tools attach to."""
    secrets: str = ""
    """The launch's folder of credentials (bridge.access), "" when it runs without (--insecure or
    credentials of the user's own): the tools that attach take the ``tools`` files from it."""
    maze: str = ""
    """The run's maze file ("" when not said): mp-record stores it in the recording."""
    corridor_m: float = 0.0
    wall_m: float = 0.0


def registry_dir(*, create: bool, environ: Mapping[str, str] = os.environ) -> Path | None:
    """The user's registry folder, checked; made 0700 if create, else None when it does not exist.

    RegistryError: it is not a folder, not the user's, or writable by group or others.
    """
    runtime = environ.get("XDG_RUNTIME_DIR")
    folder = Path(runtime) / FOLDER if runtime else Path("/tmp") / f"{FOLDER}-{os.getuid()}"
    if create:
        try:
            folder.mkdir(mode=0o700, exist_ok=True)
        except OSError as exc:
            raise RegistryError(f"{folder}: cannot make the launch registry: {exc.strerror}") from None
    try:
        info = folder.lstat()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise RegistryError(f"{folder}: cannot read the launch registry: {exc.strerror}") from None
    if not stat.S_ISDIR(info.st_mode):
        raise RegistryError(f"{folder}: refused as the launch registry: not a folder")
    if info.st_uid != os.getuid():
        raise RegistryError(f"{folder}: refused as the launch registry: owned by uid {info.st_uid}, not {os.getuid()}")
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise RegistryError(f"{folder}: refused as the launch registry: writable by group or others "
                            f"(mode {stat.S_IMODE(info.st_mode):04o}; make it 0700)")
    return folder


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # someone else's process, alive
    return True


def _read(path: Path) -> LaunchEntry | None:
    try:
        data = json.loads(path.read_text())
        entry = LaunchEntry(pid=int(data["pid"]), hub=str(data["hub"]), robot=str(data["robot"]),
                            namespace=str(data["namespace"]), out=str(data["out"]), started=float(data["started"]),
                            secrets=str(data.get("secrets", "")), maze=str(data.get("maze", "")),
                            corridor_m=float(data.get("corridor_m", 0.0)), wall_m=float(data.get("wall_m", 0.0)))
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return entry


def live_launches(*, environ: Mapping[str, str] = os.environ) -> list[LaunchEntry]:
    """The running launches, newest first; the files of launches whose pid is gone are deleted.

    RegistryError: the registry folder is refused (registry_dir).
    """
    folder = registry_dir(create=False, environ=environ)
    if folder is None:
        return []
    entries = []
    for path in folder.glob("launch-*.json"):
        entry = _read(path)
        if entry is None:
            continue  # not one of ours, or unreadable: ignored, never deleted
        if not _alive(entry.pid):
            path.unlink(missing_ok=True)
            secrets = Path(entry.secrets) if entry.secrets else None
            if secrets is not None and secrets.parent == folder:  # a launch killed before it could remove them
                shutil.rmtree(secrets, ignore_errors=True)
            continue
        entries.append(entry)
    return sorted(entries, key=lambda e: (e.started, e.pid), reverse=True)


def register(entry: LaunchEntry, *, environ: Mapping[str, str] = os.environ) -> Path:
    """Write entry's file (mode 0600, atomically: a reader never sees half of it); it is removed at exit.

    RegistryError: the registry folder is refused or cannot be written.
    """
    folder = registry_dir(create=True, environ=environ)
    assert folder is not None
    path = folder / f"launch-{entry.pid}.json"
    partial = folder / f".launch-{entry.pid}.json.partial"
    try:
        partial.unlink(missing_ok=True)
        fd = os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as stream:
            json.dump(asdict(entry), stream)
        os.replace(partial, path)
    except OSError as exc:
        raise RegistryError(f"{folder}: cannot write to the launch registry: {exc.strerror}") from None
    atexit.register(path.unlink, missing_ok=True)
    return path


def register_launch(*, prog: str, hub: str, robot: str, namespace: str, out: Path,
                    secrets: Path | None = None, maze: Path | None = None, corridor_m: float = 0.0,
                    wall_m: float = 0.0) -> Path | None:
    """Register this process as a running launch; a refused registry is one warning line on stderr
    (the run goes on: only tools without --connect cannot find it)."""
    entry = LaunchEntry(pid=os.getpid(), hub=hub, robot=robot, namespace=namespace, out=str(out), started=time.time(),
                        secrets=str(secrets) if secrets is not None else "",
                        maze=str(maze.absolute()) if maze is not None else "", corridor_m=corridor_m, wall_m=wall_m)
    try:
        return register(entry)
    except RegistryError as exc:
        print(f"{prog}: {exc}; this launch is not registered (tools need --connect {hub})", file=sys.stderr)
        return None


def _shown(out: str) -> str:
    """A run folder relative to the working folder when it is inside it."""
    rel = os.path.relpath(out)
    return rel if not rel.startswith("..") else out


def attach(*, prog: str) -> LaunchEntry | None:
    """The newest running launch, said on stderr with the others that run; None when none is
    registered (or the registry is refused, said in one line)."""
    try:
        running = live_launches()
    except RegistryError as exc:
        print(f"{prog}: {exc}; not looking for a running launch", file=sys.stderr)
        return None
    if not running:
        return None
    newest, others = running[0], running[1:]
    line = (f"{prog}: attached to the launch of pid {newest.pid} (hub {newest.hub}, robot {newest.robot}, "
            f"{_shown(newest.out)})")
    if others:
        line += f"; {len(others)} other{'s' if len(others) > 1 else ''} running: " + ", ".join(
            f"--connect {e.hub}" for e in others)
    print(line, file=sys.stderr, flush=True)
    return newest


def launch_of_hub(hubs: tuple[str, ...]) -> LaunchEntry | None:
    """The running launch whose hub is one of hubs (None: none, or the registry is refused)."""
    try:
        running = live_launches()
    except RegistryError:
        return None
    return next((entry for entry in running if entry.hub in hubs), None)
