"""Acceptance: the physics must not change the decisions.

On 20 generated perfect mazes (sides 4 to 8, every case its own priority order, speeds 5 to
10, rotation speeds 2 to 4) the controller runs in process on the PyBullet body and on the
kinematic body: both solve the maze without touching a wall, and the trees they export are
equal. Ten of the mazes are run once more on PyBullet with sensor noise sigma 0.005 m, against
the noiseless kinematic tree. The 50 runs are shared out over a pool of two processes (PyBullet
is single-threaded); a divergence names the maze, the priority and the first SENSING decision
that differs.
"""

from __future__ import annotations

import itertools
import multiprocessing
from dataclasses import dataclass

import pytest

from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import DelayedWheels, frame_of
from actors.body.pybullet_sim import PyBulletSim
from actors.controller.core import Controller
from bridge.messages import CommandPair, ControllerConfig, Decision
from world.generator import generate_maze
from world.geometry import build_world
from world.maze_file import Cell, Maze

PRIORITIES = list(itertools.permutations(("NORTH", "SOUTH", "EAST", "WEST")))
SPEEDS = (5.0, 6.0, 7.0, 8.0, 9.0, 10.0)
ROT_SPEEDS = (2.0, 3.0, 4.0)
SIZES = ((4, 4), (8, 8), (5, 6), (6, 4), (4, 8), (7, 4), (5, 5), (4, 6), (8, 4), (6, 5),
         (4, 5), (5, 7), (7, 5), (4, 7), (5, 4), (6, 6), (8, 5), (4, 4), (7, 6), (5, 8))
"""Sides 4 to 8 (about 30 cells on average): a PyBullet run costs about 1 ms of wall time per
control period and needs about 70 periods per cell of the maze; a 10x10 maze takes 20 s."""
NOISE_SIGMA_M = 0.005
MAX_PERIODS = 60_000


@dataclass(frozen=True, kw_only=True)
class Case:
    """One generated maze and the controller configuration it is explored with."""

    width: int
    height: int
    seed: int
    priority: tuple[str, ...]
    speed: float
    rot_speed: float
    noisy: bool

    @property
    def id(self) -> str:
        order = "".join(name[0] for name in self.priority)
        return f"{self.width}x{self.height}_s{self.seed}_{order}_v{self.speed:g}_w{self.rot_speed:g}"

    @property
    def replay(self) -> str:
        return (f"generate_maze(width={self.width}, height={self.height}, seed={self.seed}), "
                f"priority {list(self.priority)}, speed {self.speed:g}, rot_speed {self.rot_speed:g}")

    def maze(self) -> Maze:
        return generate_maze(width=self.width, height=self.height, seed=self.seed)

    def config(self) -> ControllerConfig:
        return ControllerConfig(priority_list=list(self.priority), speed=self.speed, rot_speed=self.rot_speed)


CASES = [
    Case(width=w, height=h, seed=500 + i, priority=PRIORITIES[(7 * i) % 24],
         speed=SPEEDS[(i + 4) % 6], rot_speed=ROT_SPEEDS[i % 3], noisy=i % 2 == 0)
    for i, (w, h) in enumerate(SIZES)
]
"""Every second maze is also run with noise (not the 8x8 one, which runs at full speed)."""
NOISY = [c for c in CASES if c.noisy]
Sensing = tuple[float, Cell | None, str, str, list[CommandPair], CommandPair, str]
"""(t_s, cell, mode, position, candidates, chosen, node) of a SENSING decision."""


@dataclass(frozen=True, kw_only=True)
class Run:
    """What one run shows: its result, the body's wall contacts and its SENSING decisions."""

    solved: bool
    failure: str | None
    contacts: int
    balance_events: int
    tree_dict: dict[str, dict[str, str]]
    sensing: list[Sensing]
    """(t_s, cell, mode, position, candidates, chosen, node) of every SENSING decision."""


def explore(job: tuple[Case, str]) -> tuple[str, str, Run]:
    """Run the case's controller on one body in this process, to the end (a pool worker)."""
    case, body = job
    world = build_world(case.maze())
    sim: KinematicSim | PyBulletSim
    if body == "kinematic":
        sim = KinematicSim(world=world)
    else:
        sim = PyBulletSim(world=world, noise_sigma_m=NOISE_SIGMA_M if body == "pybullet_noisy" else 0.0,
                          seed=case.seed)
    ctl = Controller(config=case.config())
    sensing: list[Sensing] = []
    delayed = DelayedWheels(core=sim)
    try:
        for seq in range(MAX_PERIODS):
            wheels = ctl.step(frame_of(sim, seq))
            cell = world.cell_at((pose := sim.truth()).x_m, pose.y_m)
            sensing += [(e.t_s, cell, e.mode, e.position, e.candidates, e.chosen, e.node)
                        for e in ctl.drain_events() if isinstance(e, Decision) and e.state == "SENSING"]
            delayed.step(wheels)
            if ctl.finished:
                break
        contacts = sim.truth().contacts
    finally:
        sim.close()
    result = ctl.result
    if result is None:
        run = Run(solved=False, failure=f"not finished in {MAX_PERIODS} periods", contacts=contacts,
                  balance_events=0, tree_dict={}, sensing=sensing)
    else:
        run = Run(solved=result.solved, failure=result.failure, contacts=contacts,
                  balance_events=result.balance_events, tree_dict=result.tree_dict, sensing=sensing)
    return case.id, body, run


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, str], Run]:
    """Every run of the module, keyed by (case id, body); the biggest mazes are started first."""
    jobs = [(c, "kinematic") for c in CASES] + [(c, "pybullet") for c in CASES]
    jobs += [(c, "pybullet_noisy") for c in NOISY]
    jobs.sort(key=lambda job: -job[0].width * job[0].height * (10 if job[1] != "kinematic" else 1))
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        done = pool.map(explore, jobs, chunksize=1)
    return {(case_id, body): run for case_id, body, run in done}


def first_divergence(reference: Run, run: Run) -> str:
    """The first SENSING decision where the run differs from the reference (time aside)."""
    for k, (a, b) in enumerate(zip(reference.sensing, run.sensing)):
        if a[1:] != b[1:]:
            return f"SENSING decision {k}: kinematic {a} vs {b}"
    n = min(len(reference.sensing), len(run.sensing))
    return f"same first {n} SENSING decisions, then {len(reference.sensing)} vs {len(run.sensing)} in all"


def check_against_kinematic(case: Case, runs: dict[tuple[str, str], Run], body: str) -> None:
    kin, run = runs[case.id, "kinematic"], runs[case.id, body]
    where = f"{case.id} on {body} ({case.replay})"
    assert (kin.solved, kin.failure, kin.contacts) == (True, None, 0), f"{where}: kinematic run {kin.failure}"
    assert (run.solved, run.failure) == (True, None), f"{where}: not solved: {run.failure}"
    assert run.contacts == 0, f"{where}: {run.contacts} wall contacts"
    assert run.tree_dict == kin.tree_dict, f"{where}: tree differs; {first_divergence(kin, run)}"


def test_the_cases_cover_the_sizes_orders_and_speeds() -> None:
    assert len(CASES) == 20 and len(NOISY) == 10 == len({c.id for c in NOISY})
    assert len({c.priority for c in CASES}) == 20
    assert {c.speed for c in CASES} == set(SPEEDS)
    sides = {c.width for c in CASES} | {c.height for c in CASES}
    assert sides == set(range(4, 9)) and (8, 8) in {(c.width, c.height) for c in CASES}
    assert {c.rot_speed for c in CASES} == set(ROT_SPEEDS)
    assert all(c.maze().graph().number_of_edges() == c.width * c.height - 1 for c in CASES)  # perfect


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_pybullet_explores_like_the_kinematic_body(case: Case, runs: dict[tuple[str, str], Run]) -> None:
    check_against_kinematic(case, runs, "pybullet")
    assert runs[case.id, "pybullet"].balance_events == 0


@pytest.mark.parametrize("case", NOISY, ids=lambda c: c.id)
def test_noisy_pybullet_explores_like_the_noiseless_kinematic_body(
    case: Case, runs: dict[tuple[str, str], Run]
) -> None:
    check_against_kinematic(case, runs, "pybullet_noisy")
