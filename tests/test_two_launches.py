"""Two launch.py on one machine with no flags: each its own hub port, run folder and registry entry,
and the tools attach to the newest. Real processes, real Zenoh on loopback.

Each test gives its processes a registry folder of its own (XDG_RUNTIME_DIR), so that it never
sees a developer's launch nor a launch of a test running beside it.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil

from tests.conftest import MAZE_1, REFERENCE, ROOT, wait_for

BIN = Path(sys.executable).parent
HUB_LINE = re.compile(r"^hub (tcp/127\.0\.0\.1:(\d+))( \(\d+(-\d+)? in use\))?$")


def start_launch(registry: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "launch.py", "--store", str(registry / "store.jsonl"), *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "XDG_RUNTIME_DIR": str(registry)})


def entries(registry: Path) -> list[dict[str, object]]:
    return [json.loads(p.read_text()) for p in (registry / "metalphoenix").glob("launch-*.json")]


def test_two_default_launches_at_once_both_solve_maze_1_on_their_own_hubs(tmp_path: Path) -> None:
    reference = json.loads(REFERENCE.read_text())["Maze_1_SWEN_0"]
    # The same options, no --listen, no --out: the very same run folder name and hub port for both.
    procs = [start_launch(tmp_path, "--body", "kinematic", "--maze", str(MAZE_1), "--priority", "SWEN") for _ in range(2)]
    outs: list[Path] = []
    try:
        done = [proc.communicate(timeout=150) for proc in procs]
        hubs = []
        for proc, (stdout, stderr) in zip(procs, done):
            results = [line for line in stdout.splitlines() if line.startswith("results: ")]
            outs += [Path(line.split()[1].rstrip("/")) for line in results]
            assert proc.returncode == 0, stderr
            first = stderr.splitlines()[0]
            match = HUB_LINE.match(first)
            assert match is not None, first
            hubs.append(match.group(1))
            lines = stdout.strip().splitlines()
            assert len(lines) == 3 and "SOLVED" in lines[0], lines
        assert len(set(hubs)) == 2, hubs
        assert len(outs) == 2 and outs[0] != outs[1] and all(out.parent == ROOT / "runs" for out in outs), outs
        for out in outs:
            record = json.loads((out / "run.json").read_text())
            assert record["solved"] is True and record["tree_dict"] == reference["tree_dict"]
        assert entries(tmp_path) == []  # each launch removed its registry file
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for out in outs:
            shutil.rmtree(out, ignore_errors=True)


def test_a_tool_without_connect_attaches_to_the_newest_launch_and_names_it(tmp_path: Path) -> None:
    # A remote body that never comes: both launches wait, their logger, controller and agent alive.
    args = ("--body", "remote", "--timeout", "60")
    older = start_launch(tmp_path, *args, "--out", str(tmp_path / "older"))
    newer = None
    try:
        assert wait_for(lambda: len(entries(tmp_path)) == 1, timeout_s=30)
        newer = start_launch(tmp_path, *args, "--out", str(tmp_path / "newer"))
        assert wait_for(lambda: len(entries(tmp_path)) == 2, timeout_s=30)
        hub_of = {e["pid"]: e["hub"] for e in entries(tmp_path)}
        assert hub_of[older.pid] != hub_of[newer.pid]
        assert wait_for(lambda: len(psutil.Process(newer.pid).children()) == 3, timeout_s=30)  # logger, controller, agent
        children = {c.pid for c in psutil.Process(newer.pid).children()}
        for _ in range(5):  # the actors may still be joining (authenticating) when their processes exist
            done = subprocess.run([str(BIN / "mp-actors"), "--wait", "2", "--json"], capture_output=True, text=True,
                                  timeout=30, env={**os.environ, "XDG_RUNTIME_DIR": str(tmp_path)})
            assert done.returncode == 0, done.stderr
            if any("pid" in info for info in json.loads(done.stdout)):
                break
        assert done.stderr.strip().splitlines() == [
            f"mp-actors: attached to the launch of pid {newer.pid} (hub {hub_of[newer.pid]}, robot robot1, "
            f"{tmp_path / 'newer'}); 1 other running: --connect {hub_of[older.pid]}"]
        # The actors it lists are the newer launch's own.
        pids = {info["pid"] for info in json.loads(done.stdout) if "pid" in info}
        assert pids and pids <= children, (done.stdout, children)
    finally:
        for proc in (older, newer):
            if proc is not None:
                proc.send_signal(signal.SIGTERM)
        time.sleep(1.0)
        for proc in (older, newer):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGTERM)  # the second stops at once: no run whose results to wait for
        for proc in (older, newer):
            if proc is not None:
                proc.communicate(timeout=30)
    assert entries(tmp_path) == []


def test_an_explicit_listen_on_a_taken_port_is_an_error_and_leaves_no_run_folder(tmp_path: Path) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = start_launch(tmp_path, "--body", "kinematic", "--listen", f"tcp/127.0.0.1:{port}",
                            "--out", str(tmp_path / "out"))
        _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"launch: cannot open a Zenoh session listening on tcp/127.0.0.1:{port}")
    assert "Address already in use" in lines[0] and ".rs:" not in lines[0]
    assert not (tmp_path / "out").exists()


def test_a_launch_stopped_by_sigterm_again_and_again_leaves_no_registry_entry_nor_credentials(tmp_path: Path) -> None:
    # SIGTERM every 50 ms from the moment the launch registered, through its actors' stop, the
    # writing of its results and its exit: at no point may it die before its exit handlers ran.
    proc = start_launch(tmp_path, "--body", "remote", "--timeout", "60", "--out", str(tmp_path / "out"))
    try:
        assert wait_for(lambda: len(entries(tmp_path)) == 1, timeout_s=30)
        [entry] = entries(tmp_path)
        secrets = Path(str(entry["secrets"]))
        assert secrets.is_dir()
        while proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            time.sleep(0.05)
        _, stderr = proc.communicate(timeout=30)
        assert proc.returncode in (130, 143), stderr  # never killed by the signal itself
        assert "Traceback" not in stderr, stderr
        assert entries(tmp_path) == [] and not secrets.exists()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
