"""Training views: only used frames, labels beside them, split by episode, cached."""

import numpy as np
import pytest

from app.episode_ops import Delete, Relabel, Trim
from storage.training_view import Selection, selection_summary, split_by_episode, training_view
from tests.storage.helpers import frame, record

ENVS = ("hallway", "classroom")


@pytest.fixture
def data(data_on_both):
    """Selections are catalog queries: each runs on SQLite and on PostgreSQL."""
    return data_on_both


def test_view_holds_the_used_frames_decoded_and_resized(data):
    a = record(data, n=40, task="traverse_hallway")
    record(data, n=20, task="to_hallway")
    data.edit(a.id, Trim(5, 35))
    v = training_view(data, Selection(), (32, 24), ENVS)
    assert len(v) == 30 + 20 and v.images.shape == (50, 24, 32, 3) and v.images.dtype == np.uint8
    assert v.cameras == [(64, 48)]  # the size the frames were recorded at, for evaluation
    rows = np.flatnonzero(v.episode_index == v.episode_ids.index(a.id))
    assert v.frame_index[rows].tolist() == list(range(5, 35))
    first = rows[0]
    want = frame(5, "traverse_hallway")
    assert np.allclose(v.actions[first], (want.label.steering, want.label.throttle))
    assert np.allclose(v.executed[first], (want.executed.steering, want.executed.throttle))
    assert v.task_index[first] == 0 and v.environment_index[first] == 0
    # the pixels are the frame's: the left half's green channel encodes the frame number
    assert abs(int(v.images[first, 12, 4, 1]) - (255 - 35)) < 6


def test_selection_by_task_iteration_mode_and_deleted(data):
    a = record(data, n=10, task="traverse_hallway")
    b = record(data, n=10, task="to_hallway", dart_iteration=1)
    c = record(data, n=10, task="to_hallway", mode="manual")
    data.edit(c.id, Delete())
    assert training_view(data, Selection(tasks=("to_hallway",)), (16, 12), ENVS).episode_ids == [b.id]
    assert training_view(data, Selection(dart_iterations=(0,)), (16, 12), ENVS).episode_ids == [a.id]
    assert training_view(data, Selection(modes=("expert",)), (16, 12), ENVS).episode_ids == sorted(
        [a.id, b.id])
    with pytest.raises(ValueError, match="no episodes match"):
        training_view(data, Selection(modes=("manual",)), (16, 12), ENVS)


def test_cache_is_rebuilt_only_when_it_must_be(data):
    a = record(data, n=20)
    record(data, n=20)
    first = training_view(data, Selection(), (16, 12), ENVS)
    assert first.built
    again = training_view(data, Selection(), (16, 12), ENVS)
    assert not again.built and again.key == first.key
    data.edit(a.id, Trim(2, 18))  # an edit changes what training sees
    trimmed = training_view(data, Selection(), (16, 12), ENVS)
    assert trimmed.built and trimmed.key != first.key and len(trimmed) == 36
    assert training_view(data, Selection(), (24, 18), ENVS).built  # another size
    data.edit(a.id, Relabel("to_hallway", from_frame=5))
    relabelled = training_view(data, Selection(), (16, 12), ENVS)
    assert relabelled.built and 3 in relabelled.task_index


def test_split_is_by_episode(data):
    for _ in range(10):
        record(data, n=8)
    v = training_view(data, Selection(), (16, 12), ENVS, val_fraction=0.3)
    val_eps = set(v.episode_index[v.is_val])
    train_eps = set(v.episode_index[~v.is_val])
    assert val_eps and train_eps and not (val_eps & train_eps)
    assert len(val_eps) == 3
    assert split_by_episode(["a", "b"], 0.2, 0) and not split_by_episode(["a"], 0.2, 0)


def test_views_of_other_seeds_share_one_cache_and_split_apart(data):
    for _ in range(10):
        record(data, n=8, task="traverse_hallway")
    first = training_view(data, Selection(), (16, 12), ENVS, val_fraction=0.3, seed=0)
    splits = {0: set(first.episode_index[first.is_val])}
    for seed in (1, 2, 3):
        v = training_view(data, Selection(), (16, 12), ENVS, val_fraction=0.3, seed=seed)
        assert not v.built and v.key == first.key  # the frames were decoded once
        ids = [v.episode_ids[i] for i in set(v.episode_index[v.is_val])]
        assert sorted(ids) == sorted(split_by_episode(v.episode_ids, 0.3, seed, ["traverse_hallway"] * 10))
        splits[seed] = set(v.episode_index[v.is_val])
        # an open view split again (an ensemble's members) is the view opened with that seed
        assert np.array_equal(first.split(0.3, seed).is_val, v.is_val)
    assert len({frozenset(s) for s in splits.values()}) > 1  # the seed draws the split
    again = training_view(data, Selection(), (16, 12), ENVS, val_fraction=0.3, seed=0)
    assert set(again.episode_index[again.is_val]) == splits[0]


def test_split_keeps_training_episodes_of_every_task():
    ids = [f"e{i}" for i in range(8)]
    tasks = ["t0", "t0", "t1", "t1", "t2", "t2", "t3", "t3"]
    for seed in range(20):
        val = split_by_episode(ids, 0.5, seed, tasks)
        assert len(val) == 4
        for t in set(tasks):
            members = {i for i, g in zip(ids, tasks) if g == t}
            assert members - val and members & val


def test_the_summary_counts_what_the_view_will_hold(data):
    a = record(data, n=40, task="traverse_hallway")
    b = record(data, n=30, task="to_hallway")
    c = record(data, n=10, task="to_hallway")
    data.edit(a.id, Trim(5, 35))
    data.edit(b.id, Relabel("to_classroom", from_frame=10))
    data.edit(c.id, Delete())
    summary = selection_summary(data, Selection())
    v = training_view(data, Selection(), (32, 24), ENVS)
    assert summary["episodes"] == len(v.episode_ids) == 2
    assert summary["frames"] == len(v) == 30 + 30
    assert summary["frames_by_task"] == {"traverse_hallway": 30, "to_hallway": 10, "to_classroom": 20}
    assert np.bincount(v.task_index, minlength=4).tolist() == [30, 0, 20, 10]


def test_frames_of_a_task_not_selected_are_left_out_of_the_view_and_the_form(data):
    a = record(data, n=40, task="traverse_hallway")
    record(data, n=10, task="traverse_hallway")
    data.edit(a.id, Relabel("to_classroom", from_frame=20))  # the second half is another task
    only = Selection(tasks=("traverse_hallway",))
    view = training_view(data, only, (32, 24), ENVS)
    assert len(view) == 30 and set(view.task_index.tolist()) == {0}
    everything = training_view(data, Selection(), (32, 24), ENVS)
    assert len(everything) == 50 and set(everything.task_index.tolist()) == {0, 2}
    form = selection_summary(data, only, val_fraction=0.5)
    assert form["frames"] == 30 and form["frames_by_task"] == {"traverse_hallway": 30}
    assert sum(form["split"]["traverse_hallway"].values()) == 30
    asked = selection_summary(data, Selection(tasks=("traverse_hallway", "to_hallway")))
    assert "no frames of to_hallway: the policy will not drive it" in asked["problems"]
