"""The catalog: migrations, another database by URL, rebuilt from the files."""

import sqlalchemy

from app.episode_ops import Delete, MarkEnvironment, Notes, Relabel, Trim
from storage.catalog import Catalog
from storage.datadir import DataDir
from tests.storage.helpers import record


def _rows(data):
    return [e.model_dump(exclude={"updated_at"}) for e in data.catalog.episodes(deleted=None)]


def test_rebuilt_catalog_equals_the_original(data):
    a = record(data, n=30, task="traverse_hallway")
    b = record(data, n=20, task="to_hallway", mode="manual", dart_iteration=2, outcome="timeout")
    record(data, n=10)
    data.edit(a.id, Trim(3, 25))
    data.edit(a.id, Relabel("to_classroom", from_frame=10))
    data.edit(b.id, Relabel("traverse_classroom"))
    data.edit(a.id, MarkEnvironment(7))
    data.edit(b.id, Delete())
    data.edit(a.id, Notes("bumped the bin"))
    original = _rows(data)
    (data.root / "smil.db").unlink()
    for extra in data.root.glob("smil.db-*"):
        extra.unlink()
    fresh = DataDir(data.root)  # a missing catalog is rebuilt from the files at open
    assert fresh.rebuilt.episodes == 3 and fresh.rebuilt.skipped == []
    assert _rows(fresh) == original
    assert fresh.rebuild_catalog().episodes == 3  # and again, by hand: the same
    assert _rows(fresh) == original


def test_schema_is_versioned_by_alembic(data):
    with data.catalog.engine.connect() as c:
        version = c.execute(sqlalchemy.text("select version_num from alembic_version")).scalar()
    assert version == "0002"
    Catalog(data.catalog.url)  # opening again migrates nothing and keeps the data


def test_an_older_catalog_is_upgraded_in_place_keeping_its_rows(tmp_path):
    from alembic import command
    from alembic.config import Config

    from storage.catalog import MIGRATIONS

    url = f"sqlite:///{tmp_path / 'old.db'}"
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.set_main_option("sqlalchemy.url", url)
    engine = sqlalchemy.create_engine(url)
    with engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, "0001")  # the schema of the first release
        conn.execute(sqlalchemy.text(
            "insert into trainingjob (id, kind, status, params, created_at) "
            "values ('j1', 'train', 'done', '{}', '2026-12-01 10:00:00')"))
    catalog = Catalog(url)
    job = catalog.job("j1")
    assert (job.kind, job.status, job.result, job.pid) == ("train", "done", None, None)


def test_smil_database_url_selects_another_database(tmp_path, monkeypatch):
    other = tmp_path / "elsewhere.db"
    monkeypatch.setenv("SMIL_DATABASE_URL", f"sqlite:///{other}")
    data = DataDir(tmp_path / "data")
    record(data, n=5)
    assert other.exists() and not (tmp_path / "data" / "smil.db").exists()
    assert len(Catalog(f"sqlite:///{other}").episodes()) == 1
