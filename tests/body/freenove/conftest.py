"""Fixtures of the Freenove tests: the fake bus and chips, a maze world, fake sensors."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from actors.body.freenove.fake import FakePCA9685, FakeSMBus
from actors.body.freenove.pca9685 import I2C_ADDRESS
from world.geometry import World, build_world
from world.maze_file import load_maze
from tests.conftest import MAZE_1


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: minutes of real time; left out unless selected with -m slow")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Deselect (not skip) slow tests unless a -m expression names them."""
    if "slow" in (config.option.markexpr or ""):
        return
    slow = [item for item in items if item.get_closest_marker("slow")]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [item for item in items if not item.get_closest_marker("slow")]


class StubSensor:
    """A distance sensor that reads whatever the test sets (gpiozero's distance/max_distance)."""

    def __init__(self, distance: float = 1.0, max_distance: float = 2.0) -> None:
        self.distance = distance
        self.max_distance = max_distance
        self.closed = False

    def close(self) -> None:
        self.closed = True


@pytest.fixture
def stub_sensor() -> type[StubSensor]:
    """The StubSensor class (test modules cannot import this conftest)."""
    return StubSensor


@pytest.fixture
def chip() -> FakePCA9685:
    return FakePCA9685()


@pytest.fixture
def bus(chip: FakePCA9685) -> FakeSMBus:
    return FakeSMBus({I2C_ADDRESS: chip})


@pytest.fixture(scope="session")
def maze_1() -> World:
    return build_world(load_maze(MAZE_1))


@pytest.fixture
def mock_factory() -> Iterator[object]:
    from gpiozero.pins.mock import MockFactory

    factory = MockFactory()
    yield factory
    factory.close()


@pytest.fixture
def fake_core(maze_1: World) -> Iterator[object]:
    """make(settings, **FakeCar options) -> (FreenoveCore, FakeCar) on Maze_1, closed after the test."""
    from actors.body.freenove.core import FreenoveCore
    from actors.body.freenove.fake import fake_parts
    from actors.body.freenove.settings import CarSettings

    made: list[FreenoveCore] = []

    def make(settings: CarSettings = CarSettings(), **options: object) -> tuple[FreenoveCore, object]:
        parts, car = fake_parts(settings=settings, world=maze_1, start_yaw_deg=90.0, **options)
        core = FreenoveCore(parts=parts, calibration=settings.calibration, truth=car.truth)
        made.append(core)
        return core, car

    yield make
    for core in made:
        core.close()
