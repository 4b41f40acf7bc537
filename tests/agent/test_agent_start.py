"""The agent's Start, with real processes and a real Zenoh session on loopback."""

from __future__ import annotations

import signal

from bridge.keys import Keys
from tests.conftest import MAZE_1, ROOT, alive_tokens, wait_for

TOY = "tests.bridge.toy_actors"
SUBSCRIBE_AFTER_S = 1.5
"""How long the stand-in controller, once it sees the agent alive and the body's frames, stays
without a control subscription: an agent that sent Start on seeing it alive has sent it by then."""


def test_start_waits_for_the_controllers_subscription(spawn, hub, keys: Keys, tmp_path) -> None:
    """An actor is alive before it subscribes (it waits for the logger first). The agent sends
    Start once the controller takes control messages, so the first Start reaches it; before,
    that Start was lost and the run began at the repeat, up to START_REPEAT_S later."""
    spawn("actors.logger", "--log-folder", str(tmp_path / "logs"), "--no-echo")
    spawn("actors.body", "--kind", "kinematic", "--maze", str(MAZE_1))
    controller = spawn(TOY, "late_controller", "--name", "controller", "--subscribe-after", str(SUBSCRIBE_AFTER_S))
    agent = spawn("actors.agent", "--config", str(ROOT / "config.conf"), "--out", str(tmp_path / "out"),
                  "--body", "kinematic")
    assert wait_for(lambda: {"logger", "body", "controller", "agent"} <= alive_tokens(hub, keys), timeout_s=30)
    out, err = controller.communicate(timeout=40)
    assert controller.returncode == 0, err
    delay_s = float(out.split("first Start ")[1].split()[0])
    # the agent logs "starting run" just before its first Start: that one arrived, not a repeat
    assert 0.0 <= delay_s < 0.4, out  # a repeat would come START_REPEAT_S (0.5 s) or more later
    agent.send_signal(signal.SIGTERM)
