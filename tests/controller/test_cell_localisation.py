"""Dead reckoning from commanded wheels and robot time (never the body's truth), and the loop check
of the tree strategy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from actors.body.kinematic_sim import KinematicSim
from world.robot_model import FREENOVE_4WD
from world.enums import Compass
from actors.controller.localisation import DeadReckoning, LoopDetector
from world.generator import generate_maze
from world.geometry import World, build_world

PITCH_M = 0.57
DT_S = FREENOVE_4WD.control_period_s


def _empty_world() -> World:
    """A world without a single wall or post: the kinematic body obeys every command."""
    maze = build_world(generate_maze(width=9, height=9, seed=0)).maze
    return World(maze=maze, corridor_m=0.47, wall_m=0.10, pitch_m=PITCH_M, wall_boxes=np.zeros((0, 4)),
                 gate_box=np.array([-9.0, -9.0, -8.0, -8.0]), start_pose=(0.335, 0.335, math.pi / 2))


def _drive(odo: DeadReckoning | LoopDetector, *, wheels: tuple[float, float], ticks: int, t0_s: float,
           yaw_deg: float = 90.0) -> float:
    """Command wheels for ticks periods at a fixed yaw; returns the robot time reached."""
    t_s = t0_s
    for _ in range(ticks):
        odo.command(wheels)
        t_s += DT_S
        odo.advance(t_s, yaw_deg)
    return t_s


def test_dead_reckoning_matches_the_kinematic_body_that_obeys_the_wheels_exactly() -> None:
    world = _empty_world()
    sim = KinematicSim(world=world)
    odo = DeadReckoning(cell=(0, 0), pitch_m=world.pitch_m)
    rng = np.random.default_rng(3)
    half = world.wall_m + world.corridor_m / 2
    for _ in range(400):
        odo.advance(sim.time_s, sim.sense().yaw_deg)
        left, right = (float(w) for w in rng.uniform(-3.0, 9.0, size=2))
        wheels = (left, right)
        odo.command(wheels)
        sim.apply(*wheels)
    odo.advance(sim.time_s, sim.sense().yaw_deg)
    pose = sim.truth()
    assert pose.contacts == 0 and pose.distance_m > 2.0
    assert (odo.x_m + half, odo.y_m + half) == pytest.approx((pose.x_m, pose.y_m), abs=1e-9)
    assert odo.distance_m == pytest.approx(pose.distance_m, abs=1e-9)


def test_the_cell_changes_half_a_pitch_out_and_a_stop_snaps_to_the_centre() -> None:
    odo = DeadReckoning(cell=(2, 3), pitch_m=PITCH_M)
    odo.advance(0.0, 90.0)
    speed = 10.0 * FREENOVE_4WD.wheel_radius_m  # m/s at 10 rad/s
    ticks_to_edge = math.floor(PITCH_M / 2 / (speed * DT_S))
    t_s = _drive(odo, wheels=(10.0, 10.0), ticks=ticks_to_edge, t0_s=0.0)
    assert odo.cell == (2, 3) and odo.along_m((2, 3), Compass.NORTH) == pytest.approx(ticks_to_edge * speed * DT_S)
    t_s = _drive(odo, wheels=(10.0, 10.0), ticks=1, t0_s=t_s)
    assert odo.cell == (2, 4)
    assert odo.along_m((2, 4), Compass.SOUTH) == pytest.approx(PITCH_M - (ticks_to_edge + 1) * speed * DT_S)
    assert odo.snap() == (2, 4) and (odo.x_m, odo.y_m) == pytest.approx((2 * PITCH_M, 4 * PITCH_M))
    _drive(odo, wheels=(-2.0, 2.0), ticks=20, t0_s=t_s)  # a spin in place does not move it
    assert odo.cell == (2, 4) and odo.along_m((2, 4), Compass.NORTH) == pytest.approx(0.0)


def test_time_between_frames_counts_not_the_number_of_frames() -> None:
    odo = DeadReckoning(cell=(0, 0), pitch_m=PITCH_M)
    odo.advance(0.0, 0.0)
    odo.command((10.0, 10.0))
    odo.advance(0.5, 0.0)  # one late frame: half a second of driving east
    assert odo.x_m == pytest.approx(0.5 * 10.0 * FREENOVE_4WD.wheel_radius_m) and odo.y_m == 0.0


def test_a_wall_measured_ahead_corrects_the_position_along_the_heading_only() -> None:
    odo = DeadReckoning(cell=(1, 1), pitch_m=PITCH_M)
    odo.x_m, odo.y_m = 1.0 * PITCH_M + 0.02, 1.0 * PITCH_M - 0.1
    odo.set_along((1, 1), Compass.SOUTH, 0.05)
    assert (odo.x_m, odo.y_m) == pytest.approx((PITCH_M + 0.02, PITCH_M - 0.05))


def test_a_non_positive_pitch_is_refused() -> None:
    with pytest.raises(ValueError, match="cell_pitch_m=0 must be > 0"):
        DeadReckoning(cell=(0, 0), pitch_m=0)


def _leg(det: LoopDetector, *, cells: int, yaw_deg: float, t0_s: float) -> float:
    """Drive `cells` pitches along yaw_deg at 10 rad/s, then stand still one period."""
    speed = 10.0 * FREENOVE_4WD.wheel_radius_m
    ticks = round(cells * PITCH_M / (speed * DT_S))
    t_s = _drive(det, wheels=(10.0, 10.0), ticks=ticks, t0_s=t0_s, yaw_deg=yaw_deg)
    return _drive(det, wheels=(0.0, 0.0), ticks=1, t0_s=t_s, yaw_deg=yaw_deg)


def test_loop_detector_fires_only_when_exploring_into_a_visited_cell() -> None:
    det = LoopDetector(pitch_m=PITCH_M)
    det.advance(0.0, 90.0)
    assert det.sensing(exploring=True) is None  # the start
    t_s = _leg(det, cells=3, yaw_deg=90.0, t0_s=0.0)          # north to (0, 3): new cells
    assert det.sensing(exploring=True) is None
    t_s = _leg(det, cells=3, yaw_deg=-90.0, t0_s=t_s)         # back south: escaping a dead end
    assert det.sensing(exploring=False) is None
    t_s = _leg(det, cells=2, yaw_deg=0.0, t0_s=t_s)           # east to (2, 0): new
    t_s = _leg(det, cells=2, yaw_deg=90.0, t0_s=t_s)          # north to (2, 2): new
    assert det.sensing(exploring=True) is None
    t_s = _leg(det, cells=2, yaw_deg=180.0, t0_s=t_s)         # west to (0, 2): visited before
    assert det.sensing(exploring=True) == (0, 2)
    assert det.visited == {(0, r) for r in range(4)} | {(1, 0), (2, 0), (2, 1), (2, 2), (1, 2)}


def test_loop_detector_names_the_first_cell_entered_again() -> None:
    det = LoopDetector(pitch_m=PITCH_M)
    det.advance(0.0, 0.0)
    t_s = _leg(det, cells=2, yaw_deg=0.0, t0_s=0.0)
    det.sensing(exploring=True)
    t_s = _leg(det, cells=1, yaw_deg=90.0, t0_s=t_s)
    det.sensing(exploring=True)
    t_s = _leg(det, cells=2, yaw_deg=180.0, t0_s=t_s)
    det.sensing(exploring=True)
    _leg(det, cells=1, yaw_deg=-90.0, t0_s=t_s)  # back onto the start cell, exploring
    assert det.sensing(exploring=True) == (0, 0)
    assert det.sensing(exploring=True) is None  # a new leg starts clean
