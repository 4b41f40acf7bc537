"""The PyBullet body's pictures: a headless camera image of the start, and ``--gui`` under Xvfb.

The camera image needs no display (``p.getCameraImage`` with the tiny renderer), so it is tested
everywhere. The GUI window is opened for real in a child process (a failed ``p.connect(p.GUI)``
ends its process) on a private Xvfb display; without Xvfb that test is skipped with its reason
in the summary (``apt-get install -y xvfb``).
"""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import matplotlib.image
import numpy as np
import pybullet as p  # type: ignore[import-not-found]  # a C extension without type hints
import pytest

from actors.body.pybullet_sim import PyBulletSim
from world.geometry import build_world
from world.maze_file import load_maze

ROOT = Path(__file__).resolve().parents[2]
MAZE_1 = ROOT / "mazes" / "maze_1.txt"
WIDTH_PX, HEIGHT_PX = 320, 240

GUI_CHILD = """
import dataclasses, json, math, sys, time
import pybullet as p
from actors.body.pybullet_sim import PyBulletSim
from world.geometry import build_world
from world.maze_file import load_maze
sim = PyBulletSim(world=build_world(load_maze(sys.argv[1])), gui=True)
start = dataclasses.asdict(sim.truth())
for _ in range(10):
    sim.apply(5.0, 5.0)
end = dataclasses.asdict(sim.truth())
for _ in range(200):  # the window's own thread takes the camera update when it gets to it
    camera = p.getDebugVisualizerCamera(physicsClientId=sim.window_client_id)
    if math.hypot(camera[11][0] - end["x_m"], camera[11][1] - end["y_m"]) < 1e-3:
        break
    time.sleep(0.05)
info = p.getConnectionInfo(physicsClientId=sim.window_client_id)
print(json.dumps({"method": info["connectionMethod"], "start": start, "end": end,
                  "target": camera[11]}), flush=True)
sim.close()
"""
"""Opens the window, drives 10 periods straight ahead and reports what it saw, as JSON."""


def test_start_position_image_is_saved_as_png(tmp_path: Path) -> None:
    sim = PyBulletSim(world=build_world(load_maze(MAZE_1)))
    try:
        image = sim.render(width_px=WIDTH_PX, height_px=HEIGHT_PX)
    finally:
        sim.close()
    path = tmp_path / "start.png"
    matplotlib.image.imsave(path, image)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    decoded = matplotlib.image.imread(path)
    assert decoded.shape[:2] == (HEIGHT_PX, WIDTH_PX)
    np.testing.assert_array_equal(np.rint(decoded[:, :, :3] * 255).astype(np.uint8), image)  # lossless
    assert image.std() > 20.0  # not blank
    colours, counts = np.unique(image.reshape(-1, 3), axis=0, return_counts=True)
    floor = colours[counts.argmax()]
    assert (counts > 0.01 * image.shape[0] * image.shape[1]).sum() >= 3  # floor, walls, robot
    centre = image[HEIGHT_PX // 2 - 10:HEIGHT_PX // 2 + 10, WIDTH_PX // 2 - 10:WIDTH_PX // 2 + 10]
    assert not (centre == floor).all(axis=2).any()  # the camera looks at the robot


def test_gui_needs_a_display(monkeypatch: pytest.MonkeyPatch) -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("the DISPLAY check is Linux's (X11)")
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="DISPLAY is not set") as err:
        PyBulletSim(world=build_world(load_maze(MAZE_1)), gui=True)
    assert "\n" not in str(err.value)


@pytest.fixture
def xvfb_display() -> Iterator[str]:
    """A private Xvfb server on a free display (Xvfb picks it: -displayfd); ':N'."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("Xvfb is not installed (apt-get install -y xvfb): --gui untested here")
    read_fd, write_fd = os.pipe()
    argv = [xvfb, "-displayfd", str(write_fd), "-screen", "0", "800x600x24", "-nolisten", "tcp"]
    proc = subprocess.Popen(argv, pass_fds=(write_fd,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    try:
        ready, _, _ = select.select([read_fd], [], [], 20.0)
        number = os.read(read_fd, 64).decode().strip() if ready else ""
        assert number.isdigit(), f"Xvfb did not report its display (exit status {proc.poll()})"
        yield f":{number}"
    finally:
        os.close(read_fd)
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_gui_window_follows_the_robot_under_xvfb(xvfb_display: str) -> None:
    env = {**os.environ, "DISPLAY": xvfb_display}
    child = subprocess.run([sys.executable, "-c", GUI_CHILD, str(MAZE_1)], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=120)
    assert child.returncode == 0, child.stderr[-2000:]
    # pybullet's C code prints to stdout too
    (seen,) = [json.loads(line) for line in child.stdout.splitlines() if line.startswith('{"method"')]
    assert seen["method"] == p.GUI
    start, end = seen["start"], seen["end"]
    assert end["distance_m"] > 0.05 and end["contacts"] == 0  # drove ahead (5 rad/s for 0.5 s: 0.08 m), no contact
    assert abs(end["yaw_deg"] - start["yaw_deg"]) < 1.0  # straight on
    assert np.hypot(seen["target"][0] - end["x_m"], seen["target"][1] - end["y_m"]) < 1e-3  # the camera follows


def test_launch_gui_solves_a_maze_end_to_end_under_xvfb(xvfb_display: str, tmp_path: Path) -> None:
    """launch.py --gui as a user runs it, with Xvfb's software rendering: the window's slow start-up
    and frames are no hang (before, the body was declared hung during start-up)."""
    from bridge.session import free_loopback_endpoint

    maze = tmp_path / "small.txt"
    made = subprocess.run([sys.executable, "-m", "world.cli", "generate", "--size", "3x3", "--seed", "2", "--out", str(maze)],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert made.returncode == 0, made.stderr
    env = {**os.environ, "DISPLAY": xvfb_display}
    run = subprocess.run([sys.executable, "launch.py", "--gui", "--maze", str(maze), "--listen", free_loopback_endpoint(),
                          "--out", str(tmp_path / "run"), "--store", str(tmp_path / "store.jsonl")],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "hung" not in run.stderr and "SOLVED" in run.stdout, run.stdout[-2000:]
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["solved"] and record["body"] == "pybullet" and record["collisions"] == 0
