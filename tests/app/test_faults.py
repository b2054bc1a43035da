"""Bounded versions of the reliability bench's faults (bench/reliability_bench.py): a
SIGKILL at three moments of a recording, a stalled and a dropped network mid-drive, and
stalled viewers beside live ones. What a user would notice: what is lost, and whether the
robot stops and the loop keeps its rate."""

import pytest

from bench.reliability_bench import kill_during_recording, network_drop, viewers_load


@pytest.mark.parametrize("moment", ["start", "middle", "stop"])
def test_a_killed_server_loses_at_most_the_last_half_second(moment):
    r = kill_during_recording(moment, recording_s=1.5)
    assert r["episodes"] == 1, r  # the recording is in the catalog at the next start
    assert r["lost_frames"] <= 12, r  # the recorder hands chunks to the OS every 0.5 s


@pytest.mark.parametrize("how", ["stalled", "dropped"])
def test_the_robot_stops_when_the_drivers_network_stalls_or_drops(how):
    r = network_drop(how)
    assert r["stop_after_ms"] is not None and r["stop_after_ms"] < 1000, r


def test_stalled_viewers_do_not_stop_the_loop_or_the_live_viewers():
    r = viewers_load(viewers=6, stalled=3, seconds=2.0)
    assert r["hz"] > 15, r  # 20 Hz target: the loop went on at about its rate
