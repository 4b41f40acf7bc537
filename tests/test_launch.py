"""launch.py end to end: real processes, real Zenoh on loopback, the kinematic body."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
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
from tests.conftest import MAZE_1, REFERENCE, ROOT, STORE, wait_for
from world.geometry import build_world
from world.maze_file import load_maze


def launch(*args: str, timeout_s: float = 120, hub: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "launch.py", "--listen", hub or free_loopback_endpoint(), "--store",
                           str(STORE), *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)


def outliving(hub: str) -> list[str]:
    """The command lines of the processes still running that connect to hub: actors of a launch
    that outlived it (every actor is given ``--connect HUB``)."""
    return [" ".join(p.info["cmdline"]) for p in psutil.process_iter(["cmdline", "status"])
            if hub in (p.info["cmdline"] or ()) and p.info["status"] != psutil.STATUS_ZOMBIE]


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
    hub = free_loopback_endpoint()
    done = launch("--maze", str(MAZE_1), "--body", "kinematic", *options, "--out", str(tmp_path), hub=hub)
    assert done.returncode == 0, done.stderr
    assert outliving(hub) == [], "an actor outlived launch"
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


def zenoh_config(tmp_path: Path, **keys: str) -> Path:
    """A copy of the shipped config.conf with these [ZENOH] keys set (and the maze file absolute)."""
    lines, section = [], ""
    for line in (ROOT / "config.conf").read_text(encoding="utf-8").splitlines():
        if line.startswith("["):
            section = line.strip("[]")
        key = line.split("=", 1)[0].strip() if "=" in line and not line.startswith("#") else ""
        if section == "ZENOH" and key in keys:
            line = f"{key} = {keys[key]}"
        elif (section, key) == ("MAZE", "file"):
            line = f"file = {MAZE_1}"
        lines.append(line)
    path = tmp_path / "config.conf"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_the_zenoh_section_places_the_hub_the_keys_and_the_actors_mode(tmp_path: Path) -> None:
    """[ZENOH] listen is where the hub listens, namespace where every key lives, mode the actors'
    Zenoh mode: a tools session on that hub hears the run under that namespace, and none under mp/."""
    import zenoh

    from bridge.cli import launch_security
    from bridge.session import Endpoints, open_session
    from tests.reliability.helpers import actor_processes, registered

    hub = free_loopback_endpoint()
    config = zenoh_config(tmp_path, listen=hub, namespace="alt", mode="client")
    proc = subprocess.Popen([sys.executable, "launch.py", "--config", str(config), "--body", "kinematic",
                             "--store", str(STORE), "--out", str(tmp_path / "run")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        entry = registered(proc)
        assert (entry.hub, entry.namespace, entry.robot) == (hub, "alt", "robot1")
        session = open_session(Endpoints(connect=(hub,), security=launch_security(entry, role="tools")))
        heard: dict[str, int] = {"alt": 0, "mp": 0}

        def count(sample: zenoh.Sample) -> None:
            heard[str(sample.key_expr).split("/", 1)[0]] += 1

        subs = [session.declare_subscriber(f"{ns}/**", count) for ns in heard]
        assert wait_for(lambda: len(actor_processes(proc.pid)) == 4, timeout_s=30)
        modes = {name: child.cmdline() for name, child in actor_processes(proc.pid).items()}
        out, err = proc.communicate(timeout=120)
        for sub in subs:
            sub.undeclare()  # type: ignore[no-untyped-call]  # zenoh's stub leaves undeclare unannotated
        session.close()  # type: ignore[no-untyped-call]  # and Session.close
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert err.splitlines()[0] == f"hub {hub}"
    assert heard["alt"] > 100 and heard["mp"] == 0, heard
    for name, argv in modes.items():
        assert argv[argv.index("--mode") + 1] == "client" and argv[argv.index("--namespace") + 1] == "alt", name
    assert json.loads((tmp_path / "run" / "run.json").read_text())["solved"] is True


def test_zenoh_options_override_the_section(tmp_path: Path) -> None:
    hub = free_loopback_endpoint()
    config = zenoh_config(tmp_path, listen=free_loopback_endpoint(), namespace="alt", mode="client")
    proc = subprocess.Popen([sys.executable, "launch.py", "--config", str(config), "--body", "kinematic",
                             "--store", str(STORE), "--out", str(tmp_path / "run"), "--listen", hub,
                             "--namespace", "cli", "--mode", "peer"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    from tests.reliability.helpers import actor_processes, registered

    try:
        entry = registered(proc)
        assert (entry.hub, entry.namespace) == (hub, "cli")
        assert wait_for(lambda: "agent" in actor_processes(proc.pid), timeout_s=30)
        argv = actor_processes(proc.pid)["agent"].cmdline()
        assert argv[argv.index("--mode") + 1] == "peer" and argv[argv.index("--namespace") + 1] == "cli"
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)


def test_a_zenoh_listen_without_a_fixed_port_names_the_key(tmp_path: Path) -> None:
    config = zenoh_config(tmp_path, listen="tcp/127.0.0.1:0")
    done = subprocess.run([sys.executable, "launch.py", "--config", str(config), "--body", "kinematic",
                           "--out", str(tmp_path / "run")], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert done.stderr == (f"launch: {config}: [ZENOH] listen = tcp/127.0.0.1:0: the hub needs a fixed port for "
                           "the actors to connect to\n")
    assert not (tmp_path / "run").exists()


def test_every_override_reaches_the_agent_at_launchs_value(tmp_path: Path) -> None:
    """The agent is started with each option of the override list at launch's value, so that it
    runs with launch's configuration: the options given, the file's keys for the others."""
    from actors.agent.config import OVERRIDES
    from tests.reliability.helpers import actor_processes

    proc = subprocess.Popen([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--body", "kinematic",
                             "--store", str(STORE), "--out", str(tmp_path / "run"), "--priority", "SWEN",
                             "--seed", "5", "--severity", "low"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(lambda: "agent" in actor_processes(proc.pid), timeout_s=30)
        argv = actor_processes(proc.pid)["agent"].cmdline()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    given = {option: argv[argv.index(f"--{option}") + 1] for option in OVERRIDES}
    assert given == {"priority": "SOUTH, WEST, EAST, NORTH", "speed": "8.0", "intelligence": "low", "seed": "5",
                     "strategy": "tree", "maze": str(MAZE_1), "realism": "ideal", "severity": "low"}
