"""The body-kind registry: every registered kind is started by launch and by ``python -m
actors.body`` as its class attributes say (here or elsewhere, simulated or the car's hardware)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import launch
from actors.agent.config import load_config
from actors.body.registry import DEFAULT_BODY, bodies, body_kinds, get_body
from tests.conftest import MAZE_1, ROOT

SIMULATED = ", ".join(name for name, kind in bodies().items() if kind.simulated)


def test_the_built_in_kinds_declare_how_they_are_started() -> None:
    declared = {name: (kind.local, kind.simulated, kind.hardware, kind.lockstep) for name, kind in bodies().items()}
    assert declared == {
        "pybullet": (True, True, False, True),
        "kinematic": (True, True, False, True),
        "freenove": (True, False, True, False),
        "remote": (False, False, False, False),
    }
    assert DEFAULT_BODY in declared
    assert all(kind.description.endswith(".") and "\n" not in kind.description for kind in bodies().values())


@pytest.mark.parametrize("name", body_kinds())
def test_launch_starts_a_body_here_only_for_a_local_kind(tmp_path: Path, name: str) -> None:
    kind = get_body(name)
    args = launch.build_parser().parse_args(["--body", name, "--hardware", "fake", "--realtime"])
    specs = {spec.name: spec.argv for spec in launch.actor_specs(
        args, cfg=load_config(ROOT / "config.conf"), out=tmp_path, hub="tcp/127.0.0.1:7447")}
    agent = specs["agent"]
    assert agent[agent.index("--body") + 1] == name
    assert ("body" in specs) == kind.local
    if kind.local:
        body = specs["body"]
        assert body[body.index("--kind") + 1] == name and "--realtime" in body
        assert ("--hardware" in body) == kind.hardware
        if kind.hardware:
            assert body[body.index("--hardware") + 1] == "fake"


@pytest.mark.parametrize("name", body_kinds())
def test_sensor_faults_are_refused_for_a_kind_that_is_not_simulated(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str) -> None:
    # --timeout 0 is checked after the fault: a simulated body gets that far, and no further.
    status = launch.main(["--body", name, "--fault", "stuck:front=0.3@20", "--timeout", "0",
                          "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2 and len(err.splitlines()) == 1
    if get_body(name).simulated:
        assert err.startswith("launch: --timeout 0: ")
    else:
        assert err == f"launch: --fault needs a simulated body ({SIMULATED}), not --body {name}\n"


def test_launch_help_and_the_body_actor_offer_the_registered_kinds() -> None:
    local = [name for name, kind in bodies().items() if kind.local]
    helped = subprocess.run([sys.executable, "launch.py", "--help"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    words = " ".join(helped.stdout.split())
    assert helped.returncode == 0 and "--body {" + ",".join(body_kinds()) + "}" in words
    for name, kind in bodies().items():
        described = f"{name}{' (default)' if name == DEFAULT_BODY else ''}: {kind.description.rstrip('.')}"
        assert described in words
    body = subprocess.run([sys.executable, "-m", "actors.body", "--help"], cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert body.returncode == 0 and "--kind {" + ",".join(local) + "}" in " ".join(body.stdout.split())
    for name in set(body_kinds()) - set(local):
        refused = subprocess.run([sys.executable, "-m", "actors.body", "--kind", name], cwd=ROOT,
                                 capture_output=True, text=True, timeout=60)
        assert refused.returncode == 2 and f"invalid choice: '{name}'" in refused.stderr


@pytest.mark.parametrize("name", body_kinds())
def test_a_local_kind_senses_maze_1s_start_and_a_remote_one_is_not_made_here(name: str) -> None:
    from world.geometry import build_world
    from world.maze_file import load_maze

    kind, world = get_body(name), build_world(load_maze(MAZE_1))
    if not kind.local:
        with pytest.raises(ValueError, match=f"^body kind '{name}' is made on the other machine"):
            kind.make(world=world)
        return
    core = kind.make(world=world, hardware="fake")
    try:
        reading = core.sense()
        truth = core.truth()
    finally:
        core.close()
    # Maze_1's start (7, 0) faces north up an open corridor, walls on both sides.
    assert reading.front_m is None and not reading.gate and core.dt_s == pytest.approx(0.05)
    assert reading.left_m == pytest.approx(0.195, abs=0.005) and reading.right_m == pytest.approx(0.195, abs=0.005)
    assert reading.yaw_deg == pytest.approx(90.0, abs=0.01)
    assert truth is not None and (truth.x_m, truth.y_m) == pytest.approx(world.start_pose[:2], abs=0.005)
