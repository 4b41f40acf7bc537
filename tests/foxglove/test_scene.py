"""The scene geometry: walls as boxes on the floor, the three sensor rays from their mounts."""

from __future__ import annotations

import pytest

from world.robot_model import FREENOVE_4WD
from actors.foxglove.scene import WALL_HEIGHT_M, sensor_rays, wall_cubes, yaw_quaternion
from bridge.messages import Frame
from tests.conftest import MAZE_1
from world.geometry import build_world
from world.maze_file import load_maze


def test_every_wall_box_becomes_one_floor_standing_cube_covering_it() -> None:
    world = build_world(load_maze(MAZE_1))
    cubes = wall_cubes(world)
    assert len(cubes) == len(world.wall_boxes) > 0
    for (x0, y0, x1, y1), ((cx, cy, cz), (sx, sy, sz)) in zip(world.wall_boxes.tolist(), cubes):
        assert (cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2) == pytest.approx((x0, y0, x1, y1))
        assert cz - sz / 2 == pytest.approx(0.0) and sz == WALL_HEIGHT_M


def test_rays_start_at_the_mounts_end_at_the_readings_and_open_beams_span_the_full_range() -> None:
    frame = Frame(seq=1, t_s=0.05, front_m=0.2, left_m=None, right_m=0.1, yaw_deg=90.0)
    rays = {r.name: r for r in sensor_rays(frame, FREENOVE_4WD)}
    assert rays["front"].start_xy == (0.10, 0.0) and rays["front"].end_xy == pytest.approx((0.30, 0.0))
    assert not rays["front"].open and not rays["right"].open
    assert rays["left"].open and rays["left"].end_xy == pytest.approx((0.0, 0.04 + FREENOVE_4WD.sensor_max_m))
    assert rays["right"].end_xy == pytest.approx((0.0, -0.14))


@pytest.mark.parametrize(("yaw_deg", "heading_xy"), [(0.0, (1, 0)), (90.0, (0, 1)), (180.0, (-1, 0)), (-90.0, (0, -1))])
def test_the_pose_rotation_turns_the_robot_x_axis_to_its_compass_heading(yaw_deg: float, heading_xy: tuple[int, int]) -> None:
    x, y, z, w = yaw_quaternion(yaw_deg)
    assert x == y == 0.0 and z * z + w * w == pytest.approx(1.0)
    # The x axis (1, 0, 0) rotated by a z-only quaternion: (w^2 - z^2, 2wz).
    assert (w * w - z * z, 2 * w * z) == pytest.approx(heading_xy, abs=1e-12)
