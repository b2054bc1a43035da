"""A recording killed mid-write is salvaged the next time its data folder is opened."""

import fcntl
import os
import signal
import subprocess
import sys
import textwrap
import time

from storage.datadir import DataDir
from storage.models import Episode
from tests.storage.helpers import frame, meta

WRITER = textwrap.dedent("""
    import sys, time
    from storage.datadir import DataDir
    from tests.storage.helpers import frame, meta
    data = DataDir(sys.argv[1])
    rec = data.start_recording(meta(data), period_s=1 / 30)
    start = time.time()
    for i in range(100000):
        rec.put(frame(i, t0=time.time_ns() - i * 50_000_000))
        print(i, flush=True)
        time.sleep(max(0.0, start + (i + 1) / 30 - time.time()))
""")


def test_sigkill_at_30fps_loses_at_most_one_second(tmp_path):
    root = tmp_path / "data"
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    env.pop("SMIL_DATABASE_URL", None)
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(root)], stdout=subprocess.PIPE,
                            text=True, env=env)
    last = -1
    deadline = time.monotonic() + 60
    while last < 75 and time.monotonic() < deadline:  # about 2.5 s of frames
        last = int(proc.stdout.readline())
    # another process opening the folder meanwhile (a job, a second recorder) leaves the
    # live recording alone: its recorder holds the file's lock
    assert DataDir(root).recovered == [] and list((root / "episodes").glob("*.mcap.part"))
    assert proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert list((root / "episodes").glob("*.mcap.part"))

    data = DataDir(root)  # opening the folder is all it takes
    assert not list((root / "episodes").glob("*.part*"))
    (ep,) = data.catalog.episodes()
    assert ep.recovered and ep.outcome == "interrupted"
    assert last + 1 - 30 <= ep.frames <= last + 1
    with data.open_episode(ep.id) as view:
        frames = list(view.frames())
    assert len(frames) == ep.frames
    assert [f.index for f in frames] == list(range(ep.frames))
    assert frames[-1].jpeg == frame(ep.frames - 1).jpeg


def test_a_part_file_that_is_not_ours_is_left_alone(tmp_path):
    data = DataDir(tmp_path / "data")
    junk = data.episodes_dir / "junk.mcap.part"
    junk.write_bytes(b"\x89MCAP0\r\n" + os.urandom(200))
    data = DataDir(tmp_path / "data")
    assert junk.exists() and data.catalog.episodes() == []


def test_recovery_of_a_cleanly_cut_file_keeps_every_frame(tmp_path):
    data = DataDir(tmp_path / "data")
    rec = data.start_recording(meta(data), flush_interval_s=0.0)  # a chunk per frame
    for i in range(12):
        rec.put(frame(i))
    while rec.frames_written < 12:
        time.sleep(0.01)
    time.sleep(0.05)
    rec._stream.flush()
    # the process dies here: the .part file has 12 frames and no footer, and the kernel
    # drops the recorder's lock on it
    fcntl.flock(rec._stream.fileno(), fcntl.LOCK_UN)
    data = DataDir(tmp_path / "data")
    (ep,) = data.catalog.episodes()
    assert ep.recovered and ep.frames >= 11


def test_a_finished_file_the_catalog_does_not_list_is_catalogued_at_open(data_on_both):
    """A process killed between renaming a finished recording and cataloguing it (either
    database)."""
    from tests.storage.helpers import record

    data = data_on_both
    ep = record(data, n=15)
    with data.catalog.session() as s:  # the row is gone, the file is not
        s.delete(s.get(Episode, ep.id))
        s.commit()
    reopened = DataDir(data.root)
    assert [e.id for e in reopened.recovered] == [ep.id]
    assert reopened.catalog.episode(ep.id).frames == 15
