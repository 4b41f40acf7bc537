"""Compass arithmetic and the wire form of the shared enumerations."""

from __future__ import annotations

import pytest

from world.enums import Compass, Mode, Position, State, angle_diff_deg, wrap_deg
from bridge import messages as m


def test_compass_values_are_the_report_s() -> None:
    assert [c.value for c in (Compass.NORTH, Compass.SOUTH, Compass.EAST, Compass.WEST)] == [
        90.0, -90.0, 0.0, 180.0]


@pytest.mark.parametrize(("heading", "left", "right", "opposite"), [
    (Compass.NORTH, Compass.WEST, Compass.EAST, Compass.SOUTH),
    (Compass.EAST, Compass.NORTH, Compass.SOUTH, Compass.WEST),
    (Compass.SOUTH, Compass.EAST, Compass.WEST, Compass.NORTH),
    (Compass.WEST, Compass.SOUTH, Compass.NORTH, Compass.EAST),
])
def test_relative_headings(heading: Compass, left: Compass, right: Compass, opposite: Compass) -> None:
    assert (heading.left, heading.right, heading.opposite) == (left, right, opposite)


@pytest.mark.parametrize(("yaw", "nearest"), [
    (0.0, Compass.EAST), (44.0, Compass.EAST), (46.0, Compass.NORTH), (-179.0, Compass.WEST),
    (179.5, Compass.WEST), (-100.0, Compass.SOUTH), (271.0, Compass.SOUTH),
])
def test_nearest_snaps_within_45_degrees(yaw: float, nearest: Compass) -> None:
    assert Compass.nearest(yaw) is nearest


def test_angle_diff_is_the_shortest_signed_rotation() -> None:
    assert angle_diff_deg(90.0, 90.0) == 0.0  # start == target: a plain zero (the original's bug)
    assert angle_diff_deg(180.0, -170.0) == pytest.approx(-10.0)
    assert angle_diff_deg(-90.0, 170.0) == pytest.approx(100.0)
    assert angle_diff_deg(180.0, 0.0) == 180.0
    assert angle_diff_deg(0.0, 180.0) == 180.0


def test_parse_names_and_letters() -> None:
    assert Compass.parse("south") is Compass.SOUTH
    assert Compass.parse("W") is Compass.WEST
    with pytest.raises(ValueError, match="'UP'"):
        Compass.parse("UP")


@pytest.mark.parametrize(("deg", "wrapped"), [(180.0, 180.0), (-180.0, 180.0), (190.0, -170.0), (-540.0, 180.0), (45.0, 45.0)])
def test_wrap_deg(deg: float, wrapped: float) -> None:
    assert wrap_deg(deg) == wrapped


def test_a_decision_carries_its_mode_state_and_position_by_name() -> None:
    decision = m.Decision(seq=3, t_s=0.15, mode=Mode.ESCAPING, state=State.SENSING, position=Position.JUNCTION,
                          candidates=[("ROTATE", "WEST")], chosen=("ROTATE", "WEST"), node="L_n1")
    wire = m.encode(decision)
    assert b'"mode":"ESCAPING","state":"SENSING","position":"JUNCTION"' in wire
    back = m.decode(wire, m.Decision)
    assert isinstance(back, m.Decision)
    assert (back.mode, back.state, back.position) == (Mode.ESCAPING, State.SENSING, Position.JUNCTION)
    assert back.state is State.SENSING


def test_a_decision_with_an_unknown_state_is_refused() -> None:
    wire = m.encode(m.Decision(seq=3, t_s=0.15, mode=Mode.EXPLORING, state=State.RUNNING, position=Position.CORRIDOR,
                               candidates=[], chosen=("RUN", "NORTH"), node="n0")).replace(b'"RUNNING"', b'"DANCING"')
    with pytest.raises(m.SchemaError, match="invalid message"):
        m.decode(wire, m.Decision)
