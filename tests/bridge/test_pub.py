"""mp-pub against a real launch (secure by default): read-only unless --control, then it steers."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from bridge.session import free_loopback_endpoint
from tests.conftest import MAZE_1, ROOT, wait_for

BIN = Path(sys.executable).parent


def test_mp_pub_needs_control_and_then_aborts_the_run(tmp_path: Path) -> None:
    out = tmp_path / "run"
    run = subprocess.Popen([sys.executable, "launch.py", "--body", "kinematic", "--realtime", "--maze", str(MAZE_1),
                            "--out", str(out), "--listen", free_loopback_endpoint(), "--store", str(tmp_path / "s.jsonl")],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        log = out / "logs" / "controller.log"
        assert wait_for(lambda: log.exists() and " started" in log.read_text(), timeout_s=60), "the run did not start"
        abort = ["control", "Abort", '{"reason": "stopped by hand"}']
        refused = subprocess.run([str(BIN / "mp-pub"), *abort], capture_output=True, text=True, timeout=30)
        assert refused.returncode == 2 and refused.stderr.splitlines() == [
            "mp-pub: sending on control needs --control (tools are read-only unless told: docs/security.md)"]
        bad = subprocess.run([str(BIN / "mp-pub"), "--control", "control", "Abort", '{"reason": 3}'],
                             capture_output=True, text=True, timeout=30)
        assert bad.returncode == 2 and "Expected `str`, got `int`" in bad.stderr and "Traceback" not in bad.stderr
        sent = subprocess.run([str(BIN / "mp-pub"), "--control", *abort], capture_output=True, text=True, timeout=30)
        assert sent.returncode == 0, sent.stderr
        assert sent.stderr.splitlines()[-1].startswith("mp-pub: sent Abort on mp/robot1/agent/control")
        _, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
            run.communicate()
    assert run.returncode == 1, err
    record = json.loads((out / "run.json").read_text())
    assert record["solved"] is False and "stopped by hand" in record["failure"]
    assert record["sim_time_s"] < 150  # ended early: Maze_1 takes 196 s of robot time
