"""A flood of 10,000 messages a second over every key of the robot, from another process, during
a run: no actor is taken for hung, no actor dies, and the run is the quiet run exactly. The run
is ``--insecure``, so that the flood reaches the actors, as it could before access control."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from tests.conftest import REFERENCE, ROOT
from tests.reliability.helpers import WatchedLaunch

FLOOD = """
import sys, time
import zenoh
from bridge.keys import TOPICS
from bridge.session import Endpoints, open_session
endpoint, root, rate = sys.argv[1], sys.argv[2], float(sys.argv[3])
session = open_session(Endpoints(mode="peer", connect=(endpoint,)))
keys = [f"{root}/{topic.suffix}" for topic in TOPICS.values()]
keys += [f"{root}/{kind}/{actor}" for kind in ("log", "heartbeat") for actor in ("agent", "body", "controller", "logger")]
payloads = [b'{"type":"Frame","v":1}', b'[1,2,3]', b'{"type":"Abort","v":1,"reason":7}', b'not json']
sent, t0 = 0, time.monotonic()
print("flooding", flush=True)
while True:
    for key in keys:
        session.put(key, payloads[sent % len(payloads)])
        sent += 1
    ahead = sent / rate - (time.monotonic() - t0)
    if ahead > 0:
        time.sleep(ahead)
"""


def test_a_flood_on_every_key_changes_nothing(tmp_path: Path) -> None:
    reference = json.loads(REFERENCE.read_text())["Maze_1_NWES_0"]
    run = WatchedLaunch(out=tmp_path / "out", robot=f"flood{os.getpid()}",
                        extra=("--insecure", "--priority", "NWES", "--speed", "8", "--store", str(tmp_path / "store.jsonl")))
    flood = subprocess.Popen([sys.executable, "-c", FLOOD, run.hub, run.keys.root, "10000"], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert flood.stdout is not None and flood.stdout.readline().strip() == "flooding", flood.stderr
        run.wait_mid_run(seq=50)
        status = run.finish(timeout_s=300)  # a safety net, not a bound: drawing beside a load of 30 takes minutes
    finally:
        flood.kill()
        flood.wait()
        run.close()
    assert status == 0, run.stderr[-3000:]
    assert "hung" not in run.stderr and "died" not in run.stderr, run.stderr[-3000:]
    record = json.loads((run.out / "run.json").read_text())
    assert record["solved"] and record["tree_dict"] == reference["tree_dict"]
    assert record["number_of_nodes"] == reference["number_of_nodes"]
    # The flood reached the actors: each counted what it dropped, in a few lines a second.
    for actor in ("body", "controller", "agent", "logger"):
        path = run.out / "logs" / f"{actor}.log"
        assert path.exists(), (sorted(p.name for p in path.parent.iterdir()), run.stderr[-3000:])
        text = path.read_text()
        dropped = sum(int(n or 1) for n in re.findall(r"dropped (?:a message|(\d+) messages)", text))
        assert dropped >= 100, (actor, dropped)
