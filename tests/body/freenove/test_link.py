"""The car's body on another host, over a degraded link: real processes, real Zenoh, real time.

The freenove body's hardware-free double runs in one network namespace and ``launch.py --body
remote`` (hub, logger, controller, agent) in another; the two are joined by bench.netlink's
link, which delays each packet by 50 ms ± 20 ms each way and drops 2 % of them, and their
TLS sessions cross it as they would cross Wi-Fi. A generated 3x3 maze with a dead end (about
30 s of real time): Maze_1 would take minutes.

Needs root (network namespaces, a TUN device); skipped, with the reason, where it cannot run.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from actors.body.actor import COMMAND_TIMEOUT_S
from bench.netlink import Car, Link, ideal_tree, make_car, run_remote, unavailable
from world.generator import generate_maze
from world.maze_file import format_maze

CUT_S = 0.5


@pytest.fixture(scope="module")
def maze(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("maze") / "gen_3x3_s9.txt"
    path.write_text(format_maze(generate_maze(width=3, height=3, seed=9)))
    return path


@pytest.fixture(scope="module")
def ideal(maze: Path) -> dict[str, dict[str, str]]:
    """The tree of the same run in ideal conditions: the kinematic body in lockstep, in process."""
    return ideal_tree(maze)


@pytest.fixture(scope="module")
def car(tmp_path_factory: pytest.TempPathFactory) -> Car:
    return make_car(tmp_path_factory.mktemp("car"))


@pytest.fixture
def link() -> Iterator[Link]:
    """A fresh 50 ms ± 20 ms, 2 % link between two namespaces of this test's own."""
    reason = unavailable()
    if reason is not None:
        pytest.skip(f"the body over a network link needs network namespaces and a TUN device: {reason}")
    with Link() as made:
        yield made


def test_the_run_holds_over_50_ms_jitter_and_2_percent_loss(link: Link, car: Car, maze: Path, tmp_path: Path,
                                                            ideal: dict[str, dict[str, str]]) -> None:
    run = run_remote(link=link, car=car, maze=maze, out=tmp_path / "run")
    assert run.status == 0, run.stderr
    assert "SOLVED" in run.stdout.splitlines()[0]
    assert run.record is not None and run.record["solved"] is True and run.record["failure"] is None
    assert run.record["tree_dict"] == ideal
    assert run.record["collisions"] == 0
    assert run.record["wall_time_s"] >= 0.9 * run.record["sim_time_s"]  # real time
    # The link did what it says: each packet 30-70 ms late (the relay's own lateness aside), 2 % lost.
    assert run.link is not None and run.link["forwarded"] > 2000, run.link
    assert 0.01 <= run.link["loss"] <= 0.03, run.link
    delays = run.link["delay_ms"]
    assert delays["min"] >= 30.0 and 45.0 <= delays["median"] <= 55.0 and delays["p99"] <= 75.0, delays


def test_a_half_second_cut_stops_the_wheels_and_the_run_resumes(link: Link, car: Car, maze: Path, tmp_path: Path,
                                                                ideal: dict[str, dict[str, str]]) -> None:
    run = run_remote(link=link, car=car, maze=maze, out=tmp_path / "run", cut_s=CUT_S)
    assert run.cut is not None, "the run ended before the link was cut"
    start, end = run.cut
    assert end - start == pytest.approx(CUT_S, abs=1e-3)
    # The body stopped its wheels at the latest its command timeout into the cut (earlier if the
    # commands were already held up by a retransmission when it began): it said so on its console.
    stopped = [at for at in run.stops() if start - COMMAND_TIMEOUT_S <= at <= end + 0.1]
    assert stopped, (run.cut, run.body_lines)
    assert run.link is not None and run.link["cut"] > 0
    # Half a second is far below the remote body's 5 s silence: the run resumed and solved.
    assert run.status == 0, run.stderr
    assert run.record is not None and run.record["solved"] is True and run.record["failure"] is None
    assert run.record["tree_dict"] == ideal
    assert run.record["collisions"] == 0
    body_log = (tmp_path / "run" / "logs" / "body.log").read_text()
    assert "no wheel command for 0.3 s: wheels stopped" in body_log  # what the user reads after the run
