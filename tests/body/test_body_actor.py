"""Every registered body kind as a real actor process over Zenoh, driven by a test driver."""

from __future__ import annotations

import threading
import time

import pytest
import zenoh

from actors.body.actor import TRUTH_BATCH_S
from actors.body.registry import body_kinds, get_body
from bridge import messages as m
from bridge.keys import Keys
from tests.conftest import MAZE_1, wait_for

LOCKSTEP_KINDS = [k for k in body_kinds() if get_body(k).lockstep]
"""Bodies that can be driven tick by tick (the real car runs in real time only)."""
TOLERANCE_M = {"kinematic": 0.001, "pybullet": 0.01}
TOLERANCE_DEG = {"kinematic": 1e-6, "pybullet": 3.0}


class Driver:
    """Answers each frame with the wheel command script(frame) returns, in lockstep."""

    def __init__(self, *, session: zenoh.Session, keys: Keys, script, limit: int) -> None:  # type: ignore[no-untyped-def]
        self.frames: list[m.Frame] = []
        self.frame_times: list[float] = []
        """When each frame came (time.monotonic())."""
        self.truths: list[m.Truth] = []
        self.done = threading.Event()
        self._script = script
        self._limit = limit
        self._pub = session.declare_publisher(keys.topic("wheels"))
        self._subs = [
            session.declare_subscriber(keys.topic("frame"), self._on_frame),
            session.declare_subscriber(keys.topic("truth"), lambda s: self.truths.extend(m.decode(s.payload.to_bytes(), m.TruthBatch).truths)),
        ]

    def _on_frame(self, sample: zenoh.Sample) -> None:
        frame = m.decode(sample.payload.to_bytes(), m.Frame)
        if self.frames and frame.seq == self.frames[-1].seq:
            return  # a re-published frame: the answer is on its way
        self.frames.append(frame)
        self.frame_times.append(time.monotonic())
        if len(self.frames) >= self._limit:
            self.done.set()
            return
        left, right = self._script(frame)
        self._pub.put(m.encode(m.WheelCommand(seq=frame.seq, left_rad_s=left, right_rad_s=right)))

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._pub.undeclare()


def drive(spawn, hub, keys, kind: str, script, limit: int) -> Driver:  # type: ignore[no-untyped-def]
    driver = Driver(session=hub, keys=keys, script=script, limit=limit)
    body = spawn("actors.body", "--kind", kind, "--maze", str(MAZE_1))
    assert driver.done.wait(90), f"{kind}: only {len(driver.frames)} frames"
    body.terminate()
    body.wait(10)
    driver.close()
    return driver


@pytest.mark.parametrize("kind", LOCKSTEP_KINDS)
def test_front_wall_appears_where_the_geometry_says(spawn, hub, keys, kind: str) -> None:
    # Maze_1's start (7,0) faces north up a 3-cell corridor... the first wall ahead is where the
    # map says: the front reading turns from None (open) to 0.40 m when the sensor is 0.40 m away.
    from world.geometry import build_world
    from world.maze_file import load_maze

    world = build_world(load_maze(MAZE_1))
    driver = drive(spawn, hub, keys, kind, lambda f: (5.0, 5.0), limit=120)
    first = next(i for i, f in enumerate(driver.frames) if f.front_m is not None)
    truth = next(t for t in driver.truths if t.seq == first)
    # The wall face ahead along the corridor centre line, from the body's own ground truth.
    x0, y0, _ = world.start_pose
    boxes = world.wall_boxes
    ahead = boxes[(boxes[:, 0] <= x0) & (boxes[:, 2] >= x0) & (boxes[:, 1] > y0)]
    wall_y = ahead[:, 1].min()
    sensor_y = truth.y_m + 0.10
    assert driver.frames[first].front_m == pytest.approx(wall_y - sensor_y, abs=TOLERANCE_M[kind])
    assert driver.frames[first].front_m <= 0.40 + TOLERANCE_M[kind]
    step_m = 5.0 * 0.034 * 0.05
    assert wall_y - sensor_y > 0.40 - step_m - TOLERANCE_M[kind]


@pytest.mark.parametrize("kind", LOCKSTEP_KINDS)
def test_truths_come_in_batches_and_all_of_them_once_the_answers_stop(spawn, hub, keys, kind: str) -> None:
    # Every frame's truth once and in order, one message per TRUTH_BATCH_S of the run's wall time
    # (far fewer than frames, however fast or slow the machine makes the frames); when the
    # answers stop (the run is over), the truth of the frame left waiting follows at once, not a
    # batch later.
    batches: list[m.TruthBatch] = []
    sub = hub.declare_subscriber(keys.topic("truth"), lambda s: batches.append(m.decode(s.payload.to_bytes(), m.TruthBatch)))
    driver = Driver(session=hub, keys=keys, script=lambda f: (5.0, 5.0), limit=300)
    body = spawn("actors.body", "--kind", kind, "--maze", str(MAZE_1))
    try:
        assert driver.done.wait(90), f"{kind}: only {len(driver.frames)} frames"
        run_s = driver.frame_times[-1] - driver.frame_times[0]
        waiting = driver.frames[-1].seq  # never answered
        assert wait_for(lambda: bool(driver.truths) and driver.truths[-1].seq >= waiting, timeout_s=0.5), \
            f"the newest truth is of frame {driver.truths[-1].seq if driver.truths else None}, not {waiting}"
    finally:
        body.terminate()
        body.wait(10)
        driver.close()
        sub.undeclare()
    assert [t.seq for t in driver.truths] == list(range(waiting + 1))
    # + 3: the batch under way at either end and the one sent when the answers stopped
    assert 1 <= len(batches) <= run_s / TRUTH_BATCH_S + 3, (len(batches), run_s)


@pytest.mark.parametrize("kind", LOCKSTEP_KINDS)
def test_a_spin_turns_by_the_commanded_angle(spawn, hub, keys, kind: str) -> None:
    # Spin left at yaw rate 1 rad/s for 30 periods (1.5 rad = 85.9 degrees), then stop.
    from world.robot_model import FREENOVE_4WD

    left, right = FREENOVE_4WD.wheels_for_twist(0.0, 1.0)
    driver = drive(spawn, hub, keys, kind, lambda f: (left, right) if f.seq < 30 else (0.0, 0.0), limit=60)
    turned = driver.frames[-1].yaw_deg - driver.frames[0].yaw_deg
    if kind == "kinematic":
        assert turned == pytest.approx(85.943669, abs=TOLERANCE_DEG[kind])
    else:
        assert turned > 30.0  # physics slips; the controller closes the loop on yaw


@pytest.mark.parametrize("kind", LOCKSTEP_KINDS)
def test_driving_into_a_wall_is_a_contact(spawn, hub, keys, kind: str) -> None:
    driver = drive(spawn, hub, keys, kind, lambda f: (8.0, 8.0), limit=200)
    assert driver.truths[-1].contacts >= 1
    assert driver.truths[0].contacts == 0


@pytest.mark.parametrize("kind", LOCKSTEP_KINDS)
def test_lockstep_runs_are_bit_for_bit_repeatable(spawn, hub, keys, kind: str) -> None:
    def script(f: m.Frame) -> tuple[float, float]:
        return (6.0, 6.0) if f.seq < 40 else (2.0, -2.0)

    a = drive(spawn, hub, keys, kind, script, limit=80)
    b = drive(spawn, hub, keys, kind, script, limit=80)
    assert [m.encode(f) for f in a.frames] == [m.encode(f) for f in b.frames]


@pytest.mark.parametrize("kind", LOCKSTEP_KINDS)
def test_the_answer_to_frame_k_acts_from_period_k_plus_1_as_in_process(spawn, hub, keys, kind: str) -> None:
    # One period of actuation latency (actors.body.lockstep): a drive answering frame 0 only
    # moves the robot between frames 1 and 2; and the run over Zenoh is the in-process run.
    from actors.body.lockstep import DelayedWheels, frame_of
    from world.geometry import build_world
    from world.maze_file import load_maze

    def script(f: m.Frame) -> tuple[float, float]:
        return (6.0, 6.0) if f.seq in (0, 10) else (0.0, 0.0)

    driver = drive(spawn, hub, keys, kind, script, limit=20)
    ys = {t.seq: t.y_m for t in driver.truths}
    assert ys[1] == pytest.approx(ys[0], abs=1e-5) and ys[2] > ys[1] + 0.005
    assert ys[11] == pytest.approx(ys[10], abs=1e-4) and ys[12] > ys[11] + 0.005

    core = get_body(kind).make(world=build_world(load_maze(MAZE_1)), noise_sigma_m=0.0, seed=0)
    try:
        wheels, frames = DelayedWheels(core=core), []
        for seq in range(len(driver.frames)):
            frames.append(frame_of(core, seq))
            wheels.step(script(frames[-1]))
    finally:
        core.close()
    assert [m.encode(f) for f in frames] == [m.encode(f) for f in driver.frames]


def test_a_failing_wheel_handler_is_a_counted_drop_not_a_dead_thread(caplog: pytest.LogCaptureFixture) -> None:
    """Whatever the body's command handler raises reaches the runtime as Rejected: the sample is
    counted as dropped and logged rate-limited, and the lockstep thread that took it goes on."""
    import logging

    from actors.body.actor import refusing
    from bridge.dispatch import Rejected

    taken: list[m.WheelCommand] = []

    def handler(cmd: m.WheelCommand) -> None:
        if cmd.seq == 2:
            raise KeyError("no such wheel")
        if cmd.seq == 3:
            raise Rejected("out of range left_rad_s: 99.0")
        taken.append(cmd)

    guarded = refusing(handler, log=logging.getLogger("body"))
    outcomes = []
    for seq in range(1, 5):
        try:
            guarded(m.WheelCommand(seq=seq, left_rad_s=1.0, right_rad_s=1.0))
            outcomes.append("taken")
        except Rejected as exc:
            outcomes.append(str(exc))
    assert outcomes == ["taken", "handler failed: KeyError: 'no such wheel'", "out of range left_rad_s: 99.0", "taken"]
    assert [cmd.seq for cmd in taken] == [1, 4]
