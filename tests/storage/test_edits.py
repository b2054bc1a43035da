"""Trim, relabel, environment mark, delete and restore change what the reader yields and
nothing else; the recording itself is never rewritten."""

import hashlib

import pytest

from app.episode_ops import Delete, MarkEnvironment, Notes, Relabel, Restore, Trim
from storage.datadir import EditError
from storage.edits import Edits
from storage.reader import EpisodeReader
from tests.storage.helpers import record


@pytest.fixture
def data(data_on_both):
    """Every edit is tested on both catalogs: SQLite and PostgreSQL."""
    return data_on_both


def _frames(data, ep_id):
    with data.open_episode(ep_id) as v:
        return list(v.frames())


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_trim_limits_the_frames_and_nothing_else(data):
    ep = record(data, n=50)
    before = _frames(data, ep.id)
    digest = _digest(data.path_of(ep))
    data.edit(ep.id, Trim(5, 40))
    after = _frames(data, ep.id)
    assert [f.index for f in after] == list(range(5, 40))
    assert after == before[5:40]
    assert _digest(data.path_of(ep)) == digest
    assert data.catalog.episode(ep.id).used_range == (5, 40)
    data.edit(ep.id, Trim(0, None))
    assert _frames(data, ep.id) == before


@pytest.mark.parametrize("start,end", [(-1, 10), (10, 10), (0, 51), (30, 20)])
def test_bad_trims_are_refused(data, start, end):
    ep = record(data, n=50)
    with pytest.raises(EditError, match="does not fit"):
        data.edit(ep.id, Trim(start, end))


def test_relabel_whole_episode_and_from_a_frame(data):
    ep = record(data, n=40, task="traverse_hallway")
    data.edit(ep.id, Relabel("to_classroom", from_frame=25))
    fs = _frames(data, ep.id)
    assert {f.task for f in fs[:25]} == {"traverse_hallway"}
    assert {(f.task, f.task_index) for f in fs[25:]} == {("to_classroom", 2)}
    assert data.catalog.episode(ep.id).task == "traverse_hallway"
    data.edit(ep.id, Relabel("to_hallway"))
    assert {f.task_index for f in _frames(data, ep.id)} == {3}
    assert data.catalog.episodes(task="to_hallway")[0].id == ep.id
    with pytest.raises(EditError):
        data.edit(ep.id, Relabel("to_hallway", from_frame=40))


def test_environment_mark(data):
    ep = record(data, n=50)  # recorded: hallway before frame 30, classroom after
    data.edit(ep.id, MarkEnvironment(12, "hallway", "classroom"))
    envs = [f.environment for f in _frames(data, ep.id)]
    assert envs == ["hallway"] * 12 + ["classroom"] * 38
    data.edit(ep.id, MarkEnvironment(clear=True))
    assert [f.environment for f in _frames(data, ep.id)][29:31] == ["hallway", "classroom"]


def test_delete_and_restore(data):
    keep, gone = record(data, n=10), record(data, n=10)
    data.edit(gone.id, Delete())
    assert [e.id for e in data.catalog.episodes()] == [keep.id]
    assert [e.id for e in data.catalog.episodes(deleted=True)] == [gone.id]
    assert data.path_of(gone).exists()  # soft: the file stays
    data.edit(gone.id, Restore())
    assert {e.id for e in data.catalog.episodes()} == {keep.id, gone.id}


def test_export_writes_the_used_frames_with_edits(data, tmp_path):
    ep = record(data, n=50)
    data.edit(ep.id, Trim(10, 20))
    data.edit(ep.id, Relabel("to_hallway", from_frame=15))
    out = data.export(ep.id, tmp_path / "out.mcap")
    with EpisodeReader(out) as r:
        fs = list(r.frames())
        assert r.meta.extra["exported_from"] == ep.id
    assert len(fs) == 10
    assert [f.task for f in fs] == ["to_classroom"] * 5 + ["to_hallway"] * 5
    assert fs[0].jpeg == _frames(data, ep.id)[0].jpeg


def test_the_review_series_matches_the_frames_with_the_edits_applied(data):
    ep = record(data, n=40, task="traverse_hallway")
    data.edit(ep.id, Relabel("to_classroom", from_frame=25))
    data.edit(ep.id, MarkEnvironment(12))
    ep = data.catalog.episode(ep.id)
    with data.open_episode(ep.id) as view:
        frames = [view.frame(i) for i in range(40)]  # every recorded frame, edits applied
        series = Edits.of_row(ep).apply_to_series(view.reader.series())
    assert series["t"] == [f.t for f in frames]
    assert series["label_steering"] == [f.label.steering for f in frames]
    assert series["executed_throttle"] == [f.executed.throttle for f in frames]
    assert series["task_index"] == [f.task_index for f in frames] == [0] * 25 + [2] * 15
    assert series["environment"] == [f.environment for f in frames]
    assert series["environment"][11:13] == ["hallway", "classroom"]


def test_edits_applied_together_change_nothing_when_one_does_not_fit(data):
    ep = record(data, n=20)
    with pytest.raises(EditError):
        data.edit(ep.id, Trim(2, 10), Notes("x"), MarkEnvironment(999))
    again = data.catalog.episode(ep.id)
    assert (again.trim_start, again.trim_end, again.notes, again.env_change) == (0, None, "", None)
    done = data.edit(ep.id, Trim(2, 10), Notes("x"))
    assert (done.trim_start, done.trim_end, done.notes) == (2, 10, "x")


def test_positions_are_every_frames_pose(data):
    ep = record(data, n=12)
    with data.open_episode(ep.id) as view:
        assert view.reader.positions() == [f.pose[:2] for f in view.reader.frames()]
