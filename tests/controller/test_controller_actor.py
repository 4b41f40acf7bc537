"""The controller actor in its own process, on a real Zenoh session on loopback."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading

import zenoh

from bridge import messages as m
from bridge.keys import Keys
from tests.conftest import wait_for


def test_a_frame_is_answered_before_the_records_logged_while_answering_it(spawn, hub, keys: Keys) -> None:
    """The body waits on the answer, not on the log: the records the controller logs while it
    steps a frame (here the first frame's "controller started" and "performing [START, None]")
    reach the network after that frame's wheel command, and all of them do, in order."""
    arrivals: list[tuple[str, object]] = []
    lock = threading.Lock()

    wheels_key, log_key = keys.topic("wheels"), keys.log("controller")

    def on_sample(sample: zenoh.Sample) -> None:  # one subscriber: one callback thread, arrival order
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        with lock:
            if key == wheels_key:
                arrivals.append(("wheels", m.decode(payload, m.WheelCommand).seq))
            elif key == log_key:
                arrivals.append(("log", m.decode(payload, m.LogRecord).message))

    sub = hub.declare_subscriber(keys.all, on_sample)
    logger_token = hub.liveliness().declare_token(keys.alive("logger"))  # the controller publishes its records
    control = hub.declare_publisher(keys.topic("control"))
    frames = hub.declare_publisher(keys.topic("frame"))
    controller = spawn("actors.controller", "--severity", "mid")

    def started() -> bool:  # Start again until it is taken, as the agent does (a repeat is ignored)
        control.put(m.encode(m.Start(config=m.ControllerConfig(), run_id="order")))
        return any(kind == "log" and "run order started" in str(what) for kind, what in arrivals)

    assert wait_for(started, period_s=0.1)
    frames.put(m.encode(m.Frame(seq=0, t_s=0.0, front_m=None, left_m=0.2, right_m=0.2, yaw_deg=90.0)))
    assert wait_for(lambda: any(kind == "log" and str(what).startswith("performing") for kind, what in arrivals))
    controller.send_signal(signal.SIGTERM)
    controller.communicate(timeout=5)
    assert controller.returncode == 0
    logger_token.undeclare()
    sub.undeclare()

    with lock:
        after_start = arrivals[next(k for k, (_, what) in enumerate(arrivals) if "run order started" in str(what)) + 1:]
    assert after_start[0] == ("wheels", 0), after_start
    messages = [str(what) for kind, what in after_start if kind == "log"]
    assert messages[0].startswith("controller started: speed"), messages
    assert messages[1].startswith("performing [START, None]"), messages


def test_a_strategy_no_module_registers_is_refused_at_start_and_on_reload(spawn, hub, keys: Keys) -> None:
    """The wire format's strategy is any text: the controller refuses an unregistered one, at Start
    with a failed result naming the registered ones, on a reload keeping the running run."""
    from actors.controller.strategies import strategy_names

    results: list[m.RunResult] = []
    logs: list[str] = []
    subs = [
        hub.declare_subscriber(keys.topic("result"), lambda s: results.append(m.decode(s.payload.to_bytes(), m.RunResult))),
        hub.declare_subscriber(keys.log("controller"), lambda s: logs.append(m.decode(s.payload.to_bytes(), m.LogRecord).message)),
    ]
    logger_token = hub.liveliness().declare_token(keys.alive("logger"))
    control = hub.declare_publisher(keys.topic("control"))
    spawn("actors.controller", "--severity", "mid")
    bogus = m.ControllerConfig(strategy="bogus")
    refused = f"unknown strategy 'bogus' (registered: {', '.join(strategy_names())})"

    def answered() -> bool:
        control.put(m.encode(m.Start(config=bogus, run_id="bogus")))
        return bool(results)

    assert wait_for(answered, period_s=0.1)
    assert (results[0].solved, results[0].failure) == (False, refused)

    def started() -> bool:
        control.put(m.encode(m.Start(config=m.ControllerConfig(), run_id="tree")))
        return any("run tree started" in line for line in logs)

    assert wait_for(started, period_s=0.1)
    control.put(m.encode(m.Configure(config=bogus)))
    assert wait_for(lambda: any(line == f"configuration refused, keeping the running one: {refused}" for line in logs))
    assert {(r.solved, r.failure) for r in results} == {(False, refused)}  # one per Start sent; none since
    logger_token.undeclare()
    for sub in subs:
        sub.undeclare()


def test_the_controller_starts_without_numpy() -> None:
    """numpy is a tenth of a second of every controller's start-up, and it uses none."""
    check = "import sys, actors.controller.__main__; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
