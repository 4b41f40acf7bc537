"""The freenove body on its hardware-free double, end to end over Zenoh with real processes.

Needs the ``freenove`` body kind registered and ``--hardware`` on ``python -m actors.body``
and ``launch.py``. The Maze_1 run takes about 5 minutes of real time: it is marked
``slow`` and left out of the default suite (``pytest -m slow tests/body/freenove`` runs it).
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from bridge import messages as m
from bridge.keys import Keys
from bridge.session import free_loopback_endpoint
from tests.conftest import MAZE_1, REFERENCE, ROOT
from world.generator import generate_maze
from world.maze_file import format_maze

SPEED_RAD_S = 6.0
WHEEL_RADIUS_M = 0.034


def launch(*args: str, timeout_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)


def explore(maze: Path, out: Path, *options: str, timeout_s: float) -> dict:  # type: ignore[type-arg]
    done = launch("--maze", str(maze), "--out", str(out), *options, timeout_s=timeout_s)
    assert done.returncode == 0, done.stderr
    return json.loads((out / "run.json").read_text())


def test_the_double_explores_a_generated_4x4_maze_like_the_kinematic_body(tmp_path: Path) -> None:
    maze = tmp_path / "gen_4x4_s23.txt"  # about 40 s of exploring, with two dead ends
    maze.write_text(format_maze(generate_maze(width=4, height=4, seed=23)))
    kinematic = explore(maze, tmp_path / "kinematic", "--body", "kinematic", timeout_s=60)
    car = explore(maze, tmp_path / "freenove", "--body", "freenove", "--hardware", "fake", "--realtime", timeout_s=180)
    assert car["body"] == "freenove" and car["solved"] is True and car["collisions"] == 0
    for key in ("tree_dict", "number_of_nodes", "number_of_dead_end", "trajectory"):
        assert car[key] == kinematic[key], key
    assert car["wall_time_s"] >= 0.9 * car["sim_time_s"]  # it ran in real time
    body_log = (tmp_path / "freenove" / "logs" / "body.log").read_text()
    assert "body freenove ready (real time)" in body_log


@pytest.mark.slow
def test_the_double_reproduces_the_published_maze_1_swen_tree(tmp_path: Path) -> None:
    reference = json.loads(REFERENCE.read_text())["Maze_1_SWEN_0"]
    car = explore(MAZE_1, tmp_path, "--body", "freenove", "--hardware", "fake", "--realtime", "--priority", "SWEN",
                  timeout_s=900)
    assert car["solved"] is True and car["collisions"] == 0
    assert car["tree_dict"] == reference["tree_dict"]
    assert (car["number_of_nodes"], car["number_of_dead_end"]) == (37, 8)


class Driver:
    """Answers every frame with SPEED_RAD_S on both sides until told to stop; records truths
    with their arrival times."""

    def __init__(self, *, session: zenoh.Session, keys: Keys) -> None:
        self.commanding = True
        self.answered: list[int] = []
        self.frames: list[m.Frame] = []
        self.truths: list[tuple[float, m.Truth]] = []
        self.started = threading.Event()
        self._pub = session.declare_publisher(keys.topic("wheels"))
        self._subs = [session.declare_subscriber(keys.topic("frame"), self._on_frame),
                      session.declare_subscriber(keys.topic("truth"), self._on_truth)]

    def _on_frame(self, sample: zenoh.Sample) -> None:
        frame = m.decode(sample.payload.to_bytes(), m.Frame)
        self.frames.append(frame)
        self.started.set()
        if self.commanding:
            self._pub.put(m.encode(m.WheelCommand(seq=frame.seq, left_rad_s=SPEED_RAD_S, right_rad_s=SPEED_RAD_S)))
            self.answered.append(frame.seq)

    def _on_truth(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        self.truths.extend((now, truth) for truth in m.decode(sample.payload.to_bytes(), m.TruthBatch).truths)

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._pub.undeclare()


def test_the_wheels_stop_within_0_35_s_of_the_last_command(spawn, hub, keys) -> None:  # type: ignore[no-untyped-def]
    driver = Driver(session=hub, keys=keys)
    spawn("actors.body", "--kind", "freenove", "--hardware", "fake", "--maze", str(MAZE_1))
    assert driver.started.wait(30), "no frame from the freenove body"
    time.sleep(1.0)
    driver.commanding = False
    time.sleep(1.0)
    driver.close()
    last = driver.answered[-1]
    by_seq = {t.seq: t for _, t in driver.truths}
    final = driver.truths[-1][1]
    assert final.seq > last + 15 and final.y_m > by_seq[0].y_m + 0.1
    # The command answering frame `last` was applied right after that frame's truth was taken;
    # the robot then drove on at the commanded speed until the wheels stopped.
    drove_s = (final.y_m - by_seq[last].y_m) / (SPEED_RAD_S * WHEEL_RADIUS_M)
    assert 0.29 <= drove_s <= 0.35 + 0.01, drove_s  # 0.01 s: the double's 240 Hz physics steps
    assert all(t.y_m == final.y_m for t in by_seq.values() if t.t_s > by_seq[last].t_s + 0.4)
    # Each frame names the command the wheels follow from it on: an answer to an earlier frame
    # while commands come, NO_COMMAND once the wheels stopped for want of one.
    answered = set(driver.answered)
    driving = [f for f in driver.frames if f.acting_seq not in (None, m.NO_COMMAND)]
    assert driving and all(f.acting_seq in answered and f.acting_seq < f.seq for f in driving)
    assert max(f.seq for f in driving) >= last
    after = [f for f in driver.frames if f.t_s > by_seq[last].t_s + 0.4]
    assert after and all(f.acting_seq == m.NO_COMMAND for f in after)
