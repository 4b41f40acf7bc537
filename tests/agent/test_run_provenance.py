"""run.json says where a run came from, enough to run it again, and the logs say when in robot
time: launch.py end to end."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
from pathlib import Path

from actors.agent.config import config_text, config_values, load_config
from actors.agent.results import git_revision
from bridge.session import free_loopback_endpoint
from tests.conftest import MAZE_1, ROOT, STORE


def launch(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--store", str(STORE),
                           "--body", "kinematic", *args], cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_a_run_launched_again_from_its_recorded_configuration_gives_the_same_tree(tmp_path: Path) -> None:
    first = launch("--maze", str(MAZE_1), "--priority", "SWEN", "--speed", "9", "--out", str(tmp_path / "first"))
    assert first.returncode == 0, first.stderr
    record = json.loads((tmp_path / "first" / "run.json").read_text())
    assert record["maze_file"] == str(MAZE_1)
    assert record["maze_sha256"] == hashlib.sha256(MAZE_1.read_bytes()).hexdigest()
    assert record["config"]["ROBOT"]["priority_list"] == "SOUTH, WEST, EAST, NORTH"
    assert record["config"]["ROBOT"]["speed"] == "9.0" and record["config"]["MAZE"]["file"] == str(MAZE_1)
    assert record["software_version"] == "0.1.0"
    assert record["git_revision"] == git_revision(ROOT) and record["git_revision"] is not None
    assert record["command_line"].startswith("python launch.py --listen ")
    assert "--priority SWEN --speed 9" in record["command_line"]
    # Every line the controller logged once frames came carries their robot time beside the wall clock.
    stamps = [re.match(r"^\[\d\d:\d\d:\d\d\] \[t (\d+\.\d{3}) s\] \[Controller\]\[", line)
              for line in (tmp_path / "first" / "logs" / "controller.log").read_text().splitlines()
              if line.startswith("[")]
    times = [float(stamp.group(1)) for stamp in stamps if stamp is not None]
    assert len(times) > 50 and times == sorted(times) and times[-1] <= record["sim_time_s"] + 0.1
    assert stamps[-1] is not None  # the end of the run: stamped
    # The run folder's config.conf is run.json's configuration, as a file.
    assert (tmp_path / "first" / "config.conf").read_text().endswith(config_text(record["config"]))

    again = tmp_path / "again.conf"
    again.write_text(config_text(record["config"]), encoding="utf-8")
    second = launch("--config", str(again), "--out", str(tmp_path / "second"))
    assert second.returncode == 0, second.stderr
    replayed = json.loads((tmp_path / "second" / "run.json").read_text())
    for key in ("solved", "tree_dict", "trajectory", "performed_com_actions", "number_of_nodes", "number_of_dead_end",
                "priority_list", "speed", "maze_sha256", "config"):
        assert replayed[key] == record[key], key


def test_the_recorded_configuration_loads_back_to_the_same(tmp_path: Path) -> None:
    shipped = load_config(ROOT / "config.conf")
    path = tmp_path / "copy.conf"
    path.write_text(config_text(config_values(shipped)), encoding="utf-8")
    copy = load_config(path)
    assert copy.robot == shipped.robot and config_values(copy) == config_values(shipped)
