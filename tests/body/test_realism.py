"""The realism profiles: each effect does what docs/realism.md says, and a seed replays a run."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from actors.agent.config import ConfigError, apply_overrides, load_config
from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import DelayedWheels, frame_of
from actors.body.realism import (CAR, EFFECTS, Realism, RealisticBody, beam_range_m, make_realistic, parse_realism,
                                 with_rangers)
from actors.controller.core import Controller
from actors.agent.config import for_maze
from bridge.messages import ControllerConfig
from tests.controller.controller_helpers import MAZE_1
from world.geometry import build_world
from world.maze_file import load_maze

WALL = np.array([[1.0, -5.0, 1.1, 5.0]])
"""A wall across the x axis, its face at x = 1."""


def world():
    return build_world(load_maze(MAZE_1))


def kinematic(realism: Realism, seed: int = 0) -> RealisticBody:
    w = world()
    return RealisticBody(core=KinematicSim(world=w), world=w, realism=realism, seed=seed)


def test_a_wall_met_beyond_the_incidence_limit_sends_no_echo_but_the_beam_edge_does() -> None:
    limit = math.cos(math.radians(40.0))
    assert beam_range_m(WALL, 0.0, 0.0, np.array([math.radians(30.0)]), limit) == pytest.approx(1 / math.cos(math.radians(30)))
    assert beam_range_m(WALL, 0.0, 0.0, np.array([math.radians(45.0)]), limit) == math.inf
    fan = math.radians(45.0) + np.linspace(-math.radians(15), math.radians(15), 7)
    assert beam_range_m(WALL, 0.0, 0.0, fan, limit) == pytest.approx(1 / math.cos(math.radians(30)))


def test_the_ray_passes_a_steep_face_and_hears_the_next_wall() -> None:
    boxes = np.array([[0.5, 0.2, 5.0, 0.3], [2.0, -5.0, 2.1, 5.0]])  # a side wall met at 84 degrees, then a wall
    angle = np.array([math.radians(6.0)])
    assert beam_range_m(boxes, 0.0, 0.0, angle, math.cos(math.radians(40))) == pytest.approx(2.0 / math.cos(angle[0]))
    assert beam_range_m(boxes, 0.0, 0.0, angle, 0.0) < 2.0


def test_the_three_rangers_are_fired_one_after_another_once_per_cycle() -> None:
    body = kinematic(replace(Realism(), noise_floor_m=0.002, echo_cycle_s=0.06), seed=1)
    readings = []
    for _ in range(120):  # 6 s standing still: every new measurement differs by its noise
        r = body.sense()
        readings.append((r.front_m, r.left_m, r.right_m))
        body.apply(0.0, 0.0)
    assert all(r[0] is None for r in readings)  # nothing ahead within the window at the start
    updates = [sum(a[k] != b[k] for a, b in zip(readings, readings[1:])) for k in (1, 2)]
    assert updates == [pytest.approx(100, abs=1)] * 2  # 6 s / 60 ms, where 120 periods would change every time
    changed_at_once = [sum(a[k] != b[k] for k in range(3)) for a, b in zip(readings, readings[1:])]
    assert max(changed_at_once) <= 2  # a 50 ms period holds at most two of the 20 ms slots


def test_lost_echoes_read_as_nothing_in_range() -> None:
    body = kinematic(replace(Realism(), echo_loss=0.3), seed=2)
    lost = 0
    for _ in range(400):
        lost += body.sense().left_m is None
        body.apply(0.0, 0.0)
    assert 0.22 < lost / 400 < 0.38
    assert kinematic(Realism()).sense().left_m is not None


def test_the_gyro_heading_wanders_while_the_car_stands_still() -> None:
    body = kinematic(replace(Realism(), gyro_bias_deg_s=0.05), seed=3)
    start = body.sense().yaw_deg
    for _ in range(2000):  # 100 s
        body.apply(0.0, 0.0)
    drift = body.sense().yaw_deg - start
    assert 0.0 < abs(drift) <= 5.0 + 1e-9
    assert body.truth().yaw_deg == start  # the car itself did not turn


def test_a_command_in_the_dead_band_does_not_turn_the_wheels() -> None:
    body = kinematic(replace(Realism(), dead_band_rad_s=1.0))
    for _ in range(40):
        body.apply(0.9, 0.9)
    assert body.truth().distance_m == 0.0
    body.apply(5.0, 5.0)
    assert body.truth().distance_m > 0.0


def test_the_link_delays_a_command_into_the_next_period() -> None:
    body = kinematic(replace(Realism(), latency_s=0.02))
    body.apply(5.0, 5.0)  # arrives 20 ms into the 50 ms period: 60 % of it at speed
    first = body.truth().distance_m
    body.apply(5.0, 5.0)
    assert first == pytest.approx(0.6 * (body.truth().distance_m - first))


def test_the_same_seed_gives_the_same_run_and_another_seed_another() -> None:
    def run(seed: int) -> list[tuple[object, ...]]:
        w = world()
        core = make_realistic("pybullet", world=w, realism=CAR, seed=seed)
        ctl = Controller(config=for_maze(ControllerConfig(priority_list=["SOUTH", "WEST", "EAST", "NORTH"]), w))
        wheels = DelayedWheels(core=core)
        out = []
        for seq in range(300):
            frame = frame_of(core, seq)
            wheels.step(ctl.step(frame))
            truth = core.truth()
            out.append((frame.front_m, frame.left_m, frame.right_m, frame.yaw_deg, truth.x_m, truth.y_m))
        core.close()
        return out

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_the_ideal_profile_is_the_plain_body() -> None:
    assert Realism().ideal and not CAR.ideal
    core = make_realistic("kinematic", world=world(), realism=parse_realism("ideal"))
    assert isinstance(core, KinematicSim)


def test_every_effect_can_be_switched_off() -> None:
    everything_off = parse_realism("car," + ",".join(f"-{e}" for e in EFFECTS))
    assert everything_off.ideal
    assert everything_off.name.startswith("car,-beam")
    assert parse_realism("car,-gyro").gyro_bias_deg_s == 0.0 and parse_realism("car,-gyro").echo_loss == CAR.echo_loss


def test_the_yaw_is_corrected_from_the_walls_only_where_the_gyro_wanders() -> None:
    assert with_rangers(ControllerConfig(), CAR).wall_heading
    assert not with_rangers(ControllerConfig(), parse_realism("car,-gyro")).wall_heading
    assert not with_rangers(ControllerConfig(), Realism()).wall_heading
    assert Controller(config=ControllerConfig()).heading is None


@pytest.mark.parametrize(("text", "message"), [
    ("moon", "realism profile 'moon' is not one of ideal, car"),
    ("car,gyro", "realism 'car,gyro': 'gyro' must be -EFFECT"),
    ("car,-wings", "realism effect 'wings' is not one of beam"),
])
def test_a_bad_profile_is_refused_in_one_line_naming_it(text: str, message: str) -> None:
    with pytest.raises(ValueError, match="^" + message.replace("(", r"\(")) as info:
        parse_realism(text)
    assert "\n" not in str(info.value)


def test_the_profile_is_a_key_of_the_config_file_and_an_option(tmp_path) -> None:
    from pathlib import Path

    cfg = load_config(Path(__file__).resolve().parents[2] / "config.conf")
    assert cfg.realism == "ideal"
    assert apply_overrides(cfg, realism="car,-latency").realism == "car,-latency"
    with pytest.raises(ConfigError, match=r"^--realism moon: realism profile 'moon' is not one of"):
        apply_overrides(cfg, realism="moon")
