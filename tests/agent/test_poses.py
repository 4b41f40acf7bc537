"""PoseLog: every pose in order, and each node where its SENSING frame was, whatever arrives first."""

from __future__ import annotations

from actors.agent.poses import PoseLog
from bridge.messages import Decision, Truth


def truth(seq: int) -> Truth:
    """The truth of frame seq: the robot at x = seq metres."""
    return Truth(seq=seq, t_s=seq * 0.05, x_m=float(seq), y_m=0.5, yaw_deg=90.0, distance_m=float(seq),
                 contacts=0, in_contact=False)


def decision(seq: int, *, state: str, node: str) -> Decision:
    return Decision(seq=seq, t_s=seq * 0.05, mode="EXPLORING", state=state, position="JUNCTION",
                    candidates=[], chosen=("ROTATE", "EAST"), node=node)


def test_a_node_is_placed_at_its_sensing_frame_when_the_truth_comes_after_the_decision() -> None:
    log = PoseLog()
    log.add_truths([truth(k) for k in range(10)])
    log.add_decision(decision(12, state="SENSING", node="M_n1"))  # frame 12's truth is still in the body's batch
    assert log.node_xy == {}
    log.add_truths([truth(k) for k in range(10, 40)])
    assert log.node_xy == {"root": (12.0, 0.5)}  # not the newest pose (39) nor the one at the decision (9)
    assert [p[1] for p in log.poses] == [float(k) for k in range(40)] and log.newest == truth(39)


def test_a_node_is_placed_at_its_sensing_frame_when_the_truth_came_first() -> None:
    log = PoseLog()
    log.add_truths([truth(k) for k in range(50)])
    log.add_decision(decision(20, state="RUNNING", node="root"))
    log.add_decision(decision(30, state="SENSING", node="M_n1"))
    log.add_decision(decision(31, state="RUNNING", node="M_n1"))
    log.add_decision(decision(45, state="SENSING", node="L_n2"))
    assert log.node_xy == {"root": (30.0, 0.5), "M_n1": (45.0, 0.5)}


def test_the_first_sensing_of_a_node_wins() -> None:
    log = PoseLog()
    log.add_truths([truth(k) for k in range(50)])
    log.add_decision(decision(10, state="SENSING", node="M_n1"))
    log.add_decision(decision(20, state="SENSING", node="root"))  # back at the root: sensed again
    log.add_decision(decision(30, state="SENSING", node="R_n2"))
    assert log.node_xy == {"root": (10.0, 0.5), "M_n1": (20.0, 0.5)}


def test_a_lost_truth_places_its_node_at_the_newest_pose_and_finish_places_those_still_waiting() -> None:
    log = PoseLog(recent_frames=8)
    log.add_truths([truth(k) for k in range(100)])
    log.add_decision(decision(50, state="SENSING", node="M_n1"))  # older than the frames kept
    assert log.node_xy == {"root": (99.0, 0.5)}
    log.add_decision(decision(120, state="SENSING", node="L_n2"))  # its truth never comes
    log.finish()
    assert log.node_xy == {"root": (99.0, 0.5), "M_n1": (99.0, 0.5)}


def test_a_body_without_ground_truth_places_nothing() -> None:
    log = PoseLog()
    log.add_decision(decision(0, state="SENSING", node="M_n1"))
    log.finish()
    assert log.node_xy == {} and log.poses == [] and log.newest is None


def test_nothing_is_taken_after_finish() -> None:
    # A real-time body keeps sending while the results are written: they are of the run as it ended.
    log = PoseLog()
    log.add_truths([truth(k) for k in range(10)])
    log.finish()
    log.add_truths([truth(k) for k in range(10, 20)])
    log.add_decision(decision(15, state="SENSING", node="M_n1"))
    assert log.newest == truth(9) and len(log.poses) == 10 and log.node_xy == {}


def test_finish_forgets_the_frames_after_the_result_whether_or_not_they_came_in_time() -> None:
    # The lockstep body senses the frame after the result's before it learns the run is over:
    # its truth may or may not reach the agent before the results, so it must not count.
    on_time, late = PoseLog(), PoseLog()
    on_time.add_truths([truth(k) for k in range(32)])
    late.add_truths([truth(k) for k in range(31)])
    for log in (on_time, late):
        log.finish(until_t_s=truth(30).t_s)
        assert log.newest == truth(30) and [p[1] for p in log.poses] == [float(k) for k in range(31)]
