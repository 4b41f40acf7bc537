"""Shared fixtures: a real Zenoh hub on a free loopback port and real actor processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh

from bridge.keys import Keys
from bridge.session import Endpoints, free_loopback_endpoint, open_session

ROOT = Path(__file__).resolve().parents[1]
MAZE_1 = ROOT / "mazes" / "maze_1.txt"
REFERENCE = ROOT / "tests" / "data" / "maze_1_published_runs.json"
"""A copy of shared/reference/maze_1_published_runs.json: the report's two published runs."""
_STORE_DIR = tempfile.TemporaryDirectory(prefix="mp-store-")
STORE = Path(_STORE_DIR.name) / "store.jsonl"
"""The run store of the launches this test process starts (removed when the process exits), so
that tests never add runs to a developer's store."""


@pytest.fixture(autouse=True, scope="session")
def private_launch_registry(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The launch registry (bridge.launches) of every process the tests start: a folder of their
    own, so that a developer's tools never attach to a test's launch nor tests to a developer's."""
    folder = tmp_path_factory.mktemp("xdg-runtime")
    folder.chmod(0o700)
    before = os.environ.get("XDG_RUNTIME_DIR")
    os.environ["XDG_RUNTIME_DIR"] = str(folder)
    yield folder
    if before is None:
        del os.environ["XDG_RUNTIME_DIR"]
    else:
        os.environ["XDG_RUNTIME_DIR"] = before


@pytest.fixture
def hub_endpoint() -> str:
    """A free loopback endpoint for this test's hub."""
    return free_loopback_endpoint()


@pytest.fixture
def hub(hub_endpoint: str) -> Iterator[zenoh.Session]:
    """A Zenoh router session in the test process that actors connect to."""
    session = open_session(Endpoints(mode="router", listen=(hub_endpoint,)))
    yield session
    session.close()


@pytest.fixture
def keys(request: pytest.FixtureRequest) -> Keys:
    """Keys of a robot named after the test, so tests never see each other's traffic."""
    name = "".join(c if c.isalnum() else "_" for c in request.node.name)[-40:]
    return Keys(robot=f"t{os.getpid()}_{name}")


@pytest.fixture
def spawn(hub_endpoint: str, keys: Keys) -> Iterator[Callable[..., subprocess.Popen[str]]]:
    """Start `python -m MODULE ...` connected to the hub; every process is gone after the test."""
    procs: list[subprocess.Popen[str]] = []

    def start(module: str, *args: str, connect: bool = True) -> subprocess.Popen[str]:
        argv = [sys.executable, "-m", module, *args, "--robot", keys.robot]
        if module == "actors.agent" and "--store" not in args:  # never the project's own runs/store.jsonl
            argv += ["--store", str(STORE)]
        if connect:
            argv += ["--connect", hub_endpoint]
        proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    for proc in procs:
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def wait_for(predicate: Callable[[], object], timeout_s: float = 10.0, period_s: float = 0.02) -> bool:
    """Poll predicate until it is true or the timeout passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return bool(predicate())


def alive_tokens(session: zenoh.Session, keys: Keys) -> set[str]:
    """Names of the live actors of a robot, from their liveliness tokens."""
    replies = session.liveliness().get(keys.alive_all, timeout=1.0)
    return {str(r.ok.key_expr).rsplit("/", 1)[-1] for r in replies if r.ok is not None}


SLOWEST_FIRST = ("test_soak.py", "test_pybullet_acceptance.py", "test_loops.py", "test_gui.py", "test_robot.py",
                 "test_end_to_end.py",
                 "test_malformed_traffic.py", "test_fleet.py", "test_bench_suite.py")
"""Test files that take the longest, run first: with the workers of pytest-xdist the soak's
minutes overlap the rest of the suite instead of ending it alone."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    rank = {name: k for k, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(SLOWEST_FIRST)))
