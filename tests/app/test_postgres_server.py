"""The whole server on a PostgreSQL catalog (the docker-compose setup): record, review and
edit episodes, run a training job whose process uses the same catalog, deploy its
checkpoint, and restart on the same database with nothing lost. The PostgreSQL server is
a real one the tests start (tests/pg_server.py)."""

from __future__ import annotations

import time

import pytest

from tests.app.conftest import start_server
from tests.app.test_jobs import follow
from tests.storage.helpers import TASKS, record


@pytest.fixture(scope="module")
def pg_url(postgres):
    return postgres.new_database()


@pytest.fixture(scope="module")
def server(tmp_path_factory, pg_url):
    mp = pytest.MonkeyPatch()
    mp.setenv("SMIL_DATABASE_URL", pg_url)
    folder = tmp_path_factory.mktemp("pg-server")
    live, server, thread = start_server(folder)
    mp.undo()  # the server and its jobs keep the URL: nothing later reads the variable
    live.folder = folder
    live.episodes = [record(live.state.data, n=30, task=t) for t in TASKS for _ in range(2)]
    yield live
    server.should_exit = True
    thread.join(timeout=20)


def test_the_catalog_is_on_postgresql_and_no_sqlite_file_is_made(server, pg_url):
    assert server.state.data.catalog.url == pg_url
    assert not (server.folder / "data" / "smil.db").exists()


def test_a_recording_and_its_edits_are_stored_in_postgresql(server):
    with server.client() as c:
        eid = c.post("/api/recording/start", json={"task": "traverse_classroom"}).json()["episode_id"]
        time.sleep(1.0)
        assert c.post("/api/recording/stop").json()["frames"] >= 10
        r = c.patch(f"/api/episodes/{eid}", json={"trim_start": 2, "trim_end": 8, "task": "to_hallway"})
        assert r.status_code == 200, r.text
        ep = c.get(f"/api/episodes/{eid}").json()
        assert (ep["trim_start"], ep["trim_end"], ep["task"]) == (2, 8, "to_hallway")
        assert c.patch(f"/api/episodes/{eid}", json={"deleted": True}).json()["deleted"] is True
        assert eid not in [e["id"] for e in c.get("/api/episodes").json()]
        assert c.patch(f"/api/episodes/{eid}", json={"deleted": False}).json()["deleted"] is False
        listed = c.get("/api/episodes", params={"task": "to_hallway"}).json()
        assert eid in [e["id"] for e in listed]


def test_a_training_job_uses_the_servers_catalog_and_its_checkpoint_deploys(server):
    with server.client() as c:
        job = c.post("/api/jobs", json={"kind": "train", "max_steps": 3, "epochs": 1, "seed": 2}).json()
        events, end = follow(server, job["id"])
        assert end["status"] == "done", end
        start = [e for e in events if e["type"] == "start"][0]
        assert start["train_frames"] > 0  # it found the episodes: they are in PostgreSQL only
        ckpt = end["result"]["checkpoint_id"]
        assert ckpt in [x["id"] for x in c.get("/api/checkpoints").json()]
        assert c.post("/api/deploy", json={"checkpoint_id": ckpt}).status_code == 200
        c.post("/api/mode", json={"mode": "manual"})


def test_a_second_server_on_the_same_database_sees_everything(server, pg_url):
    mp = pytest.MonkeyPatch()
    mp.setenv("SMIL_DATABASE_URL", pg_url)
    try:
        again, uv, thread = start_server(server.folder)  # a restart, or a second robot's server
    finally:
        mp.undo()
    try:
        with again.client() as c, server.client() as first:
            assert [e["id"] for e in c.get("/api/episodes").json()] == \
                [e["id"] for e in first.get("/api/episodes").json()]
            assert [j["id"] for j in c.get("/api/jobs").json()] == \
                [j["id"] for j in first.get("/api/jobs").json()]
    finally:
        uv.should_exit = True
        thread.join(timeout=20)

