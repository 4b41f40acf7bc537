"""The PyBullet body core on Maze_1: wall tiles, URDF geometry, sensors, drive, contacts, gate, determinism."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pybullet as p  # type: ignore[import-not-found]  # a C extension without type hints
import pytest

from actors.body import pybullet_sim
from actors.body.pybullet_sim import (
    MAX_BOXES_PER_WALL_BODY,
    URDF_PATH,
    WALL_COLLISION_GROUP,
    PyBulletSim,
    wall_tiles,
)
from world.robot_model import FREENOVE_4WD
from world.generator import generate_maze
from world.geometry import World, build_world
from world.maze_file import load_maze
from world.raycast import cast_rays

MAZE_1 = Path(__file__).resolve().parents[2] / "mazes" / "maze_1.txt"
M = FREENOVE_4WD


@pytest.fixture(scope="module")
def world() -> World:
    return build_world(load_maze(MAZE_1))


@pytest.fixture
def make_sim(world: World) -> Iterator[Callable[..., PyBulletSim]]:
    """PyBulletSim(world=Maze_1 unless given, **kw); every sim made is closed afterwards."""
    sims: list[PyBulletSim] = []

    def make(**kw: object) -> PyBulletSim:
        kw.setdefault("world", world)
        sims.append(PyBulletSim(**kw))  # type: ignore[arg-type]  # the test's keyword arguments, as given
        return sims[-1]

    yield make
    for sim in sims:
        sim.close()


def _wrap(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0


def _geometric_front_m(world: World, sim: PyBulletSim) -> float:
    """Front distance the maze geometry gives for the sim's true pose (mount of the model)."""
    pose = sim.truth()
    x, y, yaw = pose.x_m, pose.y_m, math.radians(pose.yaw_deg)
    mount = M.sensor("front")
    origin = np.array([[x + mount.x_m * math.cos(yaw), y + mount.x_m * math.sin(yaw)]])
    return float(cast_rays(world.wall_boxes, origin, np.array([yaw]), 10.0)[0])


def _rotate_to(sim: PyBulletSim, target_deg: float, rot_rad_s: float = 2.0) -> int:
    """Closed-loop spin on sense() yaw: fast, slow under 6 degrees, stop within 0.8; periods used."""
    for periods in range(400):
        err = _wrap(target_deg - sim.sense().yaw_deg)
        if abs(err) <= 0.8:
            return periods
        w = rot_rad_s if abs(err) > 6.0 else rot_rad_s / 2.0
        w = math.copysign(w, err)
        sim.apply(-w, w)
    raise AssertionError("rotation did not converge")


def _assert_walls_are_the_boxes(sim: PyBulletSim, boxes: np.ndarray, height_m: float = 0.2) -> None:
    """Every box is in exactly one wall body, once, at its place and size, and a ray finds it there."""
    cid, ids, rows = sim.client_id, sim.wall_body_ids, sim.wall_body_rows
    assert len(ids) == len(rows) == len(set(ids)) == math.ceil(len(boxes) / MAX_BOXES_PER_WALL_BODY)
    assert sorted(k for group in rows for k in group) == list(range(len(boxes)))
    owner = {}
    for body, group in zip(ids, rows):
        assert 1 <= len(group) <= MAX_BOXES_PER_WALL_BODY and list(group) == sorted(group)
        visuals = p.getVisualShapeData(body, physicsClientId=cid)
        assert len(visuals) == len(group)
        for k, shape in zip(group, visuals):
            (sx, sy, _), (x, y, _) = shape[3], shape[5]
            np.testing.assert_allclose((x - sx / 2, y - sy / 2, x + sx / 2, y + sy / 2), boxes[k], atol=1e-9)
            owner[k] = body
        lo, hi = p.getAABB(body, physicsClientId=cid)  # a static rigid body: no collision shape data
        np.testing.assert_allclose((*lo, *hi), (*boxes[list(group), :2].min(axis=0), 0.0,
                                                *boxes[list(group), 2:].max(axis=0), height_m), atol=1e-9)
    # the collision shapes: a ray down onto every box's centre hits that box's body on top (or,
    # where a crossing wall's box covers the centre too, that box's body)
    centres = (boxes[:, :2] + boxes[:, 2:]) / 2.0
    hits = p.rayTestBatch([(x, y, height_m + 1.0) for x, y in centres], [(x, y, -1.0) for x, y in centres],
                          collisionFilterMask=WALL_COLLISION_GROUP, physicsClientId=cid)
    for (x, y), hit in zip(centres, hits):
        around = np.nonzero((boxes[:, 0] < x) & (x < boxes[:, 2]) & (boxes[:, 1] < y) & (y < boxes[:, 3]))[0]
        assert hit[0] in {owner[int(k)] for k in around} and hit[3][2] == pytest.approx(height_m, abs=1e-9)
    assert p.getNumBodies(physicsClientId=cid) == len(ids) + 3  # + floor, gate marker, robot


def test_walls_are_few_compound_bodies_holding_every_box_once(
    world: World, make_sim: Callable[..., PyBulletSim]
) -> None:
    sim = make_sim()
    _assert_walls_are_the_boxes(sim, np.asarray(world.wall_boxes))
    assert len(sim.wall_body_ids) == 2  # Maze_1's 29 boxes


def test_more_walls_than_the_pybullet_compound_limit(world: World, make_sim: Callable[..., PyBulletSim]) -> None:
    """300 boxes of one size: all 300 exist (PyBullet drops compound children beyond 16)."""
    boxes = np.array([[0.6 * i, -3.0, 0.6 * i + 0.1, -2.5] for i in range(300)])
    sim = make_sim(world=dataclasses.replace(world, wall_boxes=boxes))
    _assert_walls_are_the_boxes(sim, boxes)
    assert len(sim.wall_body_ids) == 19
    # horizontal rays from 0.2 m south of each box's middle reach its south face, no other box
    origins = np.column_stack(((boxes[:, 0] + boxes[:, 2]) / 2.0, boxes[:, 1] - 0.2))
    hits = p.rayTestBatch([(x, y, 0.05) for x, y in origins], [(x, y + 1.0, 0.05) for x, y in origins],
                          physicsClientId=sim.client_id)
    owner = {k: body for body, group in zip(sim.wall_body_ids, sim.wall_body_rows) for k in group}
    assert [h[0] for h in hits] == [owner[k] for k in range(300)]
    np.testing.assert_allclose([h[2] for h in hits], 0.2, atol=1e-9)


def test_wall_bodies_of_a_large_maze_are_local_tiles(make_sim: Callable[..., PyBulletSim]) -> None:
    big = build_world(generate_maze(width=32, height=32, seed=1))
    boxes = np.asarray(big.wall_boxes)
    sim = make_sim(world=big)
    _assert_walls_are_the_boxes(sim, boxes)
    # a body's box centres span less than twice a square tile's side (maze side / sqrt(bodies))
    side_m = boxes[:, 2].max() - boxes[:, 0].min()
    for group in sim.wall_body_rows:
        centres = (boxes[list(group), :2] + boxes[list(group), 2:]) / 2.0
        assert np.ptp(centres, axis=0).max() < 2.0 * side_m / math.sqrt(len(sim.wall_body_ids))


def test_a_wall_body_beyond_the_compound_limit_is_refused(
    world: World, make_sim: Callable[..., PyBulletSim], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Maze_1's 29 boxes in one compound: PyBullet would keep 16 or crash; the sim refuses first."""
    monkeypatch.setattr(pybullet_sim, "wall_tiles", lambda boxes: wall_tiles(boxes, max_boxes=len(boxes)))
    with pytest.raises(RuntimeError, match="a wall body of 29 boxes is beyond PyBullet's 16") as err:
        make_sim()
    assert "\n" not in str(err.value)


def test_wall_tiles_cut_a_grid_into_square_tiles() -> None:
    cells = [(i, j) for i in range(32) for j in range(32)]
    boxes = np.array([[i, j, i + 0.5, j + 0.5] for i, j in cells], dtype=np.float64)
    tiles = wall_tiles(boxes)
    assert len(tiles) == 64 and sorted(k for t in tiles for k in t) == list(range(1024))
    for tile in tiles:
        corners = boxes[list(tile), :2]
        assert len(tile) == 16 and np.ptp(corners, axis=0).tolist() == [3.0, 3.0]  # 4 x 4 boxes
    assert wall_tiles(boxes) == tiles  # deterministic
    assert [len(t) for t in wall_tiles(boxes[:17])] == [9, 8] and wall_tiles(boxes[:0]) == []
    with pytest.raises(ValueError, match="max_boxes"):
        wall_tiles(boxes, max_boxes=0)


def test_rays_reach_the_walls_at_the_geometric_distance(world: World, make_sim: Callable[..., PyBulletSim]) -> None:
    """Rays in 24 directions from every cell centre of Maze_1 (the robot's too: wall rays pass
    through it) end on the maze geometry, within 1 cm."""
    sim = make_sim()
    cells = [(i, j) for i in range(world.maze.width) for j in range(world.maze.height)]
    origins = np.repeat([world.cell_center(c) for c in cells], 24, axis=0)
    angles = np.tile(np.linspace(0.0, math.tau, 24, endpoint=False) + 0.1, len(cells))
    geometric = cast_rays(world.wall_boxes, origins, angles, 10.0)
    assert np.isfinite(geometric).mean() > 0.9
    z = 0.05
    ends = origins + 10.0 * np.column_stack((np.cos(angles), np.sin(angles)))
    hits = p.rayTestBatch([(x, y, z) for x, y in origins], [(x, y, z) for x, y in ends],
                          collisionFilterMask=WALL_COLLISION_GROUP, physicsClientId=sim.client_id)
    walls = set(sim.wall_body_ids)
    for (body, _, fraction, *_), geo in zip(hits, geometric):
        if np.isfinite(geo):
            assert body in walls and fraction * 10.0 == pytest.approx(geo, abs=0.01)


def test_urdf_matches_the_robot_model() -> None:
    cid = p.connect(p.DIRECT)
    try:
        robot = p.loadURDF(str(URDF_PATH), physicsClientId=cid)
        links = {p.getJointInfo(robot, j, physicsClientId=cid)[12].decode(): j
                 for j in range(p.getNumJoints(robot, physicsClientId=cid))}
        assert {"ultrasonic_head", "front_sensor", "left_sensor", "right_sensor"} <= set(links)
        wheels = [n for n in links if n.endswith("_wheel")]
        assert len(wheels) == 4
        for name in wheels:
            state = p.getLinkState(robot, links[name], computeForwardKinematics=1, physicsClientId=cid)
            assert abs(state[4][1]) == pytest.approx(M.track_m / 2.0)
            (shape,) = p.getCollisionShapeData(robot, links[name], physicsClientId=cid)
            assert shape[2] == p.GEOM_SPHERE and shape[3][0] == pytest.approx(M.wheel_radius_m)
            assert p.getJointInfo(robot, links[name], physicsClientId=cid)[2] == p.JOINT_REVOLUTE
        chassis = p.getCollisionShapeData(robot, -1, physicsClientId=cid)[0][3]
        assert chassis[:2] == pytest.approx((M.length_m, M.width_m))
        for mount in M.sensors:
            state = p.getLinkState(robot, links[f"{mount.name}_sensor"], computeForwardKinematics=1,
                                   physicsClientId=cid)
            assert state[4][:2] == pytest.approx((mount.x_m, mount.y_m), abs=1e-6)
            assert p.getEulerFromQuaternion(state[5])[2] == pytest.approx(mount.yaw_rad, abs=1e-6)
    finally:
        p.disconnect(physicsClientId=cid)


def test_a_model_the_urdf_does_not_match_is_refused(make_sim: Callable[..., PyBulletSim]) -> None:
    with pytest.raises(ValueError, match="does not match the robot model: half track") as err:
        make_sim(model=dataclasses.replace(M, track_m=0.16))
    assert "\n" not in str(err.value)


def test_start_pose_and_side_readings(world: World, make_sim: Callable[..., PyBulletSim]) -> None:
    sim = make_sim()
    pose = sim.truth()
    assert (pose.x_m, pose.y_m) == pytest.approx(world.start_pose[:2], abs=1e-4)
    assert pose.yaw_deg == pytest.approx(90.0, abs=0.01)
    assert (pose.distance_m, pose.contacts, pose.in_contact, sim.time_s) == (0.0, 0, False, 0.0)
    reading = sim.sense()
    half_free = world.corridor_m / 2.0
    assert reading.left_m == pytest.approx(half_free - 0.04, abs=1e-4)
    assert reading.right_m == pytest.approx(half_free - 0.04, abs=1e-4)
    assert reading.front_m is None and not reading.gate and reading.yaw_deg == pytest.approx(90.0, abs=0.01)


def test_front_reading_appears_where_the_geometry_says(world: World, make_sim: Callable[..., PyBulletSim]) -> None:
    sim = make_sim()
    seen = False
    for _ in range(70):
        front = sim.sense().front_m
        geometric = _geometric_front_m(world, sim)
        if geometric < M.sensor_max_m - 0.01:
            assert front is not None and front == pytest.approx(geometric, abs=0.01)
            seen = True
        elif geometric > M.sensor_max_m + 0.01:
            assert front is None
        sim.apply(5.0, 5.0)
    assert seen and sim.truth().contacts == 0


def test_straight_speed_matches_the_report(make_sim: Callable[..., PyBulletSim]) -> None:
    sim = make_sim()
    for _ in range(10):
        sim.apply(5.0, 5.0)
    start = sim.truth()
    for _ in range(20):
        sim.apply(5.0, 5.0)
    end = sim.truth()
    assert (end.y_m - start.y_m) / 1.0 == pytest.approx(M.linear_speed_m_s(5.0), rel=0.01)  # 0.17 m/s
    assert abs(end.x_m - start.x_m) < 1e-4 and abs(end.yaw_deg - start.yaw_deg) < 0.01


def test_spin_rate_is_close_to_the_kinematic_model(make_sim: Callable[..., PyBulletSim]) -> None:
    sim = make_sim()
    prev = sim.sense().yaw_deg
    turned = 0.0
    for _ in range(40):
        sim.apply(-2.0, 2.0)
        now = sim.sense().yaw_deg
        turned += _wrap(now - prev)
        prev = now
    expected = math.degrees(M.body_twist(-2.0, 2.0)[1]) * 40 * sim.dt_s
    assert 0.8 < turned / expected < 1.0  # skid-steer slips a little (about 0.88)


def test_closed_loop_spin_reaches_plus_90(world: World, make_sim: Callable[..., PyBulletSim]) -> None:
    sim = make_sim()
    periods = _rotate_to(sim, 180.0)
    for _ in range(10):
        sim.apply(0.0, 0.0)
    pose = sim.truth()
    assert abs(_wrap(sim.sense().yaw_deg - 180.0)) <= 2.0 and abs(_wrap(pose.yaw_deg - 180.0)) <= 2.0
    assert periods < 60  # about 1.8 s for 90 degrees at rot_speed 2
    assert math.hypot(pose.x_m - world.start_pose[0], pose.y_m - world.start_pose[1]) < 0.005  # in place
    assert sim.truth().contacts == 0


def test_driving_into_a_wall_counts_one_contact_and_does_not_pass(
    world: World, make_sim: Callable[..., PyBulletSim]
) -> None:
    sim = make_sim()
    for _ in range(100):
        sim.apply(5.0, 5.0)
    pose = sim.truth()
    wall_face_y = 2 * world.pitch_m  # the wall north of the start's neighbour cell
    assert pose.contacts == 1 and pose.in_contact
    assert wall_face_y - 0.01 < pose.y_m + M.length_m / 2.0 < wall_face_y + 0.005
    for _ in range(20):
        sim.apply(-5.0, -5.0)
    pose = sim.truth()
    assert (pose.contacts, pose.in_contact) == (1, False)


def test_identical_runs_are_identical_bit_for_bit(make_sim: Callable[..., PyBulletSim]) -> None:
    def run() -> list[object]:
        sim = make_sim(noise_sigma_m=0.005, seed=7, rays_per_sensor=3)
        out: list[object] = []
        for k in range(120):
            out.append(sim.sense())
            sim.apply(*((5.0, 5.0) if k < 40 else (-2.0, 2.0) if k < 80 else (8.0, 8.0)))
            out.append(sim.truth())
        return out

    assert run() == run()


def test_gate_fires_when_the_robot_drives_through_the_exit(world: World, make_sim: Callable[..., PyBulletSim]) -> None:
    gate = world.gate_box
    exit_cell = (int((gate[0] + gate[2]) / 2.0 // world.pitch_m), world.maze.height - 1)
    x, y = world.cell_center(exit_cell)
    sim = make_sim(world=dataclasses.replace(world, start_pose=(x, y, math.pi / 2.0)))
    assert sim.sense().gate is False
    fired_at = None
    for k in range(40):
        sim.apply(5.0, 5.0)
        if sim.sense().gate:
            fired_at = k
            break
    assert fired_at is not None
    assert sim.truth().y_m + M.length_m / 2.0 > gate[1]  # the body reached the gap's region
    assert sim.truth().contacts == 0


def test_idle_for_1000_periods_does_not_drift(make_sim: Callable[..., PyBulletSim]) -> None:
    sim = make_sim()
    start = sim.truth()
    for _ in range(1000):
        sim.apply(0.0, 0.0)
    end = sim.truth()
    assert math.hypot(end.x_m - start.x_m, end.y_m - start.y_m) < 0.0001  # required: < 1 mm
    assert abs(end.yaw_deg - start.yaw_deg) < 0.001
    assert sim.time_s == pytest.approx(1000 * M.control_period_s)


def test_noise_is_seeded_gaussian(make_sim: Callable[..., PyBulletSim]) -> None:
    quiet = make_sim().sense().left_m
    noisy = make_sim(noise_sigma_m=0.005, seed=3)
    left = np.array([noisy.sense().left_m for _ in range(400)])
    assert left.mean() == pytest.approx(quiet, abs=0.001) and left.std() == pytest.approx(0.005, rel=0.15)
    again = make_sim(noise_sigma_m=0.005, seed=3)
    assert [again.sense().left_m for _ in range(5)] == left[:5].tolist()


def test_ray_cone_reads_the_nearest_ray(world: World, make_sim: Callable[..., PyBulletSim]) -> None:
    x, y, _ = world.start_pose
    skewed = dataclasses.replace(world, start_pose=(x, y, math.radians(110.0)))
    one, cone = make_sim(world=skewed), make_sim(world=skewed, rays_per_sensor=5)
    left_one, left_cone = one.sense().left_m, cone.sense().left_m
    assert left_one is not None and left_cone is not None
    # the side wall is 20 degrees off the beam, the cone's edge ray 12.5 degrees: nearer
    assert left_cone < left_one - 0.005


def test_render_shows_the_scene(make_sim: Callable[..., PyBulletSim]) -> None:
    image = make_sim().render(width_px=80, height_px=60)
    assert image.shape == (60, 80, 3) and image.dtype == np.uint8
    assert image.std() > 10.0  # walls, floor and robot, not a blank frame


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [({"noise_sigma_m": -0.1}, "noise_sigma_m"), ({"rays_per_sensor": 0}, "rays_per_sensor"),
     ({"wall_height_m": 0.05}, "wall_height_m")],
)
def test_bad_arguments_are_refused_in_one_line(make_sim: Callable[..., PyBulletSim], kwargs: dict[str, float],
                                               word: str) -> None:
    with pytest.raises(ValueError, match=word) as err:
        make_sim(**kwargs)
    assert "\n" not in str(err.value)


def test_gui_without_a_display_is_refused_not_fatal(
    make_sim: Callable[..., PyBulletSim], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="DISPLAY") as err:
        make_sim(gui=True)
    assert "\n" not in str(err.value)


def test_non_finite_wheel_speed_is_refused(make_sim: Callable[..., PyBulletSim]) -> None:
    with pytest.raises(ValueError, match="finite"):
        make_sim().apply(float("nan"), 1.0)
