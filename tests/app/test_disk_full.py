"""A disk that fills while recording: the recording stops at once with a message on the
status (the page shows it) and in the log, the server keeps serving, a new recording is
refused with 507, the server starts again on the full disk with a warning, and what was
written is salvaged once there is room. A read-only folder refuses a recording with 507.
On a real tmpfs (tests/app/disk_full_scenario.py)."""

import json
import subprocess
import sys

from storage.datadir import DataDir


def test_a_full_disk_stops_the_recording_and_keeps_what_was_written(tmp_path):
    mount, out = tmp_path / "mnt", tmp_path / "out"
    mount.mkdir()
    out.mkdir()
    p = subprocess.run(["unshare", "-rm", sys.executable, "-m", "tests.app.disk_full_scenario",
                        str(mount), str(out)], capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr  # needs unshare (util-linux) and user namespaces
    report = json.loads(p.stdout.strip().splitlines()[-1])
    eid = report["episode_id"]
    assert report["recording_error"].startswith(eid) and "No space left" in report["recording_error"]
    assert "recording stopped" in p.stderr and "No space left" in p.stderr  # in the log
    assert report["storage_low"] is True
    assert report["stop_answer"] == 409  # nothing left to stop: it stopped by itself
    assert report["restart_recording"][0] == 507 and "No space left" in report["restart_recording"][1]
    assert report["serving"] == 200
    assert report["part_files"] == [f"{eid}.mcap.part"]  # kept; no empty file for the refusal
    assert report["second_start_status"] is True  # it started, and says space is low
    code, detail = report["read_only"]["start"]  # an unwritable folder: refused, said why
    assert code == 507 and "Read-only file system" in detail and report["read_only"]["serving"] == 200
    data = DataDir(out / "data")  # a disk with room: the frames written are an episode
    (ep,) = data.catalog.episodes()
    assert ep.id == eid and ep.recovered and ep.frames > 5
    with data.open_episode(eid) as view:
        assert len(list(view.frames())) == ep.frames
