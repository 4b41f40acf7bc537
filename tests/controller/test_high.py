"""Intelligence high in process on the kinematic body: a known route is followed straight to the
exit with only the FINAL branch in the tree; a route that does not fit is dropped and the run
goes on as low; without a route high is low."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import msgspec
import pytest

from actors.agent.store import final_route
from actors.controller.core import Controller
from actors.controller.enums import Compass, NodeType, Slot
from actors.controller.tree import parse_edges
from bridge.messages import ControllerConfig
from controller_helpers import MAZE_1, FakeBody, run_kinematic, run_kinematic_sim
from world.geometry import build_world
from world.maze_file import load_maze

SWEN = ControllerConfig(speed=10.0, priority_list=["SOUTH", "WEST", "EAST", "NORTH"])
CORNER_CUT_M = 0.07
"""Cell centre (0.235 m from the front wall) minus where a corner stop leaves the robot's
centre (safe_dist 0.20 + the front sensor's 0.10 m mount)."""
GATE_LEAD_M = 0.2
"""Half a pitch (the path's end beyond the exit cell's centre) minus half the robot's length."""


@pytest.fixture(scope="module")
def swen_route(reference_runs: dict[str, Any]) -> list[str]:
    return final_route(reference_runs["Maze_1_SWEN_0"]["tree_dict"])


def _high(route: list[str]) -> ControllerConfig:
    return msgspec.structs.replace(SWEN, intelligence="high", route=route)


def _chain(tree_dict: dict[str, dict[str, str]]) -> list[str]:
    """The node names root -> leaf, asserting that every node has at most one child."""
    names, node = ["root"], "root"
    while tree_dict[node]:
        assert len(tree_dict[node]) == 1, f"{node} has siblings: {tree_dict[node]}"
        (node,) = tree_dict[node]
        names.append(node)
    return names


def test_high_follows_the_known_route_straight_to_the_exit(swen_route: list[str]) -> None:
    result, sim = run_kinematic_sim(MAZE_1, _high(swen_route))
    assert (result.solved, result.failure) == (True, None)
    assert result.number_of_dead_end == 0
    chain = _chain(result.tree_dict)
    assert chain[-1] == "FINAL" and sorted(chain) == sorted(result.tree_dict)  # only the FINAL branch
    assert result.number_of_nodes == len(swen_route) + 1 == 28
    assert all(edge.type in (NodeType.EXPLORED, NodeType.FINAL)
               for kids in parse_edges(result.tree_dict).values() for edge in kids.values())  # no OBSERVED
    assert final_route(result.tree_dict) == swen_route
    shortest_m = build_world(load_maze(MAZE_1)).shortest_path_m()
    distance_m, contacts = sim.truth().distance_m, sim.truth().contacts
    # No detour: at most 5% over the centre-to-centre shortest path. The robot drives a little
    # less than that path: at a corner it stops at safe_dist, under CORNER_CUT_M before the
    # cell centre, and the gate sees its nose, under GATE_LEAD_M before the path's end.
    turns = sum(a != b for a, b in zip(["NORTH", *swen_route], swen_route))
    assert shortest_m - turns * CORNER_CUT_M - GATE_LEAD_M <= distance_m <= 1.05 * shortest_m
    assert contacts == 0 and result.balance_events == 0


def test_high_without_a_route_is_low_and_low_ignores_a_route(reference_runs: dict[str, Any],
                                                             swen_route: list[str]) -> None:
    ref = reference_runs["Maze_1_SWEN_0"]["tree_dict"]
    assert run_kinematic(MAZE_1, _high([]))[0].tree_dict == ref
    low_with_route = msgspec.structs.replace(SWEN, route=swen_route)
    assert run_kinematic(MAZE_1, low_with_route)[0].tree_dict == ref


@pytest.mark.parametrize(("case", "edit", "reason"), [
    ("impossible", lambda r: r[:4] + ["EAST"] + r[5:], "action 5 of 27 is EAST but the open sides"),
    # SWEN's dead-end branch L_n5 -> R_n6 -> R_n7 (a leaf)
    ("dead end", lambda r: r[:2] + ["SOUTH", "WEST", "NORTH"] + r[2:], "it led into a dead end"),
    ("exhausted", lambda r: r[:6], "all 6 actions followed and the exit not reached"),
])
def test_a_route_that_does_not_fit_is_dropped_and_the_run_goes_on_as_low(
        swen_route: list[str], caplog: pytest.LogCaptureFixture, case: str,
        edit: Callable[[list[str]], list[str]], reason: str) -> None:
    route = edit(list(swen_route))
    with caplog.at_level(logging.WARNING, logger="controller"):
        result, contacts = run_kinematic(MAZE_1, _high(route))
    dropped = [r.getMessage() for r in caplog.records if "ROUTE DROPPED" in r.getMessage()]
    assert len(dropped) == 1 and reason in dropped[0], dropped
    assert (result.solved, result.failure) == (True, None)
    assert final_route(result.tree_dict) == swen_route  # Maze_1 is perfect: one way out
    assert contacts == 0
    if case == "dead end":
        assert result.number_of_dead_end >= 1


def test_the_unfollowed_sides_are_in_the_tree_once_the_route_is_dropped(swen_route: list[str]) -> None:
    """Dropped after the first three actions: the junction the route passed (L_n3, where S is
    open too) gets its OBSERVED side back, so the low exploration can still use it."""
    result, _ = run_kinematic(MAZE_1, _high(swen_route[:3] + ["EAST"]))
    assert result.solved
    edges = [edge for kids in parse_edges(result.tree_dict).values() for edge in kids.values()]
    assert any(edge.slot is Slot.LEFT and edge.action is Compass.SOUTH for edge in edges)


def test_a_reload_to_another_intelligence_drops_the_route() -> None:
    ctl = Controller(config=_high(["NORTH", "WEST"]))
    body = FakeBody(readings=lambda b: (None, 0.195, 0.195))
    for _ in range(5):
        body.apply(*ctl.step(body.frame()))
    assert ctl.route.active
    ctl.configure(msgspec.structs.replace(SWEN, intelligence="low"))
    ctl.step(body.frame())
    assert not ctl.route.active


def test_a_bad_route_is_refused_in_one_line() -> None:
    with pytest.raises(ValueError, match=r"^route: compass point 'UP' is not one of"):
        Controller(config=_high(["NORTH", "UP"]))
