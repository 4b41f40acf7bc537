"""Sensor faults on the kinematic body (actors.body.faults): stuck, dropping out, noisy.

The wrapper itself: the text form, each kind of fault, determinism. Then Maze_1 in process (the
controller fed by a faulty kinematic body, as in tests/controller), with the tree strategy and
the cell-map ones: with a sensor stuck at a value, a second of dropout, or noise of sigma 0.01 m
the robot still finishes, or fails cleanly with a reason; it never pushes a wall for more than a
touch and never runs past the robot-time budget of the maze. A front sensor stuck at no reading
is the exception: it ends the run once the robot drove farther than any maze is long, having
pushed a wall until then (the guarantee, and its limit, are in docs/security.md). The cell-map
controllers refuse impossible frames as the tree one does. Last, ``launch.py --fault`` end to end.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

import msgspec

from actors.agent.budget import robot_time_budget_s
from actors.agent.config import for_maze
from actors.body.faults import Fault, FaultyBody, parse_fault
from actors.body.kinematic_sim import KinematicSim
from actors.body.readings import GroundTruth, SensorReading
from actors.body.registry import body_kinds, get_body
from actors.body.lockstep import DelayedWheels, frame_of
from world.robot_model import FREENOVE_4WD
from actors.controller.actor import ControllerActor
from actors.controller.cell_controller import CellController
from actors.controller.core import Controller
from actors.controller.base import MAX_BAD_FRAMES
from actors.controller.enums import ControllerFailure
from actors.controller.guard import BLIND_MARGIN, SensorGuard
from bridge.dispatch import Rejected
from bridge.keys import Keys
from bridge.messages import (
    CellMapSnapshot, ControllerConfig, Decision, Frame, RunResult, Start, TreeSnapshot, WheelCommand,
)
from bridge.session import Endpoints, free_loopback_endpoint
from tests.conftest import MAZE_1, ROOT
from world.geometry import World, build_world
from world.loops import generate_loop_maze
from world.maze_file import MAX_SIDE, load_maze

TOUCH_S = 0.6
LOCKSTEP_KINDS = [kind for kind in body_kinds() if get_body(kind).lockstep]
"""The longest contact with a wall that is still "a touch" (the controller's stall checks look
at 0.5 s of motion)."""


StrategyName = str
"""A registered strategy's name (actors.controller.strategies.strategies())."""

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

    def sense(self) -> SensorReading:
        t = self.time_s
        return SensorReading(front_m=0.30 - 0.01 * t, left_m=0.16, right_m=None, yaw_deg=90.0, gate=False)

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        self.applied.append((left_rad_s, right_rad_s))
        self.steps += 1

    def truth(self) -> GroundTruth:
        return GroundTruth(x_m=1.0, y_m=2.0, yaw_deg=90.0, distance_m=0.0, contacts=0, in_contact=False)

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
        reading = body.sense()
        out.append((reading.front_m, reading.left_m, reading.right_m))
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


def run_faulty(world: World, faults: list[str], *, seed: int = 0, strategy: StrategyName = "tree") -> Outcome:
    """The controller of a strategy on a faulty kinematic body until the run ends (or, a bug, well
    past the budget); configured for the maze as launch does it."""
    config = for_maze(ControllerConfig(priority_list=["NORTH", "WEST", "EAST", "SOUTH"], strategy=strategy), world)
    budget_s = robot_time_budget_s(world=world, config=config)
    config = msgspec.structs.replace(config, time_budget_s=budget_s)
    sim = KinematicSim(world=world)
    body = FaultyBody(core=sim, faults=[parse_fault(text) for text in faults], seed=seed)
    ctl = Controller(config=config) if strategy == "tree" else CellController(config=config)
    streak = longest = 0
    wheels = DelayedWheels(core=body)
    for seq in range(int(budget_s / sim.dt_s) + 100):
        wheels.step(ctl.step(frame_of(body, seq)))
        if ctl.finished:
            break
        streak = streak + 1 if sim.truth().in_contact else 0
        longest = max(longest, streak)
    else:
        raise AssertionError(f"{faults}: still running {budget_s:.0f} s of robot time past the start")
    assert ctl.result is not None
    return Outcome(solved=ctl.result.solved, failure=ctl.result.failure, t_s=ctl.result.t_s, budget_s=budget_s,
                   contacts=sim.truth().contacts, longest_contact_s=longest * sim.dt_s)


@pytest.fixture(scope="module")
def maze_1() -> World:
    return build_world(load_maze(MAZE_1))


@pytest.fixture(scope="module")
def goal_maze() -> World:
    """A micromouse maze with loops and G cells (flood fill needs its goal)."""
    return build_world(generate_loop_maze(width=8, height=8, loops=8, seed=5))


@pytest.fixture
def world_of(maze_1: World, goal_maze: World) -> Callable[[str], World]:
    """The maze a strategy runs here: Maze_1, or the micromouse maze for flood fill."""
    return lambda strategy: goal_maze if strategy == "floodfill" else maze_1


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


CELL_FAULTS = [
    ["noise:all=0.01"],
    ["dropout:all@20+1"],
    ["dropout:front@30+1"],
    ["stuck:front=0.30@20"],
    ["stuck:front@30"],
    ["stuck:left@20"],
    ["stuck:right=0.20@40"],
]


@pytest.mark.parametrize("strategy", ["tremaux", "floodfill"])
@pytest.mark.parametrize("faults", CELL_FAULTS, ids=lambda f: "+".join(f))
def test_a_cell_strategy_with_a_faulty_sensor_finishes_or_fails_cleanly_never_pushing_a_wall(
        world_of: Callable[[str], World], faults: list[str], strategy: StrategyName) -> None:
    outcome = run_faulty(world_of(strategy), faults, strategy=strategy)
    print(f"\n{strategy} {'+'.join(faults)}: {'SOLVED' if outcome.solved else 'FAILED: ' + str(outcome.failure)} "
          f"at {outcome.t_s:.1f} s, {outcome.contacts} contacts, longest {outcome.longest_contact_s:.2f} s")
    assert outcome.solved or outcome.failure, "a failed run must say why"
    assert outcome.t_s <= outcome.budget_s + 0.1
    assert outcome.longest_contact_s <= TOUCH_S, f"pushed a wall for {outcome.longest_contact_s:.2f} s"


@pytest.mark.parametrize("strategy", ["tremaux", "floodfill"])
def test_a_cell_strategy_ends_the_run_on_a_front_sensor_stuck_at_a_distance(
        world_of: Callable[[str], World], strategy: StrategyName) -> None:
    outcome = run_faulty(world_of(strategy), ["stuck:front=0.30@20"], strategy=strategy)
    assert not outcome.solved and outcome.failure is not None
    assert outcome.failure.startswith("front sensor stuck at 0.300 m"), outcome.failure
    assert 20.0 <= outcome.t_s <= 21.0 and outcome.contacts == 0


@pytest.mark.parametrize("strategy", ["tree", "tremaux"])
@pytest.mark.parametrize("onset_s", [0.0, 5.0, 100.0])
def test_a_front_sensor_stuck_at_no_reading_ends_the_run_after_the_longest_straight_a_maze_holds(
        maze_1: World, strategy: StrategyName, onset_s: float) -> None:
    """A front stuck at None (a dropout that never ends) reads as an open corridor: the robot
    drives into the next wall and pushes it. No reading over more straight driving than this maze
    is long (its longer side) ends the run, with the reason, long before the budget; the push lasts
    up to that drive (a touch cannot be promised: docs/security.md, "Sensor faults")."""
    outcome = run_faulty(maze_1, [f"dropout:front@{onset_s:g}"], strategy=strategy)
    limit_m = BLIND_MARGIN * max(maze_1.maze.width, maze_1.maze.height) * maze_1.pitch_m
    limit_s = limit_m / FREENOVE_4WD.linear_speed_m_s(ControllerConfig().speed)
    print(f"\n{strategy} front None from {onset_s:g} s: FAILED: {outcome.failure} at {outcome.t_s:.1f} s "
          f"(budget {outcome.budget_s:.0f} s, limit {limit_m:.1f} m = {limit_s:.0f} s), {outcome.contacts} contacts, "
          f"longest {outcome.longest_contact_s:.2f} s")
    assert not outcome.solved and outcome.failure is not None
    assert outcome.failure.startswith("front sensor reads no wall over") and "stuck at no reading" in outcome.failure
    assert outcome.t_s <= onset_s + 2 * limit_s < outcome.budget_s / 2
    assert outcome.contacts >= 1 and outcome.longest_contact_s <= limit_s + 1.0


@pytest.mark.parametrize("onset_s", [0.0, 30.0])
def test_flood_fill_with_a_front_sensor_stuck_at_no_reading_still_ends_in_bounded_time(
        goal_maze: World, onset_s: float) -> None:
    """Flood fill turns at every cell whose front it believes open toward a wall, so its blind drives
    stay short; it ends anyway: solved (the speed run needs no front reading), or with a reason."""
    outcome = run_faulty(goal_maze, [f"dropout:front@{onset_s:g}"], strategy="floodfill")
    print(f"\nfloodfill front None from {onset_s:g} s: {'SOLVED' if outcome.solved else 'FAILED: ' + str(outcome.failure)} "
          f"at {outcome.t_s:.1f} s (budget {outcome.budget_s:.0f} s), {outcome.contacts} contacts, "
          f"longest {outcome.longest_contact_s:.2f} s")
    assert outcome.solved or outcome.failure
    assert outcome.t_s <= outcome.budget_s / 2


def _guarded(guard: SensorGuard, frames: list[Frame], speed_m_s: float) -> None:
    wheels = FREENOVE_4WD.wheels_for_twist(speed_m_s, 0.0)
    for frame in frames:
        guard.check(frame)
        guard.commanded(wheels)


def test_the_blind_drive_limit_is_the_mazes_longer_side_or_the_largest_maze_when_unknown(maze_1: World) -> None:
    kinds: tuple[tuple[type[Controller | CellController], StrategyName], ...] = (
        (Controller, "tree"), (CellController, "tremaux"))
    for kind, strategy in kinds:
        unknown = ControllerConfig(strategy=strategy)
        config = for_maze(unknown, maze_1)
        assert config.maze_cells == (8, 8)
        assert kind(config=config).guard.blind_limit_m == pytest.approx(BLIND_MARGIN * 8 * maze_1.pitch_m)
        assert kind(config=unknown).guard.blind_limit_m == pytest.approx(BLIND_MARGIN * MAX_SIDE * 0.57)
    with pytest.raises(ValueError, match=r"maze_cells \[8, 65\] must each be 0 \(unknown\) to 64"):
        Controller(config=msgspec.structs.replace(config, maze_cells=(8, 65)))


def test_the_blind_drive_limit_counts_straight_driving_with_no_front_reading_only() -> None:
    """Up to the limit nothing happens; a front reading or a turn past RECKON_MAX_TURN_DEG starts
    the count again; standing still counts nothing; past the limit the run ends."""
    period_s, speed_m_s = FREENOVE_4WD.control_period_s, 0.25
    guard = SensorGuard(model=FREENOVE_4WD, pitch_m=0.57)
    assert guard.blind_limit_m == pytest.approx(BLIND_MARGIN * MAX_SIDE * 0.57)
    ticks = int(guard.blind_limit_m / (speed_m_s * period_s))

    def blind(start: int, count: int, yaw_deg: float = 90.0, **side: float | None) -> list[Frame]:
        return [Frame(seq=k, t_s=k * period_s, front_m=None, left_m=side.get("left"), right_m=side.get("right"),
                      yaw_deg=yaw_deg) for k in range(start, start + count)]

    _guarded(guard, blind(0, ticks - 5), speed_m_s)
    _guarded(guard, [Frame(seq=ticks, t_s=ticks * period_s, front_m=0.35, left_m=None, right_m=None, yaw_deg=90.0)],
             speed_m_s)  # a wall seen: the count starts again
    _guarded(guard, blind(ticks + 1, ticks - 5), speed_m_s)
    _guarded(guard, blind(2 * ticks, ticks - 5, yaw_deg=180.0), speed_m_s)  # turned: another line
    _guarded(guard, blind(3 * ticks, 3 * ticks, yaw_deg=180.0), 0.0)  # standing still
    with pytest.raises(ControllerFailure, match=r"front sensor reads no wall over \d+\.\d m of straight driving"):
        _guarded(guard, blind(6 * ticks, 10, yaw_deg=180.0), speed_m_s)


def _cell_config(strategy: StrategyName) -> ControllerConfig:
    maze = generate_loop_maze(width=8, height=8, loops=8, seed=5) if strategy == "floodfill" else load_maze(MAZE_1)
    return ControllerConfig(strategy=strategy, start_cell=maze.start, goal_cells=sorted(maze.goal_cells))


IMPOSSIBLE = [("front_m", -0.1), ("front_m", 12.0), ("left_m", math.nan), ("right_m", -math.inf),
              ("yaw_deg", math.nan), ("yaw_deg", 400.0), ("t_s", math.inf), ("t_s", -1.0)]


@pytest.mark.parametrize("strategy", ["tremaux", "floodfill"])
@pytest.mark.parametrize(("field", "value"), IMPOSSIBLE, ids=lambda v: str(v))
def test_an_impossible_frame_never_reaches_a_cell_controller(strategy: StrategyName, field: str,
                                                              value: float) -> None:
    """Answered with the wheels off, not acted on (no cycle, move or odometry), counted; one good
    frame resets the count; MAX_BAD_FRAMES in a row end the run as a sensor fault at the last good
    frame's time."""
    ctl = CellController(config=_cell_config(strategy))
    good = Frame(seq=0, t_s=0.0, front_m=None, left_m=0.16, right_m=0.16, yaw_deg=90.0)
    for seq in range(30):
        ctl.step(msgspec.structs.replace(good, seq=seq, t_s=seq * 0.05))
    before = (ctl.cycles, list(ctl.performed.com_actions), ctl.odometry.x_m, ctl.odometry.y_m, ctl.odometry.distance_m)
    bad = msgspec.structs.replace(good, **({"seq": 30, "t_s": 1.5} | {field: value}))
    for k in range(MAX_BAD_FRAMES - 1):
        assert ctl.step(msgspec.structs.replace(bad, seq=30 + k)) == (0.0, 0.0)
        assert ctl.bad_frames == k + 1
    after = (ctl.cycles, list(ctl.performed.com_actions), ctl.odometry.x_m, ctl.odometry.y_m, ctl.odometry.distance_m)
    assert after == before and not ctl.finished
    ctl.step(msgspec.structs.replace(good, seq=100, t_s=1.5))
    assert ctl.bad_frames == 0
    for k in range(MAX_BAD_FRAMES):
        assert ctl.step(msgspec.structs.replace(bad, seq=200 + k)) == (0.0, 0.0)
    assert ctl.finished and ctl.result is not None and not ctl.result.solved
    assert ctl.result.failure.startswith(f"sensor fault: out of range {field}"), ctl.result.failure
    assert f"({MAX_BAD_FRAMES} frames in a row)" in ctl.result.failure
    assert ctl.result.t_s == 1.5


class Recorder:
    """A publisher that keeps what it was given."""

    def __init__(self) -> None:
        self.sent: list[object] = []

    def put(self, msg: object) -> None:
        self.sent.append(msg)


def _recording_actor(robot: str) -> tuple[ControllerActor, Recorder, Recorder]:
    """A controller actor whose wheel and result publishers keep what they are given."""
    actor = ControllerActor(keys=Keys(robot=robot), endpoints=Endpoints())
    wheels, results, events = Recorder(), Recorder(), Recorder()
    actor._wheels, actor._results = wheels, results  # type: ignore[assignment]  # a Recorder, not a Publisher
    kinds = (Decision, TreeSnapshot, CellMapSnapshot)
    actor._publishers = {kind: events for kind in kinds}  # type: ignore[misc]  # a Recorder, not a Publisher
    return actor, wheels, results


@pytest.mark.parametrize("strategy", ["tremaux", "floodfill"])
def test_the_controller_actor_feeds_impossible_frames_to_a_cell_controller_and_never_answers_them(
        strategy: StrategyName) -> None:
    """The actor's frame handler with a cell-map run: an impossible frame is rejected (counted by
    the runtime), never answered; MAX_BAD_FRAMES in a row end the run with its result."""
    actor, wheels, results = _recording_actor("cellguard")
    actor._control(Start(config=_cell_config(strategy), run_id="r1"))
    assert isinstance(actor.controller, CellController)
    good = Frame(seq=0, t_s=0.0, front_m=None, left_m=0.16, right_m=0.16, yaw_deg=90.0)
    for seq in range(10):
        actor._on_frame(msgspec.structs.replace(good, seq=seq, t_s=seq * 0.05))
    answered = len(wheels.sent)
    assert answered == 10
    for k in range(MAX_BAD_FRAMES):
        with pytest.raises(Rejected, match="out of range front_m"):
            actor._on_frame(msgspec.structs.replace(good, seq=10 + k, t_s=0.5, front_m=-1.0))
        if k < MAX_BAD_FRAMES - 1:
            assert len(wheels.sent) == answered and not results.sent
    assert actor.controller.finished
    final = wheels.sent[-1]
    assert isinstance(final, WheelCommand) and (final.left_rad_s, final.right_rad_s) == (0.0, 0.0)
    (result,) = results.sent
    assert isinstance(result, RunResult) and result.failure is not None
    assert result.failure.startswith("sensor fault: out of range front_m")


def test_an_impossible_frame_is_refused_before_the_controller_sees_it() -> None:
    """The gate runs before a frame is handled: during a run an impossible frame is rejected and
    leaves the controller as it was (the command it predicts with, its cycles, its tree); the
    next good frame is answered as if the impossible one had never come."""
    actor, wheels, _ = _recording_actor("gatefirst")
    actor._control(Start(config=ControllerConfig(), run_id="r1"))
    ctl = actor.controller
    assert isinstance(ctl, Controller)
    good = Frame(seq=0, t_s=0.0, front_m=None, left_m=0.16, right_m=0.16, yaw_deg=90.0)
    for seq in range(30):
        actor._on_frame(msgspec.structs.replace(good, seq=seq, t_s=seq * 0.05))
    acting = ctl.latency.acting
    assert acting != (0.0, 0.0), "the robot drives: an answer of the wheels off would show"
    before = (ctl.cycles, list(ctl.performed.com_actions), ctl.tree.version, len(wheels.sent))
    with pytest.raises(Rejected, match="out of range yaw_deg"):
        actor._on_frame(msgspec.structs.replace(good, seq=30, t_s=1.5, yaw_deg=math.nan))
    assert (ctl.cycles, list(ctl.performed.com_actions), ctl.tree.version, len(wheels.sent)) == before
    assert ctl.latency.acting == acting and ctl.bad_frames == 1
    actor._on_frame(msgspec.structs.replace(good, seq=30, t_s=1.5))
    assert ctl.bad_frames == 0 and len(wheels.sent) == before[3] + 1
    last = wheels.sent[-1]
    assert isinstance(last, WheelCommand) and last.seq == 30


def test_an_impossible_frame_before_the_run_is_neither_kept_nor_answered_at_start() -> None:
    """Start answers the frame the body waits on; an impossible one is refused on arrival, so
    Start answers nothing (neither it nor the older good frame it replaced)."""
    good = Frame(seq=0, t_s=0.0, front_m=None, left_m=0.16, right_m=0.16, yaw_deg=90.0)
    actor, wheels, _ = _recording_actor("beforestart")
    actor._on_frame(good)
    actor._control(Start(config=ControllerConfig(), run_id="r1"))
    assert wheels.sent == [WheelCommand(seq=0, left_rad_s=0.0, right_rad_s=0.0)]
    actor, wheels, _ = _recording_actor("beforestart")
    actor._on_frame(good)
    with pytest.raises(Rejected, match="out of range front_m"):
        actor._on_frame(msgspec.structs.replace(good, seq=1, front_m=-0.1))
    actor._control(Start(config=ControllerConfig(), run_id="r1"))
    assert wheels.sent == [] and actor.controller is not None and actor.controller.bad_frames == 0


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


@pytest.mark.parametrize("body", LOCKSTEP_KINDS)
def test_launch_injects_a_fault_into_the_simulated_body(tmp_path: Path, body: str) -> None:
    done = subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--body", body,
                           "--maze", str(MAZE_1), "--out", str(tmp_path), "--fault", "stuck:front=0.30@20"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stderr
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["solved"] is False and record["failure"].startswith("front sensor stuck at 0.300 m")
    assert record["collisions"] == 0


@pytest.mark.parametrize("faults", [["dropout:all@50+1"], ["noise:all=0.01"]], ids=lambda f: "+".join(f))
def test_the_pybullet_body_with_a_faulty_sensor_still_solves_maze_1_without_a_contact(
        tmp_path: Path, faults: list[str]) -> None:
    argv = [sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--body", "pybullet",
            "--maze", str(MAZE_1), "--out", str(tmp_path)]
    for fault in faults:
        argv += ["--fault", fault]
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=180)
    record = json.loads((tmp_path / "run.json").read_text())
    assert (done.returncode, record["solved"], record["failure"]) == (0, True, None), done.stderr
    assert record["collisions"] == 0


def test_launch_refuses_a_bad_fault_in_one_line(tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "launch.py", "--body", "kinematic", "--out", str(tmp_path / "out"),
                           "--fault", "stuck:nose=1"], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ["launch: fault 'stuck:nose=1': fault sensor 'nose' is not one of front, left, right, all"]
