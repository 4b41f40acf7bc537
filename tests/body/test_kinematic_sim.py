"""The kinematic body core: sensor geometry, exact spins, refused contacts, gate, determinism."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from actors.body.kinematic_sim import KinematicSim
from actors.body.readings import GroundTruth, SensorReading
from world.robot_model import FREENOVE_4WD as MODEL
from world.geometry import World, build_world
from world.maze_file import HEADING_DEG, STEP, load_maze
from world.raycast import footprint_corners, rect_overlaps

MAZE_1 = Path(__file__).resolve().parents[2] / "mazes" / "maze_1.txt"
DT = MODEL.control_period_s


@pytest.fixture(scope="module")
def world() -> World:
    return build_world(load_maze(MAZE_1))


def _overlaps_wall(world: World, sim: KinematicSim) -> bool:
    pose = sim.truth()
    corners = footprint_corners(pose.x_m, pose.y_m, math.radians(pose.yaw_deg), MODEL.length_m, MODEL.width_m)
    return bool(rect_overlaps(world.wall_boxes, corners).any())


def _spin(sim: KinematicSim, delta_deg: float, steps: int = 10) -> None:
    left, right = MODEL.wheels_for_twist(0.0, math.radians(delta_deg) / (steps * DT))
    for _ in range(steps):
        sim.apply(left, right)


def _forward(sim: KinematicSim, distance_m: float) -> None:
    steps = math.ceil(distance_m / MODEL.linear_speed_m_s(5.0) / DT)
    wheel = distance_m / (steps * DT) / MODEL.wheel_radius_m
    for _ in range(steps):
        sim.apply(wheel, wheel)


def test_start_readings_match_the_start_cell(world: World) -> None:
    sim = KinematicSim(world=world)
    reading = sim.sense()
    side = world.corridor_m / 2 - 0.04  # side walls of (7,0) seen from the mounts at +-0.04 m
    assert reading.front_m is None and reading.yaw_deg == 90.0 and not reading.gate
    assert reading.left_m == pytest.approx(side, abs=1e-12) and reading.right_m == pytest.approx(side, abs=1e-12)
    x_m, y_m, _ = world.start_pose
    assert sim.truth() == GroundTruth(x_m=x_m, y_m=y_m, yaw_deg=90.0, distance_m=0.0, contacts=0, in_contact=False)
    assert sim.dt_s == DT and sim.time_s == 0.0


def test_front_stops_being_open_where_the_geometry_says(world: World) -> None:
    sim = KinematicSim(world=world)
    _, y0, _ = world.start_pose
    cell = world.maze.start
    while world.maze.is_open(cell, "N"):
        cell = (cell[0], cell[1] + 1)
    wall_y = (cell[1] + 1) * world.pitch_m
    front_x = MODEL.sensor("front").x_m
    step_m = MODEL.linear_speed_m_s(5.0) * DT  # 8.5 mm
    crossing_m = wall_y - front_x - MODEL.sensor_max_m - y0  # travel until the wall is 0.40 m away
    expected_step = math.ceil(crossing_m / step_m)
    for k in range(1, 200):
        sim.apply(5.0, 5.0)
        front = sim.sense().front_m
        if front is not None:
            break
    assert k == expected_step == 36 and front is not None
    travelled = sim.truth().distance_m
    assert 0.0 <= travelled - crossing_m < step_m
    assert front == pytest.approx(wall_y - (y0 + k * step_m) - front_x, abs=1e-9)
    assert MODEL.sensor_max_m - step_m < front <= MODEL.sensor_max_m
    assert sim.time_s == pytest.approx(k * DT)


@pytest.mark.parametrize("steps", [1, 7, 20])
def test_spin_of_90_degrees_is_exact_and_in_place(world: World, steps: int) -> None:
    sim = KinematicSim(world=world)
    start = sim.truth()
    _spin(sim, 90.0, steps)
    pose = sim.truth()
    assert pose.yaw_deg == pytest.approx(180.0, abs=1e-9)
    assert (pose.x_m, pose.y_m, pose.distance_m, pose.contacts) == (start.x_m, start.y_m, 0.0, 0)
    _spin(sim, 90.0, steps)
    assert sim.sense().yaw_deg == pytest.approx(-90.0, abs=1e-9)  # wrapped to (-180, 180]
    _spin(sim, -180.0, steps)
    assert sim.sense().yaw_deg == pytest.approx(90.0, abs=1e-9)


def test_driving_into_a_wall_is_one_contact_and_never_overlaps(world: World) -> None:
    sim = KinematicSim(world=world)
    wall_y = 2 * world.pitch_m
    for _ in range(150):
        sim.apply(5.0, 5.0)
        assert not _overlaps_wall(world, sim)
    pose = sim.truth()
    assert (pose.contacts, pose.in_contact) == (1, True)
    gap = wall_y - (pose.y_m + MODEL.length_m / 2)
    assert 0.0 <= gap < MODEL.linear_speed_m_s(5.0) * DT
    assert pose.distance_m == pytest.approx(pose.y_m - world.start_pose[1])
    sim.apply(-5.0, -5.0)  # backing off ends the contact; pushing again is a second event
    pose = sim.truth()
    assert (pose.contacts, pose.in_contact) == (1, False)
    sim.apply(5.0, 5.0)
    sim.apply(5.0, 5.0)
    pose = sim.truth()
    assert (pose.contacts, pose.in_contact) == (2, True)
    assert not _overlaps_wall(world, sim)


def test_gate_fires_when_driving_out_through_the_exit(world: World) -> None:
    sim = KinematicSim(world=world)
    path = world.shortest_path_cells()
    for a, b in zip(path, path[1:]):
        side = next(s for s, d in STEP.items() if (a[0] + d[0], a[1] + d[1]) == b)
        _spin(sim, (HEADING_DEG[side] - sim.sense().yaw_deg + 180.0) % 360.0 - 180.0)
        _forward(sim, world.pitch_m)
        assert not sim.sense().gate
    pose = sim.truth()
    assert (pose.x_m, pose.y_m) == pytest.approx(world.cell_center(path[-1]), abs=1e-9)
    _spin(sim, 90.0 - sim.sense().yaw_deg)
    fired_at = None
    for _ in range(40):
        sim.apply(5.0, 5.0)
        if sim.sense().gate:
            fired_at = sim.truth().y_m
            break
    assert fired_at is not None
    assert 0.0 < fired_at + MODEL.length_m / 2 - world.gate_box[1] <= MODEL.linear_speed_m_s(5.0) * DT
    assert sim.truth().contacts == 0


def _run(world: World, seed: int) -> list[tuple[SensorReading, GroundTruth]]:
    sim = KinematicSim(world=world, noise_sigma_m=0.01, seed=seed)
    commands = np.random.default_rng(99).uniform(-6.0, 8.0, size=(400, 2))
    out = []
    for left, right in commands:
        sim.apply(float(left), float(right))
        out.append((sim.sense(), sim.truth()))
    return out


def test_identical_runs_are_bit_for_bit_identical(world: World) -> None:
    first = _run(world, seed=3)
    assert first == _run(world, seed=3)
    assert first != _run(world, seed=4)  # the noise comes from the seed
    assert any(t.contacts > 0 for _, t in first)  # the random drive did touch walls


def test_negative_noise_is_refused(world: World) -> None:
    with pytest.raises(ValueError, match="noise_sigma_m=-0.1"):
        KinematicSim(world=world, noise_sigma_m=-0.1)
