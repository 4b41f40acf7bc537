"""control_policy branch by branch, and decision_making_policy."""

from __future__ import annotations

import pytest

from actors.controller.enums import ControllerFailure, NodeType
from world.enums import Command, Compass, Mode, Position, State
from actors.controller.policy import DecisionMaker, Route, Status, control_policy
from actors.controller.tree import Tree
from bridge.messages import ControllerConfig, Frame

N, S, E, W = Compass.NORTH, Compass.SOUTH, Compass.EAST, Compass.WEST
CFG = ControllerConfig()
WALL, NEAR, CLOSE = 0.195, 0.15, 0.10  # side walls centred; a front wall under safe_dist; too close


def frame(front: float | None, left: float | None, right: float | None, yaw: float = 90.0) -> Frame:
    return Frame(seq=0, t_s=0.0, front_m=front, left_m=left, right_m=right, yaw_deg=yaw)


def status(state: State, position: Position, mode: Mode = Mode.EXPLORING) -> Status:
    return Status(state=state, position=position, mode=mode)


def policy(st: Status, fr: Frame, tree: Tree | None = None, config: ControllerConfig = CFG):
    return control_policy(st, fr, tree or Tree(), config)


# --- 1. auto-balancing --------------------------------------------------------------------

def test_a_side_too_close_saves_the_triple_and_offers_only_balance() -> None:
    st = status(State.RUNNING, Position.CORRIDOR, Mode.ESCAPING)
    assert policy(st, frame(None, CLOSE, 0.29)) == ([], [(Command.BALANCE, None)])
    assert st.state is State.BALANCING
    assert st.saved == (State.RUNNING, Position.CORRIDOR, Mode.ESCAPING)
    policy(st, frame(None, CLOSE, 0.29))  # still close: the saved triple is kept
    assert st.saved == (State.RUNNING, Position.CORRIDOR, Mode.ESCAPING)


def test_once_clear_the_saved_triple_is_restored_and_the_policy_goes_on() -> None:
    st = status(State.RUNNING, Position.CORRIDOR)
    policy(st, frame(None, CLOSE, 0.29))
    assert policy(st, frame(None, WALL, WALL)) == ([N], [(Command.RUN, N)])
    assert (st.state, st.position, st.saved) == (State.RUNNING, Position.CORRIDOR, None)


def test_no_balancing_when_it_is_off() -> None:
    st = status(State.RUNNING, Position.CORRIDOR)
    off = ControllerConfig(auto_balancing=False)
    assert policy(st, frame(None, CLOSE, 0.29), config=off)[1] == [(Command.RUN, N)]


# --- 2./3. start ---------------------------------------------------------------------------

@pytest.mark.parametrize(("left", "right"), [(WALL, WALL), (None, None)])
def test_start_front_open_and_sides_alike_is_initial(left, right) -> None:
    st = status(State.STARTING, Position.UNKNOWN)
    assert policy(st, frame(None, left, right)) == ([], [(Command.START, None)])
    assert st.position is Position.INITIAL and st.state is State.STARTING


@pytest.mark.parametrize(("left", "right", "target"), [(WALL, None, E), (None, WALL, W)])
def test_start_one_side_wall_turns_it_behind(left, right, target) -> None:
    st = status(State.STARTING, Position.UNKNOWN)
    assert policy(st, frame(None, left, right)) == ([], [(Command.ROTATE, target)])
    assert st.position is Position.UNKNOWN


def test_start_front_wall_turns_round_and_twice_walled_in_is_stuck() -> None:
    st = status(State.STARTING, Position.UNKNOWN)
    assert policy(st, frame(NEAR, None, WALL)) == ([], [(Command.ROTATE, S)])
    assert not st.walled_in_once
    assert policy(st, frame(NEAR, WALL, WALL)) == ([], [(Command.ROTATE, S)])
    assert st.walled_in_once
    with pytest.raises(ControllerFailure, match="stuck at the start"):
        policy(st, frame(NEAR, WALL, WALL))


@pytest.mark.parametrize(("left", "position"), [(WALL, Position.CORRIDOR), (None, Position.JUNCTION)])
def test_initial_starts_sensing_by_the_side_readings(left, position) -> None:
    st = status(State.STARTING, Position.INITIAL)
    assert policy(st, frame(None, left, WALL)) == ([], [(Command.START, None)])
    assert (st.state, st.position) == (State.SENSING, position)


# --- 4. rotation done ----------------------------------------------------------------------

def test_after_a_rotation_run_toward_the_snapped_heading() -> None:
    st = status(State.ROTATING, Position.JUNCTION)
    assert policy(st, frame(None, None, WALL, yaw=178.7)) == ([W], [(Command.RUN, W)])


# --- 5. stopped / sensing ------------------------------------------------------------------

def test_exploring_lists_open_sides_right_left_front() -> None:
    st = status(State.STOPPED, Position.JUNCTION)
    actions, candidates = policy(st, frame(None, None, None))
    assert actions == [E, W, N]
    assert candidates == [(Command.ROTATE, E), (Command.ROTATE, W), (Command.RUN, N)]
    assert st.state is State.SENSING


def test_sensing_front_opens_only_past_safe_dist_plus_the_hysteresis() -> None:
    st = status(State.SENSING, Position.CORRIDOR)
    assert policy(st, frame(0.26, WALL, None))[1] == [(Command.ROTATE, E), (Command.RUN, N)]
    st = status(State.SENSING, Position.CORRIDOR)
    assert policy(st, frame(0.24, WALL, None))[1] == [(Command.ROTATE, E)]  # stopped for it


def test_exploring_dead_end_escapes_back_the_way_the_node_was_entered() -> None:
    tree = Tree()
    tree.update_exploring([E], E, heading=N)
    st = status(State.SENSING, Position.CORRIDOR)
    assert policy(st, frame(NEAR, WALL, WALL, yaw=0.0), tree) == ([], [(Command.ROTATE, W)])
    assert st.mode is Mode.ESCAPING


def test_exploring_dead_end_at_the_root_is_a_failure() -> None:
    st = status(State.SENSING, Position.CORRIDOR)
    with pytest.raises(ControllerFailure, match="no action available"):
        policy(st, frame(NEAR, WALL, WALL))


def test_escaping_offers_the_observed_children_run_if_facing() -> None:
    tree = Tree()
    tree.update_exploring([E, W, N], None, heading=N)
    tree.root.children[next(iter(tree.root.children))].type = NodeType.DEAD_END  # R_n2 (EAST)
    st = status(State.SENSING, Position.JUNCTION, Mode.ESCAPING)
    assert policy(st, frame(None, None, None), tree) == (
        [], [(Command.ROTATE, W), (Command.RUN, N)])


def test_escaping_without_observed_children_backtracks() -> None:
    tree = Tree()
    tree.update_exploring([N], N, heading=N)
    tree.update_exploring([W], W, heading=N)
    tree.update_escaping(E)  # L_n3 dead end, current M_n2
    st = status(State.SENSING, Position.JUNCTION, Mode.ESCAPING)
    assert policy(st, frame(None, None, WALL, yaw=0.0), tree) == ([], [(Command.ROTATE, S)])


def test_escaping_at_the_root_with_nothing_left_is_fully_explored() -> None:
    tree = Tree()
    tree.update_exploring([N], N, heading=N)
    tree.update_escaping(S)
    st = status(State.SENSING, Position.CORRIDOR, Mode.ESCAPING)
    with pytest.raises(ControllerFailure, match="maze fully explored, no exit"):
        policy(st, frame(NEAR, WALL, WALL, yaw=-90.0), tree)


# --- 6. running ----------------------------------------------------------------------------

def test_running_escaping_onto_an_observed_node_explores_again() -> None:
    tree = Tree()
    tree.update_exploring([N], N, heading=N)
    st = status(State.RUNNING, Position.CORRIDOR, Mode.ESCAPING)
    policy(st, frame(None, WALL, WALL), tree)
    assert st.mode is Mode.EXPLORING


def test_running_escaping_over_explored_ground_keeps_escaping() -> None:
    st = status(State.RUNNING, Position.CORRIDOR, Mode.ESCAPING)
    tree = Tree()
    tree.update_exploring([], None, heading=N)  # root EXPLORED
    policy(st, frame(None, WALL, WALL), tree)
    assert st.mode is Mode.ESCAPING


@pytest.mark.parametrize(("left", "right"), [(None, WALL), (WALL, None), (None, None)])
def test_corridor_side_opening_goes_to_the_junction(left, right) -> None:
    st = status(State.RUNNING, Position.CORRIDOR)
    assert policy(st, frame(None, left, right)) == ([N], [(Command.GO_TO_JUNCTION, N)])


def test_corridor_front_clear_runs_and_near_wall_stops() -> None:
    st = status(State.RUNNING, Position.CORRIDOR)
    assert policy(st, frame(0.21, WALL, WALL))[1] == [(Command.RUN, N)]
    assert policy(st, frame(0.19, WALL, WALL)) == ([], [(Command.STOP, None)])


def test_junction_ignores_open_sides_until_both_are_walls_again() -> None:
    st = status(State.RUNNING, Position.JUNCTION)
    assert policy(st, frame(None, None, WALL))[1] == [(Command.RUN, N)]
    assert st.position is Position.JUNCTION
    assert policy(st, frame(0.19, None, WALL))[1] == [(Command.STOP, None)]
    assert policy(st, frame(None, WALL, WALL))[1] == [(Command.RUN, N)]
    assert st.position is Position.CORRIDOR
    assert policy(st, frame(None, None, WALL))[1] == [(Command.GO_TO_JUNCTION, N)]


# --- decision_making_policy ----------------------------------------------------------------

SWEN = [S, W, E, N]


def test_a_single_candidate_is_taken_whatever_the_priority() -> None:
    pick = DecisionMaker(seed=0).decide([(Command.RUN, N)], priority=[S, W],
                                        intelligence="low", sensing=True)
    assert pick == (Command.RUN, N)


def test_low_walks_the_priority_list() -> None:
    dm = DecisionMaker(seed=0)
    cands = [(Command.ROTATE, E), (Command.ROTATE, W), (Command.RUN, N)]
    assert dm.decide(cands, priority=SWEN, intelligence="low", sensing=True) == (Command.ROTATE, W)
    assert dm.decide(cands, priority=[N, E, W, S], intelligence="low", sensing=True) == (Command.RUN, N)


def test_no_matching_candidate_is_no_action_available() -> None:
    dm = DecisionMaker(seed=0)
    with pytest.raises(ControllerFailure, match="no action available"):
        dm.decide([], priority=SWEN, intelligence="low", sensing=True)
    with pytest.raises(ControllerFailure, match=r"no action available among \[\[ROTATE, EAST\]"):
        dm.decide([(Command.ROTATE, E), (Command.RUN, N)], priority=[S, W],
                  intelligence="low", sensing=True)


def _mid_choices(seed: int) -> list:
    dm = DecisionMaker(seed=seed)
    cands = [(Command.ROTATE, E), (Command.ROTATE, W), (Command.RUN, N)]
    return [dm.decide(cands, priority=SWEN, intelligence="mid", sensing=True) for _ in range(40)]


def test_mid_is_reproducible_from_its_seed_and_varies() -> None:
    a = _mid_choices(7)
    assert a == _mid_choices(7)
    assert len(set(a)) == 3  # every candidate gets picked by some permutation
    assert a != _mid_choices(8)


def test_mid_uses_the_fixed_list_outside_sensing() -> None:
    dm = DecisionMaker(seed=3)
    cands = [(Command.ROTATE, E), (Command.ROTATE, W)]
    picks = {dm.decide(cands, priority=SWEN, intelligence="mid", sensing=False) for _ in range(20)}
    assert picks == {(Command.ROTATE, W)}


def test_route_takes_its_next_action_among_the_candidates() -> None:
    route = Route(actions=[N, W])
    assert route.take([(Command.ROTATE, E), (Command.RUN, N)]) == (Command.RUN, N)
    assert route.take([(Command.ROTATE, W)]) == (Command.ROTATE, W)
    assert route.step == 2 and route.active


def test_route_says_why_it_cannot_go_on() -> None:
    route = Route(actions=[N, W])
    corner = [(Command.ROTATE, E)]
    assert route.take(corner) is None and route.step == 0
    assert route.why_not(corner) == "action 1 of 2 is NORTH but the open sides are EAST"
    route.take([(Command.RUN, N)])
    route.take([(Command.RUN, W)])
    assert route.take(corner) is None
    assert route.why_not(corner) == "all 2 actions followed and the exit not reached"
    assert not Route(actions=[]).active
