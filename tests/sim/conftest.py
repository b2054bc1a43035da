import pytest

from sim.env import SimEnv
from sim.mapfile import parse_map
from sim.world import World
from tests.sim import maps


@pytest.fixture(scope="session")
def straight_world() -> World:
    return World(parse_map(maps.straight(), "straight"))


@pytest.fixture(scope="session")
def l_world() -> World:
    return World(parse_map(maps.l_shaped(), "l_shaped"))


@pytest.fixture
def straight_env(straight_world) -> SimEnv:
    return SimEnv(straight_world, render=False)
