"""The Controller as the actor drives it: events, hot reload, goal, and every failure path."""

from __future__ import annotations

import dataclasses
import json

import msgspec
import numpy as np
import pytest

from actors.controller.base import Performed
from actors.controller.core import Controller
from actors.controller.enums import NodeType
from world.enums import Command, Compass, Mode, Position, State
from actors.controller.policy import Status
from bridge.messages import ControllerConfig, Decision, TreeSnapshot
from controller_helpers import MAZE_1, FakeBody, drive, run_kinematic
from world.geometry import build_world
from world.maze_file import load_maze

CORRIDOR = (None, 0.195, 0.195)
WALLED = (0.135, 0.195, 0.195)
SWEN = ControllerConfig(speed=10.0, priority_list=["SOUTH", "WEST", "EAST", "NORTH"])


def test_performed_rules_rebuild_the_published_trajectory(reference_runs) -> None:
    for ref in reference_runs.values():
        performed = Performed()
        for command, action in ref["performed_com_actions"]:
            performed.record((Command[command], None if action is None else Compass[action]))
        assert performed.trajectory == ref["trajectory"]
        assert [list(p) for p in performed.com_actions] == ref["performed_com_actions"]


def test_performed_drops_consecutive_duplicates_only() -> None:
    performed = Performed()
    run_n, rot_w = (Command.RUN, Compass.NORTH), (Command.ROTATE, Compass.WEST)
    for pair in [(Command.START, None), run_n, run_n, (Command.STOP, None), run_n, rot_w,
                 (Command.RUN, Compass.WEST), (Command.BALANCE, None), (Command.RUN, Compass.WEST)]:
        performed.record(pair)
    assert performed.com_actions == [("START", None), ("RUN", "NORTH"), ("STOP", None),
                                     ("RUN", "NORTH"), ("ROTATE", "WEST"), ("RUN", "WEST"),
                                     ("BALANCE", None), ("RUN", "WEST")]
    assert performed.trajectory == ["NORTH", "WEST"]


def test_a_decision_every_cycle_and_a_snapshot_whenever_the_tree_changes() -> None:
    events: list = []
    result, _ = run_kinematic(MAZE_1, SWEN, events=events)
    decisions = [e for e in events if isinstance(e, Decision)]
    snapshots = [e for e in events if isinstance(e, TreeSnapshot)]
    assert len(decisions) == result.cycles
    seqs = [d.seq for d in decisions]
    assert seqs == sorted(set(seqs))  # every cycle consumes at least one frame
    assert {d.mode for d in decisions} == {Mode.EXPLORING, Mode.ESCAPING}  # the tree search's two
    assert {d.state for d in decisions} <= {s.name for s in State}
    assert {d.position for d in decisions} <= {p.name for p in Position}
    assert all(c[0] in Command.__members__ for d in decisions for c in d.candidates)
    pairs = [(s.tree_dict, s.current) for s in snapshots]
    assert all(a != b for a, b in zip(pairs, pairs[1:]))
    assert snapshots[0].tree_dict == {"root": {}}
    assert snapshots[-1].tree_dict == result.tree_dict and snapshots[-1].current == "FINAL"


def test_the_gate_seen_during_a_primitive_ends_the_run_at_the_next_cycle() -> None:
    body = FakeBody(readings=lambda b: (None, None if b.travelled_m > 0.5 else 0.195, 0.195),
                    gate=lambda b: 0.55 < b.travelled_m < 0.57)
    ctl = Controller(config=SWEN)
    sent = drive(ctl, body)
    result = ctl.result
    assert result is not None and result.solved and result.failure is None
    assert result.tree_dict == {"root": {"FINAL": "(M , N , F)"}, "FINAL": {}}
    assert result.number_of_nodes == 2
    assert result.performed_com_actions[-1] == ("GO_TO_JUNCTION", "NORTH")
    assert sent[-1] == (0.0, 0.0) and ctl.step(body.frame()) == (0.0, 0.0)


def test_hot_reload_applies_from_the_next_cycle() -> None:
    ctl = Controller(config=ControllerConfig(speed=8.0))
    body = FakeBody(readings=lambda b: CORRIDOR)
    for _ in range(5):
        wheels = ctl.step(body.frame())
        body.apply(*wheels)
    assert wheels == pytest.approx((8.0, 8.0))
    ctl.configure(ControllerConfig(speed=5.0))
    assert ctl.step(body.frame()) == pytest.approx((5.0, 5.0))
    assert ctl.config.speed == 5.0


def test_refused_configurations() -> None:
    ctl = Controller(config=ControllerConfig())
    with pytest.raises(ValueError, match="^route: compass point 'X' is not one of"):
        ctl.configure(ControllerConfig(intelligence="high", route=["NORTH", "X"]))
    with pytest.raises(ValueError, match="priority_list NORTH, NORTH, EAST, SOUTH must name each"):
        Controller(config=ControllerConfig(priority_list=["NORTH", "NORTH", "EAST", "SOUTH"]))
    with pytest.raises(ValueError, match="'UP'"):
        Controller(config=ControllerConfig(priority_list=["UP", "NORTH", "EAST", "SOUTH"]))


def test_mid_is_seeded_and_reproducible() -> None:
    def run(seed: int):
        config = msgspec.structs.replace(SWEN, intelligence="mid", seed=seed)
        result, contacts = run_kinematic(MAZE_1, config)
        assert result.solved and contacts == 0
        return result.tree_dict, result.trajectory
    assert run(1) == run(1)
    assert len({json.dumps(run(seed)) for seed in range(4)}) > 1


# --- failure paths: wheels stop, solved False, a one-line reason -----------------------------

def _failed(ctl: Controller, sent: list, reason: str) -> None:
    assert ctl.finished and ctl.result is not None
    assert ctl.result.solved is False
    assert ctl.result.failure == reason and "\n" not in reason
    assert sent[-1] == (0.0, 0.0)


def test_stuck_at_the_start() -> None:
    ctl = Controller(config=SWEN)
    sent = drive(ctl, FakeBody(readings=lambda b: WALLED))
    _failed(ctl, sent, "stuck at the start: walls in front, left and right")
    assert ctl.result.rotations == 1


def test_no_action_available_when_walled_in_at_the_root() -> None:
    ctl = Controller(config=SWEN)
    sent = drive(ctl, FakeBody(readings=lambda b: CORRIDOR if b.seq < 2 else WALLED))
    _failed(ctl, sent, "no action available: walled in at the start")


def test_escaping_error() -> None:
    ctl = Controller(config=SWEN)
    ctl.status = Status(state=State.SENSING, position=Position.JUNCTION, mode=Mode.ESCAPING)
    tree = ctl.tree
    tree.update_exploring([Compass.NORTH], Compass.NORTH, heading=Compass.NORTH)
    tree.update_exploring([Compass.EAST], None, heading=Compass.NORTH)
    tree.current.children[next(iter(tree.current.children))].type = NodeType.EXPLORED
    sent = drive(ctl, FakeBody(readings=lambda b: (None, 0.195, None)))
    _failed(ctl, sent, "escaping error: node M_n2 has no child toward SOUTH")


def test_max_rotation_attempts() -> None:
    ctl = Controller(config=msgspec.structs.replace(SWEN, max_rot_attempts=2))
    sent = drive(ctl, FakeBody(readings=lambda b: (None, 0.195, None), spin_gain=0.0))
    _failed(ctl, sent, "max rotation attempts (2) reached turning to EAST")


def test_maze_fully_explored_without_an_exit() -> None:
    maze_1 = build_world(load_maze(MAZE_1))
    world = dataclasses.replace(  # the exit gap walled up, the gate out of reach
        maze_1, wall_boxes=np.vstack([maze_1.wall_boxes, maze_1.gate_box]),
        gate_box=np.array([-9.0, -9.0, -8.0, -8.0]))
    result, contacts = run_kinematic(MAZE_1, SWEN, world=world)
    assert (result.solved, result.failure) == (False, "maze fully explored, no exit")
    labels = [label for kids in result.tree_dict.values() for label in kids.values()]
    assert labels and all(label.endswith("D)") for label in labels)
    assert result.number_of_dead_end == result.number_of_nodes - 1  # all but the root
    assert contacts == 0


def test_robot_time_budget() -> None:
    result, _ = run_kinematic(MAZE_1, msgspec.structs.replace(SWEN, time_budget_s=5.0))
    assert (result.solved, result.failure) == (False, "robot-time budget of 5 s exceeded")
    assert result.t_s == pytest.approx(5.05)


def test_abort_stops_at_the_next_step() -> None:
    ctl = Controller(config=SWEN)
    body = FakeBody(readings=lambda b: CORRIDOR)
    for _ in range(6):
        body.apply(*ctl.step(body.frame()))
    assert ctl.step(body.frame()) != (0.0, 0.0)
    ctl.abort("operator stop")
    assert ctl.step(body.frame()) == (0.0, 0.0)
    _failed(ctl, [(0.0, 0.0)], "aborted: operator stop")
    assert ctl.step(body.frame()) == (0.0, 0.0)
