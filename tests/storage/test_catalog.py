"""The catalog: migrations, another database by URL, rebuilt from the files."""

import sqlalchemy
from sqlmodel import SQLModel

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


def test_a_catalog_on_either_database_is_rebuilt_from_the_files_alike(data_on_both):
    data = data_on_both
    a = record(data, n=30, task="traverse_hallway")
    b = record(data, n=20, task="to_hallway", mode="manual", dart_iteration=2, outcome="timeout")
    data.edit(a.id, Trim(3, 25))
    data.edit(a.id, Relabel("to_classroom", from_frame=10))
    data.edit(b.id, Delete())
    original = _rows(data)
    assert data.rebuild_catalog().episodes == 2
    assert _rows(data) == original
    # an empty database with recordings beside it is filled from them at open
    with data.catalog.engine.begin() as c:
        SQLModel.metadata.drop_all(c)
        c.execute(sqlalchemy.text("drop table alembic_version"))
    data.catalog.engine.dispose()
    reopened = DataDir(data.root)
    assert reopened.rebuilt.episodes == 2
    assert _rows(reopened) == original


def test_schema_is_versioned_by_alembic(data_on_both):
    data = data_on_both
    with data.catalog.engine.connect() as c:
        version = c.execute(sqlalchemy.text("select version_num from alembic_version")).scalar()
    assert version == "0006"
    Catalog(data.catalog.url)  # opening again migrates nothing and keeps the data


def test_an_older_catalog_is_upgraded_in_place_keeping_its_rows(catalog_url):
    from alembic import command
    from alembic.config import Config

    from storage.catalog import MIGRATIONS

    url = catalog_url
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
        command.upgrade(cfg, "0002")  # before interventions were counted
        conn.execute(sqlalchemy.text(
            "insert into episode (id, task, task_index, mode, robot, map, dart_iteration, "
            "start_time, duration_s, frames, dropped, trim_start, deleted, recovered, notes, "
            "relabels, file, file_size, updated_at) values ('e1', 'to_hallway', 3, 'expert', "
            "'sim', 'floor3', 0, '2026-12-01 10:00:00', 2.0, 40, 0, 0, false, false, '', '[]', "
            "'episodes/e1.mcap', 10, '2026-12-01 10:00:00')"))
    catalog = Catalog(url)
    job = catalog.job("j1")
    assert (job.kind, job.status, job.result, job.pid) == ("train", "done", None, None)
    assert (job.runs_on, job.server) == ("local", None)  # 0005 and 0006: a first release's job
    ep = catalog.episode("e1")
    assert (ep.frames, ep.interventions, ep.intervention_spans, ep.autonomy) == (40, 0, [], None)


def test_smil_database_url_selects_another_database(tmp_path, monkeypatch):
    other = tmp_path / "elsewhere.db"
    monkeypatch.setenv("SMIL_DATABASE_URL", f"sqlite:///{other}")
    data = DataDir(tmp_path / "data")
    record(data, n=5)
    assert other.exists() and not (tmp_path / "data" / "smil.db").exists()
    assert len(Catalog(f"sqlite:///{other}").episodes()) == 1


def test_every_table_stores_and_reads_back_its_rows_on_either_database(catalog_url):
    from datetime import UTC, datetime

    from storage.models import Checkpoint, DaggerIteration, DartIteration, Job

    catalog = Catalog(catalog_url)
    sigma = [[0.01, 0.0], [0.0, 0.002]]
    catalog.put(DartIteration(iteration=1, alpha=50.0, horizon=400.0, sigma_hat=sigma,
                              sigma_alpha=sigma, samples=1200, episodes=["a", "b"]))
    catalog.put(DaggerIteration(iteration=2, checkpoint_id="c1", episodes=10, frames=4000,
                                interventions=7, minutes=3.5, interventions_per_minute=2.0,
                                autonomy=0.8, success_rate=0.5))
    now = datetime(2026, 12, 15, 6, 0, tzinfo=UTC)
    catalog.put(Job(id="j", kind="eval", status="done", params={"map": "floor1", "trials": 3},
                    result={"tasks": {"to_hallway": {"success_rate": 0.5}}}, runs_on="worker",
                    worker="gpu", heartbeat_at=now, cancel_requested=True))
    catalog.put(Checkpoint(id="c1", path="checkpoints/c1.safetensors", variant="smil",
                           preset="cpu-quick", metrics={"val_loss": 0.01, "tasks": "a,b"}))
    reopened = Catalog(catalog_url)
    (dart,) = reopened.dart_iterations()
    assert (dart.sigma_alpha, dart.episodes, dart.samples) == (sigma, ["a", "b"], 1200)
    (dagger,) = reopened.dagger_iterations()
    assert (dagger.interventions_per_minute, dagger.autonomy) == (2.0, 0.8)
    job = reopened.job("j")
    assert job.result["tasks"]["to_hallway"]["success_rate"] == 0.5 and job.params["trials"] == 3
    assert (job.runs_on, job.worker, job.cancel_requested) == ("worker", "gpu", True)
    assert job.heartbeat_at.replace(tzinfo=UTC) == now  # stored in UTC, read back without a zone
    assert reopened.checkpoint("c1").metrics == {"val_loss": 0.01, "tasks": "a,b"}


def test_every_filter_of_the_catalog_selects_alike_on_either_database(data_on_both):
    """The queries the episode list, the training form and the job runners make."""
    from storage.models import Job

    data = data_on_both
    a = record(data, n=5, task="to_hallway")
    b = record(data, n=5, task="traverse_hallway", mode="manual", dart_iteration=2)
    c = record(data, n=5, task="to_hallway", mode="autonomous")
    c.map, c.interventions = "floor1", 3
    data.catalog.put_episode(c)
    data.edit(b.id, Delete())
    cat = data.catalog
    ids = lambda rows: {r.id for r in rows}  # noqa: E731
    assert ids(cat.episodes()) == {a.id, c.id} and ids(cat.episodes(deleted=None)) == {a.id, b.id, c.id}
    assert ids(cat.episodes(deleted=True)) == {b.id}
    assert ids(cat.episodes(task="to_hallway")) == {a.id, c.id}
    assert ids(cat.episodes(mode="manual", deleted=None)) == {b.id}
    assert ids(cat.episodes(dart_iteration=2, deleted=None)) == {b.id}
    assert ids(cat.episodes(map_name="floor1")) == {c.id}
    assert ids(cat.episodes(interventions=True)) == {c.id}
    assert ids(cat.episodes(interventions=False)) == {a.id}
    for i, (status, runs_on) in enumerate([("queued", "worker"), ("running", "local"), ("queued", "local")]):
        cat.put(Job(id=f"j{i}", kind="train", status=status, runs_on=runs_on,
                    server="lab-a:8000" if runs_on == "local" else None))
    assert ids(cat.jobs(status="queued")) == {"j0", "j2"} and ids(cat.jobs(runs_on="local")) == {"j1", "j2"}
    assert ids(cat.jobs(status="queued", runs_on="worker")) == {"j0"}
    assert cat.job("j1").server == "lab-a:8000" and cat.job("j0").server is None
