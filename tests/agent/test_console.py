"""launch's live status line, fed over a real Zenoh session."""

from __future__ import annotations

import zenoh

from actors.agent.console import LiveStatus
from bridge import messages as m
from bridge.keys import Keys
from tests.conftest import wait_for


def test_robot_time_comes_from_the_ground_truth_between_decision_changes(hub: zenoh.Session, keys: Keys) -> None:
    # Decisions are sent when they change: the newest truth batch keeps the robot time moving.
    status = LiveStatus(keys=keys, tty=False)
    status.attach(hub)
    try:
        hub.put(keys.topic("decision"), m.encode(m.Decision(
            seq=20, t_s=1.0, mode="EXPLORING", state="RUNNING", position="CORRIDOR", candidates=[],
            chosen=("RUN", "NORTH"), node="M_n1")))
        assert wait_for(lambda: "robot time     1.0 s" in status.line(), timeout_s=3), status.line()
        hub.put(keys.topic("truth"), m.encode(m.TruthBatch(truths=[m.Truth(
            seq=100, t_s=5.0, x_m=1.0, y_m=2.0, yaw_deg=90.0, distance_m=1.0, contacts=0, in_contact=False)])))
        assert wait_for(lambda: "robot time     5.0 s" in status.line(), timeout_s=3), status.line()
        assert "node M_n1" in status.line()
    finally:
        status.detach()
