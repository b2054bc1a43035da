"""Fixtures every package's tests share: the catalog's two databases.

`catalog_url` runs a test once on SQLite and once on a real PostgreSQL server that the
session starts itself (tests/pg_server.py): the catalog must work the same on both.
"""

from __future__ import annotations

import os

import pytest

from tests.pg_server import start_postgres, stop_postgres


def pytest_configure(config):
    """Under pytest-xdist the workers share the cores: torch's OpenMP threads, in the workers
    and in the processes their tests start, sleep when idle instead of spinning, or two
    workers' threads spin against each other and run three times slower together than
    alone (an idle worker's cores still go to the other's torch threads)."""
    if int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0")) > 1:
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # read when torch loads libgomp


# the test files that take longest, first: pytest-xdist hands files out in this order, and
# one of these started last would hold up the end of the run
SLOWEST_FIRST = ("tests/app/test_experiment.py", "tests/app/test_page_train.py",
                 "tests/app/test_dagger.py", "tests/app/test_cli.py", "tests/app/test_jobs.py",
                 "tests/app/test_page.py", "tests/app/test_worker.py", "tests/app/test_cli_episodes.py")


def pytest_collection_modifyitems(config, items):
    def rank(item) -> int:
        path = item.nodeid.split("::")[0]
        return SLOWEST_FIRST.index(path) if path in SLOWEST_FIRST else len(SLOWEST_FIRST)

    items.sort(key=rank)  # stable: each file's own order kept


@pytest.fixture(scope="session")
def postgres():
    server = start_postgres()
    yield server
    stop_postgres(server)


@pytest.fixture(params=["sqlite", "postgresql"])
def catalog_url(request, tmp_path) -> str:
    """A new, empty catalog database's URL: a SQLite file, then a PostgreSQL database."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'catalog.db'}"
    return request.getfixturevalue("postgres").new_database()


@pytest.fixture(scope="session")
def put_generated_floor_3(tmp_path_factory):
    """put(data_root): generated:3's map file, made once a session (the expert drives it 80
    times first), copied into a data folder's maps/ where a test's point is not the making
    of it (tests/sim/test_floors.py checks the making and keeping)."""
    import shutil

    from sim.floors import parse_floor_spec

    cache = tmp_path_factory.mktemp("floors")
    parse_floor_spec("generated:3")[0].load(cache=cache)

    def put(data_root):
        (data_root / "maps").mkdir(parents=True, exist_ok=True)
        shutil.copy(cache / "gen-3.json", data_root / "maps" / "gen-3.json")

    return put
