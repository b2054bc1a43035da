"""A damaged or missing catalog: one clear line and what to run; `smil repair` moves the
damaged file aside and rebuilds episodes (with edits), DART iterations and checkpoints
from the files; a rebuild never empties the catalog before it has read them."""

from __future__ import annotations

import json
import os

import pytest

from app.episode_ops import Delete, Notes, Trim
from app.repair import repair
from bench.faults import DAMAGE, damage_catalog
from storage.catalog import CatalogDamaged
from storage.datadir import DataDir
from storage.models import Episode
from tests.cli import smil, smil_here
from tests.storage.helpers import record
from trainer.checkpoint import save_checkpoint
from trainer.config import make_config
from trainer.models import build_model


@pytest.fixture
def folder(tmp_path):
    """A data folder with edited episodes, one of DART iteration 1, and a checkpoint."""
    data = DataDir(tmp_path / "data")
    eps = [record(data, n=12, task=t) for t in ("traverse_hallway", "to_classroom")]
    record(data, n=8, task="to_hallway", dart_iteration=1)
    data.edit(eps[0].id, Notes("bumped the bin"))
    data.edit(eps[1].id, Trim(2, 10))
    data.edit(eps[0].id, Delete())
    save_checkpoint(data.root / "checkpoints" / "train-1.safetensors",
                    build_model(make_config(input_size=(32, 24))), {"val_loss": 0.1}, "abc")
    data.catalog.engine.dispose()
    return data.root


def summary(catalog):
    return sorted((e.id, e.trim_start, e.trim_end, e.deleted, e.notes)
                  for e in catalog.episodes(deleted=None))


def rows(root):
    return summary(DataDir(root).catalog)


@pytest.mark.parametrize("how", DAMAGE)
def test_a_damaged_catalog_says_what_to_run_and_repair_rebuilds_it(folder, how):
    before = rows(folder)
    damage_catalog(folder / "smil.db", how)
    with pytest.raises(CatalogDamaged):
        DataDir(folder)
    p = smil("episodes", "list", "--data", str(folder), check=False)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and f"smil repair --data {folder}" in p.stderr
    p = smil_here("repair", "--data", str(folder), "--json", check=False)
    assert p.returncode == 0, p.stderr
    report = json.loads(p.stdout)
    assert report["moved_aside"] and os.path.exists(report["moved_aside"])  # kept, not deleted
    assert (report["episodes"], report["dart_iterations"], report["checkpoints"]) == (3, 2, 1)
    repaired = rows(folder)
    assert repaired == before  # trims, notes and deletes came back
    data = DataDir(folder)
    assert [it.iteration for it in data.catalog.dart_iterations()] == [0, 1]
    assert [c.id for c in data.catalog.checkpoints()] == ["train-1"]


def test_a_deleted_catalog_is_rebuilt_when_the_folder_opens(folder):
    before = rows(folder)
    (folder / "smil.db").unlink()
    for extra in folder.glob("smil.db-*"):
        extra.unlink()
    from app.assembly import ServeConfig, build

    _, state, _ = build(ServeConfig(data=folder, viser=False), "t")
    assert summary(state.data.catalog) == before
    assert [c.id for c in state.data.catalog.checkpoints()] == ["train-1"]


def test_a_rebuild_skips_files_it_cannot_read_or_store_and_keeps_the_rest(folder):
    data = DataDir(folder)
    (data.episodes_dir / "garbage.mcap").write_bytes(b"\x89MCAP0\r\n" + os.urandom(500))
    bad = record(data, n=5, task="to_hallway")
    path = data.path_of(bad)
    blob = path.read_bytes()  # a file from a build that let an iteration of 2^63 through
    old = b"dart_iteration\x01\x00\x00\x000"
    assert blob.count(old) == 1
    path.write_bytes(blob.replace(old, b"dart_iteration\x13\x00\x00\x009223372036854775808"))
    report = repair(folder)
    assert report.episodes == 3 and len(report.skipped) == 2
    assert {s.split(":")[0] for s in report.skipped} == {"garbage.mcap", path.name}
    assert len(DataDir(folder).catalog.episodes(deleted=None)) == 3


def test_the_catalog_keeps_its_rows_when_a_replacement_fails(folder):
    data = DataDir(folder)
    n = len(data.catalog.episodes(deleted=None))
    good = data.catalog.episodes(deleted=None)[0]
    broken = Episode(**(good.model_dump() | {"id": "x", "dart_iteration": 2**63}))
    with pytest.raises(Exception):  # noqa: B017 - the database's own overflow error
        data.catalog.replace_episodes([good, broken])
    assert len(data.catalog.episodes(deleted=None)) == n


def test_a_catalog_that_fails_while_serving_answers_503_naming_repair(live, monkeypatch):
    from sqlalchemy.exc import DatabaseError

    def damaged(*_a, **_k):
        raise DatabaseError("SELECT", {}, Exception("database disk image is malformed"))

    monkeypatch.setattr(live.state.data.catalog, "checkpoints", damaged)
    with live.client() as c:
        r = c.get("/api/checkpoints")
        assert r.status_code == 503 and "smil repair" in r.json()["detail"]
        assert "malformed" in r.json()["detail"]
        assert c.get("/api/health").status_code == 200  # the rest goes on
