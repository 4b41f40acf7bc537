"""Sensor faults on the kinematic body (actors.body.faults): stuck, dropping out, noisy.

The wrapper itself: the text form, each kind of fault, determinism. Then Maze_1 in process (the
controller fed by a faulty kinematic body, as in tests/controller): with a sensor stuck at a
value, a second of dropout, or noise of sigma 0.01 m the robot still finishes, or fails cleanly
with a reason; it never pushes a wall for more than a touch and never runs past the robot-time
budget of the maze. Last, ``launch.py --fault`` end to end.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from actors.agent.budget import robot_time_budget_s
from actors.body.faults import Fault, FaultyBody, parse_fault
from actors.body.kinematic_sim import KinematicSim
from actors.controller.core import Controller
from bridge.messages import ControllerConfig, Frame
from bridge.session import free_loopback_endpoint
from tests.conftest import MAZE_1, ROOT
from world.geometry import World, build_world
from world.maze_file import load_maze

TOUCH_S = 0.6
"""The longest contact with a wall that is still "a touch" (the controller's stall checks look
at 0.5 s of motion)."""


class ScriptedCore:
    """A body core whose readings are a function of its time (for the wrapper's unit tests)."""

    def __init__(self) -> None:
        self.steps = 0
        self.applied: list[tuple[float, float]] = []
        self.closed = False

    @property
    def dt_s(self) -> float:
        return 0.05

    @property
    def time_s(self) -> float:
        return self.steps * 0.05

    def sense(self) -> tuple[float | None, float | None, float | None, float, bool]:
        t = self.time_s
        return 0.30 - 0.01 * t, 0.16, None, 90.0, False

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        self.applied.append((left_rad_s, right_rad_s))
        self.steps += 1

    def truth(self) -> tuple[float, float, float, float, int, bool]:
        return 1.0, 2.0, 90.0, 0.0, 0, False

    def close(self) -> None:
        self.closed = True


# --- the wrapper -------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "fault"), [
    ("stuck:front=0.3@20", Fault(kind="stuck", sensors=("front",), value_m=0.3, start_s=20.0)),
    ("stuck:left@20+5", Fault(kind="stuck", sensors=("left",), start_s=20.0, duration_s=5.0)),
    ("dropout:all@30+1", Fault(kind="dropout", start_s=30.0, duration_s=1.0)),
    ("noise:left,right=0.01", Fault(kind="noise", sensors=("left", "right"), value_m=0.01)),
])
def test_fault_text_forms(text: str, fault: Fault) -> None:
    assert parse_fault(text) == fault


@pytest.mark.parametrize(("text", "needle"), [
    ("stuck", "is not KIND:SENSORS"),
    ("melt:front", "kind 'melt'"),
    ("stuck:nose=0.3", "sensor 'nose'"),
    ("noise:all=0.5", "sigma 0.5 m"),
    ("noise:all", "sigma None"),
    ("stuck:front=-1", "distance >= 0"),
    ("dropout:all=0.2@3", "takes no value"),
    ("dropout:all@x+1", "start 'x' is not a number"),
    ("dropout:all@3+0", "duration 0.0 s"),
])
def test_a_bad_fault_is_one_line_naming_it(text: str, needle: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_fault(text)
    message = str(err.value)
    assert needle in message and "\n" not in message and text in message


def _readings(body: FaultyBody, steps: int) -> list[tuple[float | None, float | None, float | None]]:
    out = []
    for _ in range(steps):
        front, left, right, _, _ = body.sense()
        out.append((front, left, right))
        body.apply(1.0, 1.0)
    return out


def test_stuck_dropout_and_noise_act_only_on_their_sensors_and_window() -> None:
    core = ScriptedCore()
    body = FaultyBody(core=core, faults=[parse_fault("stuck:front@0.5+0.5"), parse_fault("dropout:left@0.25+0.25")])
    seen = _readings(body, 30)
    clean = [(round(0.30 - 0.01 * k * 0.05, 9), 0.16, None) for k in range(30)]
    for k, ((front, left, right), (f0, l0, _)) in enumerate(zip(seen, clean)):
        t = k * 0.05
        assert right is None
        assert left == (None if 0.25 <= t < 0.5 - 1e-9 else l0)
        assert front == pytest.approx(clean[10][0] if 0.5 <= t < 1.0 - 1e-9 else f0)
    assert core.applied == [(1.0, 1.0)] * 30 and body.time_s == core.time_s and body.dt_s == core.dt_s
    assert body.truth() == core.truth()
    body.close()
    assert core.closed


def test_noise_is_seeded_gaussian_and_keeps_readings_in_the_sensor_window() -> None:
    runs = [_readings(FaultyBody(core=ScriptedCore(), faults=[parse_fault("noise:all=0.01")], seed=seed), 400)
            for seed in (7, 7, 8)]
    assert runs[0] == runs[1] and runs[0] != runs[2]
    errors = [front - (0.30 - 0.01 * k * 0.05) for k, (front, _, _) in enumerate(runs[0]) if front is not None]
    mean = sum(errors) / len(errors)
    sigma = math.sqrt(sum((e - mean) ** 2 for e in errors) / len(errors))
    assert abs(mean) < 0.002 and 0.008 < sigma < 0.012
    assert all(r is None for _, _, r in runs[0])  # no reading: noise cannot make a wall appear
    assert all(l is None or 0.03 <= l <= 0.40 for _, l, _ in runs[0])


# --- Maze_1 with faults, in process --------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Outcome:
    solved: bool
    failure: str | None
    t_s: float
    budget_s: float
    contacts: int
    longest_contact_s: float


def run_faulty(world: World, faults: list[str], *, seed: int = 0) -> Outcome:
    """The controller on a faulty kinematic body until the run ends (or, a bug, well past the budget)."""
    config = ControllerConfig(priority_list=["NORTH", "WEST", "EAST", "SOUTH"])
    budget_s = robot_time_budget_s(world=world, config=config)
    config = ControllerConfig(priority_list=config.priority_list, time_budget_s=budget_s)
    sim = KinematicSim(world=world)
    body = FaultyBody(core=sim, faults=[parse_fault(text) for text in faults], seed=seed)
    ctl = Controller(config=config)
    streak = longest = 0
    for seq in range(int(budget_s / sim.dt_s) + 100):
        front, left, right, yaw, gate = body.sense()
        body.apply(*ctl.step(Frame(seq=seq, t_s=body.time_s, front_m=front, left_m=left, right_m=right,
                                   yaw_deg=yaw, gate=gate)))
        if ctl.finished:
            break
        streak = streak + 1 if sim.truth()[5] else 0
        longest = max(longest, streak)
    else:
        raise AssertionError(f"{faults}: still running {budget_s:.0f} s of robot time past the start")
    assert ctl.result is not None
    return Outcome(solved=ctl.result.solved, failure=ctl.result.failure, t_s=ctl.result.t_s, budget_s=budget_s,
                   contacts=sim.truth()[4], longest_contact_s=longest * sim.dt_s)


@pytest.fixture(scope="module")
def maze_1() -> World:
    return build_world(load_maze(MAZE_1))


FAULTS = [
    ["noise:all=0.01"],
    ["dropout:all@20+1"],
    ["dropout:all@50+1"],
    ["dropout:all@80+1"],
    ["dropout:all@110+1"],
    ["dropout:all@140+1"],
    ["dropout:front@60+1"],
    ["dropout:left@35+1"],
    ["dropout:right@90+1"],
    ["stuck:front=0.30@20"],
    ["stuck:front=0.10@20"],
    ["stuck:front@30"],
    ["stuck:right@30"],
    ["stuck:left@20"],
    ["stuck:left=0.10@60"],
    ["stuck:right=0.20@40"],
    ["noise:all=0.01", "dropout:all@70+1"],
]


@pytest.mark.parametrize("faults", FAULTS, ids=lambda f: "+".join(f))
def test_maze_1_with_a_faulty_sensor_finishes_or_fails_cleanly_never_pushing_a_wall(
        maze_1: World, faults: list[str]) -> None:
    outcome = run_faulty(maze_1, faults)
    print(f"\n{'+'.join(faults)}: {'SOLVED' if outcome.solved else 'FAILED: ' + str(outcome.failure)} at "
          f"{outcome.t_s:.1f} s (budget {outcome.budget_s:.0f} s), {outcome.contacts} contacts, "
          f"longest {outcome.longest_contact_s:.2f} s")
    assert outcome.solved or outcome.failure, "a failed run must say why"
    assert outcome.t_s <= outcome.budget_s + 0.1
    assert outcome.longest_contact_s <= TOUCH_S, f"pushed a wall for {outcome.longest_contact_s:.2f} s"


@pytest.mark.xfail(strict=True, reason="a front sensor stuck at None reads as an open corridor: without odometry "
                   "or a bumper the controller cannot tell it pushes a wall, and only the budget ends the run")
def test_a_front_sensor_stuck_at_no_reading_pushes_a_wall_until_the_budget(maze_1: World) -> None:
    outcome = run_faulty(maze_1, ["stuck:front@100"])  # at t = 100 s the front reads None (open)
    assert outcome.failure is not None and "budget" in outcome.failure
    assert outcome.longest_contact_s <= TOUCH_S


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_maze_1_is_still_solved_with_noise_of_1_cm(maze_1: World, seed: int) -> None:
    outcome = run_faulty(maze_1, ["noise:all=0.01"], seed=seed)
    assert outcome.solved and outcome.contacts == 0, outcome


def test_the_robot_time_budget_grows_with_the_maze_and_stays_far_above_an_honest_run(maze_1: World) -> None:
    from world.generator import generate_maze

    config = ControllerConfig(speed=8.0)
    small = robot_time_budget_s(world=build_world(generate_maze(width=4, height=4, seed=1)), config=config)
    assert robot_time_budget_s(world=maze_1, config=config) == pytest.approx(4 * small)
    assert robot_time_budget_s(world=maze_1, config=ControllerConfig(speed=5.0)) > robot_time_budget_s(
        world=maze_1, config=config)
    assert run_faulty(maze_1, []).t_s < robot_time_budget_s(world=maze_1, config=config) / 4


# --- end to end ------------------------------------------------------------------------------


def test_launch_injects_a_fault_into_the_simulated_body(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--body", "kinematic",
                           "--maze", str(MAZE_1), "--out", str(tmp_path), "--fault", "stuck:front=0.30@20"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stderr
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["solved"] is False and record["failure"].startswith("front sensor stuck at 0.300 m")
    assert record["collisions"] == 0


def test_launch_refuses_a_bad_fault_in_one_line(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "launch.py", "--body", "kinematic", "--out", str(tmp_path / "out"),
                           "--fault", "stuck:nose=1"], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ["launch: fault 'stuck:nose=1': fault sensor 'nose' is not one of front, left, right, all"]
