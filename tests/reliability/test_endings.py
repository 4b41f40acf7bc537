"""However a run ends, its folder holds the run as far as it got: Ctrl-C, SIGTERM, the agent killed.

Each ends a real launch.py run (pybullet body, the README's main job) mid-way and reads the
results: run.json with the tree, actions, commands and robot time so far, the reason, and both
drawings. When the agent itself is killed, launch writes them from what it heard on the hub.
"""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

from tests.reliability.helpers import WatchedLaunch, gone

ENDINGS = {
    # how: (signal, who receives it, launch's exit status, words of the failure)
    "ctrl-c": (signal.SIGINT, "launch", 130, "interrupted"),
    "sigterm": (signal.SIGTERM, "launch", 130, "interrupted"),
    "agent-killed": (signal.SIGKILL, "agent", 1, "agent died (killed by SIGKILL)"),
}


@pytest.mark.parametrize("how", ENDINGS)
def test_a_run_ended_mid_way_keeps_everything_it_did(tmp_path: Path, how: str) -> None:
    sig, target, status, words = ENDINGS[how]
    run = WatchedLaunch(out=tmp_path / "out", robot=f"end{os.getpid()}_{how.replace('-', '_')}",
                        extra=("--body", "pybullet"))
    try:
        procs = run.wait_mid_run(seq=400)  # 20 s of robot time: a few nodes in
        if target == "launch":
            run.proc.send_signal(sig)
        else:
            procs[target].send_signal(sig)
        code = run.finish()
    finally:
        run.close()

    assert code == status, run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    record = json.loads((run.out / "run.json").read_text())
    assert record["solved"] is False and words in record["failure"], record["failure"]
    assert record["number_of_nodes"] >= 2, record["tree_dict"]
    assert record["tree_dict"]["root"], record["tree_dict"]
    assert record["trajectory"] and record["performed_com_actions"], record
    assert record["sim_time_s"] >= 20.0 and record["rotations"] >= 1, record
    assert record["distance_m"] is not None and record["distance_m"] > 0.5, record["distance_m"]
    for drawing in ("tree.png", "trajectory.png"):
        assert (run.out / drawing).stat().st_size > 10_000, drawing
    assert "FAILED" in run.stdout and f"nodes {record['number_of_nodes']}" in run.stdout, run.stdout
    assert all(gone(proc) for proc in procs.values()), "an actor outlived launch"
