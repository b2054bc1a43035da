"""Fixtures every package's tests share: the catalog's two databases.

`catalog_url` runs a test once on SQLite and once on a real PostgreSQL server that the
session starts itself (tests/pg_server.py): the catalog must work the same on both.
"""

from __future__ import annotations

import pytest

from tests.pg_server import start_postgres, stop_postgres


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
