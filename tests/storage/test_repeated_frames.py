"""A camera that hands back the same image (same capture time) must not merge two frames:
each frame has its own log_time and its index as the MCAP sequence."""

import dataclasses

from mcap.reader import make_reader

from storage.mcap_file import EpisodeFile
from storage.schema import EpisodeEnd
from storage.training_view import Selection, training_view
from tests.storage.helpers import PERIOD_NS, frame, meta


def _record_with_repeats(data, n=20):
    rec = data.start_recording(meta(data))
    for i in range(n):
        f = frame(i)
        capture = 1_000_000_000 + (i // 2) * 2 * PERIOD_NS  # every image handed back twice
        assert rec.put(dataclasses.replace(f, capture_ns=capture))
    return data.finish_recording(rec, "success")


def test_repeated_camera_frames_stay_separate_frames(data):
    ep = _record_with_repeats(data, 20)
    assert ep.frames == 20
    with data.open_episode(ep.id) as view:
        frames = list(view.frames())
        assert [f.index for f in frames] == list(range(20))
        assert frames[2].capture_ns == frames[3].capture_ns != frames[4].capture_ns
        assert view.frame(13).label == frame(13).label  # direct access agrees with order
        series = view.reader.series()
    assert series["label_throttle"] == [0.5] * 20  # no row left at zero
    with open(data.path_of(ep), "rb") as fh:  # the plain reader sees the frame index
        seqs = [m.sequence for _, c, m in make_reader(fh).iter_messages(topics=["/camera/image"])]
    assert seqs == list(range(20))


def test_frames_given_one_tick_time_are_not_merged(data):
    """A clock that steps back, or two ticks at one time: the writer keeps them apart."""
    rec = data.start_recording(meta(data))
    for i in range(10):
        rec.put(dataclasses.replace(frame(i), time_ns=1_000_000_000 + (i // 3) * PERIOD_NS))
    ep = data.finish_recording(rec, "success")
    with data.open_episode(ep.id) as view:
        times = [f.time_ns for f in view.frames()]
    assert len(times) == 10 and all(b > a for a, b in zip(times, times[1:]))


def test_a_file_whose_frames_share_log_times_reads_every_frame(data):
    """Files written before log_time was the tick's time: two frames at one log_time."""
    path = data.episodes_dir / "old.mcap"
    m = meta(data)
    with open(path, "wb") as fh:
        w = EpisodeFile(fh, m)
        for i in range(8):
            w.write(dataclasses.replace(frame(i), time_ns=1_000_000_000))
            w.last_ns = None  # write as the old writer did: the shared time kept
        w.finish(EpisodeEnd(8, 0, 0.4, "success"))
    data.rebuild_catalog()
    with data.open_episode(m.id) as view:
        assert [f.label for f in view.frames()] == [frame(i).label for i in range(8)]
        assert view.frame(5).label == frame(5).label
        assert view.reader.series()["label_steering"] == [frame(i).label.steering for i in range(8)]
    view = training_view(data, Selection(), (32, 24), ["hallway", "classroom"], val_fraction=0.0)
    assert len(view) == 8 and list(view.frame_index) == list(range(8))
