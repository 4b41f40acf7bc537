"""The actor runtime with real processes and a real Zenoh session on loopback."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import zenoh

from bridge import messages as m
from bridge.actor import OBSERVER_NICE
from bridge.keys import Keys
from tests.conftest import ROOT, alive_tokens, wait_for

TOY = "tests.bridge.toy_actors"


def test_two_actors_exchange_typed_messages(spawn, hub) -> None:
    ponger = spawn(TOY, "ponger", "--no-logger")
    pinger = spawn(TOY, "pinger", "--no-logger", "--count", "300")
    out, _ = pinger.communicate(timeout=30)
    assert pinger.returncode == 0
    assert "300 answered, 0 rejected" in out
    ponger.send_signal(signal.SIGTERM)
    out, _ = ponger.communicate(timeout=5)
    assert ponger.returncode == 0
    accepted = int(out.split("accepted ")[1].split()[0])
    assert accepted >= 300  # every frame arrived typed (re-sent frames may add a few)


def test_liveliness_token_appears_and_vanishes_within_1s_of_sigkill(spawn, hub, keys: Keys) -> None:
    proc = spawn(TOY, "sleeper", "--no-logger", "--name", "body")
    assert wait_for(lambda: "body" in alive_tokens(hub, keys), timeout_s=10)
    gone: list[float] = []
    sub = hub.liveliness().declare_subscriber(
        keys.alive("body"), lambda s: gone.append(time.monotonic()) if s.kind == zenoh.SampleKind.DELETE else None
    )
    killed_at = time.monotonic()
    proc.kill()
    assert wait_for(lambda: gone, timeout_s=3)
    assert gone[0] - killed_at < 1.0
    sub.undeclare()


def test_malformed_payloads_are_dropped_and_the_actor_keeps_running(spawn, hub, keys: Keys) -> None:
    ponger = spawn(TOY, "ponger", "--no-logger")
    answers: list[m.WheelCommand] = []
    sub = hub.declare_subscriber(keys.topic("wheels"), lambda s: answers.append(m.decode(s.payload.to_bytes(), m.WheelCommand)))
    assert wait_for(lambda: "ponger" in alive_tokens(hub, keys))
    good = m.Frame(seq=7, t_s=0.0, front_m=None, left_m=None, right_m=None, yaw_deg=0.0)
    bad = [b"garbage", b"{}", b'{"type":"Frame","seq":"x"}', m.encode(m.Heartbeat(actor="x", seq=1, period_s=1.0)),
           m.encode(good).replace(b'"v":1', b'"v":9')]
    assert wait_for(lambda: (hub.put(keys.topic("frame"), m.encode(good)), answers)[1], timeout_s=10)
    for payload in bad:
        hub.put(keys.topic("frame"), payload)
    answers.clear()
    hub.put(keys.topic("frame"), m.encode(good))
    assert wait_for(lambda: answers, timeout_s=5), "the actor stopped answering after malformed input"
    assert ponger.poll() is None
    ponger.send_signal(signal.SIGTERM)
    out, err = ponger.communicate(timeout=5)
    assert f"rejected {len(bad)}" in out
    assert "dropped a message on" in err and "Traceback" not in err
    sub.undeclare()


def test_sigterm_and_sigint_stop_an_actor_cleanly_within_2s(spawn, hub, keys: Keys) -> None:
    for sig in (signal.SIGTERM, signal.SIGINT):
        proc = spawn(TOY, "sleeper", "--no-logger")
        assert wait_for(lambda: "sleeper" in alive_tokens(hub, keys))
        t0 = time.monotonic()
        proc.send_signal(sig)
        proc.wait(5)
        assert time.monotonic() - t0 < 2.0
        assert proc.returncode == 0
        assert wait_for(lambda: "sleeper" not in alive_tokens(hub, keys), timeout_s=2)


def test_a_batched_topic_hands_every_sample_in_order_to_the_loop_in_few_wakeups(spawn, hub, keys: Keys) -> None:
    """1000 decisions at about 1 kHz reach the handler, in order, on the event loop, in batches (the
    loop wakes every 50 ms, not once a sample); drain() takes what is queued at once."""
    batcher = spawn(TOY, "batcher", "--no-logger")
    decision_pub = hub.declare_publisher(keys.topic("decision"))
    stop_pub = hub.declare_publisher(keys.topic("stop"))
    assert batcher.stdout is not None and batcher.stdout.readline().strip() == "batcher: ready"
    time.sleep(0.3)  # its subscription's declaration reaches the hub
    count = 1000
    started = time.perf_counter()
    for seq in range(count):
        decision_pub.put(m.encode(m.Decision(seq=seq, t_s=seq * 0.05, mode="EXPLORING", state="RUNNING",
                                             position="CORRIDOR", candidates=[], chosen=("RUN", "NORTH"), node="root")))
        while time.perf_counter() < started + (seq + 1) / 1000:
            pass
    stop_pub.put(m.encode(m.Abort(reason="done")))
    out, err = batcher.communicate(timeout=10)
    assert batcher.returncode == 0, err
    line = next(l for l in out.splitlines() if " samples, " in l)
    assert f"batcher: {count} samples, in order True, on the loop thread True" in line
    batches = int(line.split(", ")[-1].split()[0])
    assert 5 <= batches <= count // 10, line


def test_a_polled_topic_wait_sleeps_until_a_sample_or_a_wake(spawn, hub, keys: Keys) -> None:
    """Poll.wait() returns with each sample as it comes (a malformed one is rejected, not handled)
    and at wake() from another thread; the wake itself is no sample and no reject."""
    poller = spawn(TOY, "poller", "--no-logger")
    wheels = hub.declare_publisher(keys.topic("wheels"))
    stop = hub.declare_publisher(keys.topic("stop"))
    assert poller.stdout is not None and poller.stdout.readline().strip() == "poller: ready"
    assert wait_for(lambda: wheels.matching_status.matching and stop.matching_status.matching, timeout_s=5)
    wheels.put(m.encode(m.WheelCommand(seq=3, left_rad_s=1.0, right_rad_s=1.0)))
    assert poller.stdout.readline().strip() == "poller: [3]"
    wheels.put(b'{"type": "WheelCommand", "seq": "three"}')
    assert poller.stdout.readline().strip() == "poller: woken"  # taken and rejected
    stop.put(m.encode(m.Abort(reason="wake")))
    assert poller.stdout.readline().strip() == "poller: woken"
    wheels.put(m.encode(m.WheelCommand(seq=4, left_rad_s=1.0, right_rad_s=1.0)))
    assert poller.stdout.readline().strip() == "poller: [4]"
    poller.send_signal(signal.SIGTERM)
    out, err = poller.communicate(timeout=5)
    assert poller.returncode == 0, err
    assert out.strip().splitlines()[-1] == "poller: rejected 1"


def test_first_takes_the_next_valid_message_and_then_unsubscribes(spawn, hub, keys: Keys) -> None:
    waiter = spawn(TOY, "waiter", "--no-logger", "--exit-after", "20")
    frames = hub.declare_publisher(keys.topic("frame"))
    assert waiter.stdout is not None and waiter.stdout.readline().strip() == "waiter: ready"
    assert wait_for(lambda: frames.matching_status.matching, timeout_s=5)
    frames.put(b'{"type": "Frame", "seq": "not a number"}')  # not the one: malformed
    frames.put(m.encode(m.Frame(seq=7, t_s=0.35, front_m=None, left_m=0.2, right_m=None, yaw_deg=90.0)))
    assert waiter.stdout.readline().strip() == "waiter: 7"
    assert wait_for(lambda: not frames.matching_status.matching, timeout_s=5)  # its subscription ended
    waiter.send_signal(signal.SIGTERM)
    waiter.communicate(timeout=5)
    assert waiter.returncode == 0


def test_first_gives_up_after_its_timeout(spawn, hub, keys: Keys) -> None:
    waiter = spawn(TOY, "waiter", "--no-logger", "--exit-after", "0.5")
    assert waiter.stdout is not None and waiter.stdout.readline().strip() == "waiter: ready"
    started = time.monotonic()
    assert waiter.stdout.readline().strip() == "waiter: none"
    assert time.monotonic() - started < 3
    waiter.send_signal(signal.SIGTERM)
    waiter.communicate(timeout=5)


def _thread_nices(pid: int) -> list[int]:
    """The nice value of every thread of a process (field 19 of /proc/PID/task/TID/stat)."""
    nices = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            stat = (task / "stat").read_text()
        except OSError:  # a thread that has just ended
            continue
        nices.append(int(stat.rsplit(")", 1)[1].split()[16]))
    return nices


def test_observers_run_below_the_control_loop_every_thread_of_them(spawn, hub, keys: Keys, tmp_path) -> None:
    """The logger and the agent (observers) and every thread of theirs (Zenoh's, and numpy's,
    started at import, before the actor runs) are at nice +OBSERVER_NICE but one, idle until the
    run is over, for the results; the controller (on the control loop) stays at the nice it was
    started with."""
    base = os.getpriority(os.PRIO_PROCESS, 0)
    observers = {
        "logger": spawn("actors.logger", "--log-folder", str(tmp_path / "logs"), "--no-echo"),
        "agent": spawn("actors.agent", "--config", str(ROOT / "config.conf"), "--out", str(tmp_path / "out"),
                       "--body", "kinematic"),  # no body: it waits for one, alive
    }
    controller = spawn("actors.controller", "--severity", "mid")
    assert wait_for(lambda: {*observers, "controller"} <= alive_tokens(hub, keys), timeout_s=30)
    for name, proc in observers.items():
        nices = _thread_nices(proc.pid)
        assert len(nices) >= 3, name  # the event loop and Zenoh's threads
        assert sorted(nices) == [base] + [min(base + OBSERVER_NICE, 19)] * (len(nices) - 1), (name, nices)
    controller_nices = _thread_nices(controller.pid)
    assert len(controller_nices) >= 3
    assert set(controller_nices) == {base}
