"""The registry of running launches (bridge.launches): its files, stale entries, refused folders."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bridge.launches import LaunchEntry, RegistryError, live_launches, register, registry_dir
from bridge.session import DEFAULT_HUB
from bridge.tools import HUB_WAIT_S

BIN = Path(sys.executable).parent


def entry(pid: int, *, started: float, hub: str = "tcp/127.0.0.1:7447") -> LaunchEntry:
    return LaunchEntry(pid=pid, hub=hub, robot="robot1", namespace="mp", out="/tmp/run", started=started)


def dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_launch_is_registered_in_a_private_folder_and_the_newest_comes_first(tmp_path: Path) -> None:
    env = {"XDG_RUNTIME_DIR": str(tmp_path)}
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        older = register(entry(sleeper.pid, started=time.time() - 10, hub="tcp/127.0.0.1:7447"), environ=env)
        newer = register(entry(os.getpid(), started=time.time(), hub="tcp/127.0.0.1:7448"), environ=env)
        assert stat.S_IMODE((tmp_path / "metalphoenix").stat().st_mode) == 0o700
        assert {stat.S_IMODE(p.stat().st_mode) for p in (older, newer)} == {0o600}
        assert [e.hub for e in live_launches(environ=env)] == ["tcp/127.0.0.1:7448", "tcp/127.0.0.1:7447"]
    finally:
        sleeper.kill()
        sleeper.wait()
    assert [e.pid for e in live_launches(environ=env)] == [os.getpid()]


def test_the_entry_of_a_dead_pid_is_ignored_and_removed(tmp_path: Path) -> None:
    env = {"XDG_RUNTIME_DIR": str(tmp_path)}
    stale = register(entry(dead_pid(), started=time.time()), environ=env)
    (tmp_path / "metalphoenix" / "launch-notjson.json").write_text("{not json")
    assert live_launches(environ=env) == []
    assert not stale.exists()
    assert (tmp_path / "metalphoenix" / "launch-notjson.json").exists()  # not ours to delete


def test_no_registry_folder_means_no_launch_and_none_is_made(tmp_path: Path) -> None:
    env = {"XDG_RUNTIME_DIR": str(tmp_path)}
    assert live_launches(environ=env) == []
    assert not (tmp_path / "metalphoenix").exists()


@pytest.mark.parametrize("mode", [0o777, 0o720, 0o702])
def test_a_folder_writable_by_others_is_refused(tmp_path: Path, mode: int) -> None:
    folder = tmp_path / "metalphoenix"
    folder.mkdir()
    folder.chmod(mode)
    env = {"XDG_RUNTIME_DIR": str(tmp_path)}
    with pytest.raises(RegistryError, match="writable by group or others"):
        live_launches(environ=env)
    with pytest.raises(RegistryError, match="writable by group or others"):
        register(entry(os.getpid(), started=time.time()), environ=env)
    assert list(folder.iterdir()) == []


@pytest.mark.skipif(os.geteuid() != 0, reason="giving a folder to another user needs root")
def test_a_folder_of_another_user_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "metalphoenix"
    folder.mkdir(mode=0o700)
    os.chown(folder, 12345, 12345)
    with pytest.raises(RegistryError, match="owned by uid 12345"):
        registry_dir(create=False, environ={"XDG_RUNTIME_DIR": str(tmp_path)})


def test_a_symlink_is_refused(tmp_path: Path) -> None:
    (tmp_path / "elsewhere").mkdir(mode=0o700)
    (tmp_path / "metalphoenix").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(RegistryError, match="not a folder"):
        registry_dir(create=True, environ={"XDG_RUNTIME_DIR": str(tmp_path)})


def test_a_tool_says_in_one_line_that_it_refuses_the_folder(tmp_path: Path) -> None:
    folder = tmp_path / "metalphoenix"
    folder.mkdir()
    folder.chmod(0o777)
    done = subprocess.run([str(BIN / "mp-actors"), "--wait", "0.1"], capture_output=True, text=True, timeout=30,
                          env={**os.environ, "XDG_RUNTIME_DIR": str(tmp_path)})
    lines = done.stderr.strip().splitlines()
    assert lines[0].startswith(f"mp-actors: {folder}: refused as the launch registry: writable by group or others")
    # It falls back to the default hub: where none runs, a second line says so, and the status is 1.
    assert lines[1:] in ([], [f"mp-actors: no Zenoh hub answers at {DEFAULT_HUB} within {HUB_WAIT_S:g} s "
                              "(is launch.py running? --connect names another hub)"]), lines
    assert done.returncode == (1 if lines[1:] else 0), done.stderr
