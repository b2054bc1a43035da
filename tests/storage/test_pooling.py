"""Pooling collections made apart (`DataDir.pool_from`): one data folder holds them all,
what was set aside stays set aside, and pooling again after an interruption finishes."""

import pytest

from app.episode_ops import Delete
from errors import SmilError
from storage.datadir import DataDir
from tests.storage.helpers import record


def test_pooled_collections_are_one_catalog_and_keep_what_was_set_aside(tmp_path, monkeypatch):
    monkeypatch.delenv("SMIL_DATABASE_URL", raising=False)
    first, second = DataDir(tmp_path / "first"), DataDir(tmp_path / "second")
    a = [record(first, n=12, task="to_classroom"), record(first, n=8, task="to_hallway")]
    b = [record(second, n=10, task="traverse_hallway")]
    second.edit(b[0].id, Delete())  # set aside in its own collection
    pool = DataDir(tmp_path / "pool")

    rebuilt = pool.pool_from([first, second])
    assert rebuilt.episodes == 3 and not rebuilt.skipped
    rows = {e.id: e for e in pool.catalog.episodes(deleted=None)}
    assert sorted(rows) == sorted(e.id for e in a + b)
    assert rows[b[0].id].deleted and not rows[a[0].id].deleted
    assert {e.id: e.frames for e in pool.catalog.episodes(deleted=False)} == {e.id: e.frames for e in a}
    with pool.open_episode(a[0].id) as view:  # the recording itself, readable from the pool
        assert len(list(view.frames())) == 12
    # the files are the sources' own, not copies (hard links on one file system)
    assert (pool.root / rows[a[0].id].file).stat().st_ino == (first.root / a[0].file).stat().st_ino

    # restored at the source since: pooling again (as after an interruption) follows it
    from app.episode_ops import Restore

    second.edit(b[0].id, Restore())
    again = pool.pool_from([first, second])
    assert again.episodes == 3 and not pool.catalog.episode(b[0].id).deleted


def test_two_recordings_of_one_name_are_refused_not_silently_picked(tmp_path, monkeypatch):
    monkeypatch.delenv("SMIL_DATABASE_URL", raising=False)
    first, pool = DataDir(tmp_path / "first"), DataDir(tmp_path / "pool")
    ep = record(first, n=12)
    source = first.root / ep.file
    clash = pool.episodes_dir / source.name
    clash.write_bytes(b"not the same recording")
    with pytest.raises(SmilError, match="two recordings of one name"):
        pool.pool_from([first])
    # the same size is not the same recording: one byte flipped
    mended = bytearray(source.read_bytes())
    mended[len(mended) // 2] ^= 0xFF
    clash.write_bytes(bytes(mended))
    with pytest.raises(SmilError, match="two recordings of one name"):
        pool.pool_from([first])
    clash.write_bytes(source.read_bytes())  # a copy of the same bytes (another file system)
    assert pool.pool_from([first]).episodes == 1
