"""launch.py end to end: real processes, real Zenoh on loopback, the kinematic body."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil  # type: ignore[import-untyped]  # no type hints (types-psutil is no dependency)
import pytest

from actors.agent.config import apply_overrides, load_config
from actors.body.registry import body_kinds
from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import DelayedWheels, frame_of
from world.robot_model import FREENOVE_4WD
from actors.controller.core import Controller
from actors.controller.strategies import strategy_names
from bridge.session import free_loopback_endpoint
from tests.conftest import MAZE_1, REFERENCE, ROOT, wait_for
from world.geometry import build_world
from world.maze_file import load_maze


STORE = Path(tempfile.mkdtemp(prefix="mp-store-")) / "store.jsonl"
"""The tests' run store, so that they never add to the project's runs/store.jsonl."""


def launch(*args: str, timeout_s: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--store", str(STORE),
                           *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)


def distance_at_result(priority: str, speed: str | None) -> float:
    """The same run in one process: the distance travelled at its result's frame, as the body's
    truth of that frame gives it (sensed before the period's physics)."""
    config = apply_overrides(load_config(ROOT / "config.conf"), priority=priority, speed=speed, maze=MAZE_1).robot
    sim = KinematicSim(world=build_world(load_maze(MAZE_1)), model=FREENOVE_4WD)
    ctl = Controller(config=config, model=FREENOVE_4WD)
    wheels, seq, distance_m = DelayedWheels(core=sim), 0, 0.0
    while not ctl.finished:
        distance_m = sim.truth().distance_m
        wheels.step(ctl.step(frame_of(sim, seq)))
        ctl.drain_events()
        seq += 1
    return distance_m


@pytest.mark.parametrize(("run", "options"), [
    ("Maze_1_SWEN_0", ["--priority", "SWEN"]),
    ("Maze_1_NWES_0", ["--priority", "NWES", "--speed", "8"]),
])
def test_kinematic_body_reproduces_the_published_maze_1_runs(tmp_path: Path, run: str, options: list[str]) -> None:
    reference = json.loads(REFERENCE.read_text())[run]
    done = launch("--maze", str(MAZE_1), "--body", "kinematic", *options, "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["solved"] is True and record["failure"] is None
    assert record["tree_dict"] == reference["tree_dict"]
    assert record["number_of_nodes"] == reference["number_of_nodes"]
    assert record["number_of_dead_end"] == reference["number_of_dead_end"]
    assert record["trajectory"] == reference["trajectory"]
    assert record["collisions"] == 0
    assert record["priority_list"] == reference["priority_list"]
    # Exactly the in-process run's: the frame the body senses after the result's never counts.
    speed = options[options.index("--speed") + 1] if "--speed" in options else None
    assert record["distance_m"] == distance_at_result(options[1], speed)
    lines = done.stdout.strip().splitlines()
    assert len(lines) == 3 and "SOLVED" in lines[0] and str(tmp_path) in lines[2]
    analysis = (tmp_path / "data_analysis.conf").read_text()
    assert f"[{run}]" in analysis and "<Compass." not in analysis
    for component in ("agent", "body", "controller"):
        assert (tmp_path / "logs" / f"{component}.log").stat().st_size > 0
    # Libraries' own DEBUG records (matplotlib's font search, imported for the drawings) stay out.
    assert "matplotlib" not in (tmp_path / "logs" / "agent.log").read_text()


def test_help_documents_every_option() -> None:
    done = subprocess.run([sys.executable, "launch.py", "--help"], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert done.returncode == 0
    for option in ("--config", "--maze", "--body", "--robot", "--out", "--gui", "--realtime", "--connect", "--listen",
                   "--priority", "--speed", "--intelligence", "--seed", "--strategy", *body_kinds(), *strategy_names()):
        assert option in done.stdout


@pytest.mark.parametrize(("args", "needle"), [
    (["--speed", "12"], "--speed 12: out of range 5"),
    (["--priority", "SSWN"], "priority"),
    (["--maze", "does/not/exist.txt"], "exist.txt"),
])
def test_bad_input_is_one_line_and_exit_status_2(tmp_path: Path, args: list[str], needle: str) -> None:
    done = launch("--body", "kinematic", "--out", str(tmp_path), *args, timeout_s=30)
    assert done.returncode == 2
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "Traceback" not in done.stderr


def test_a_broken_maze_file_names_line_and_column(tmp_path: Path) -> None:
    maze = tmp_path / "broken.txt"
    maze.write_text(MAZE_1.read_text().replace("| S |", "| S S", 1))
    done = launch("--body", "kinematic", "--maze", str(maze), "--out", str(tmp_path / "out"), timeout_s=30)
    assert done.returncode == 2
    assert done.stderr.startswith(f"launch: {maze}:") and len(done.stderr.strip().splitlines()) == 1


def test_a_killed_body_ends_the_run_cleanly_and_is_named(tmp_path: Path) -> None:
    proc = subprocess.Popen([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--body", "kinematic",
                             "--out", str(tmp_path), "--severity", "high"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def body() -> psutil.Process | None:
        for child in psutil.Process(proc.pid).children():
            if "actors.body" in " ".join(child.cmdline()):
                return child
        return None

    assert wait_for(lambda: body() is not None and (tmp_path / "logs" / "controller.log").exists(), timeout_s=30)
    time.sleep(0.5)
    victim = body()
    assert victim is not None
    victim.send_signal(signal.SIGKILL)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 1
    assert "launch: body died (killed by SIGKILL)" in err
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["solved"] is False and "body" in record["failure"]
    assert not psutil.Process().children(recursive=True) or all(
        "launch.py" not in " ".join(c.cmdline()) for c in psutil.Process().children(recursive=True))


def test_intelligence_high_follows_the_route_of_a_previous_solved_run(tmp_path: Path) -> None:
    store = tmp_path / "store.jsonl"
    first = subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--store", str(store),
                            "--body", "kinematic", "--priority", "SWEN", "--out", str(tmp_path / "low")],
                           cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert first.returncode == 0, first.stderr
    second = subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--store", str(store),
                             "--body", "kinematic", "--intelligence", "high", "--out", str(tmp_path / "high")],
                            cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert second.returncode == 0, second.stderr
    low = json.loads((tmp_path / "low" / "run.json").read_text())
    high = json.loads((tmp_path / "high" / "run.json").read_text())
    assert low["number_of_dead_end"] == 8 and high["number_of_dead_end"] == 0
    assert high["distance_m"] <= 1.05 * high["shortest_path_m"]
    assert all(label.endswith(("E)", "F)")) for children in high["tree_dict"].values() for label in children.values())
