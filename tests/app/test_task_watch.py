"""A recording in the simulator ends itself by its task's rules (Table I), with the
outcome recorded; one too short to be a demonstration is set aside. The control loop is
stepped by hand here (no thread, no clock): each call is one control period."""

from __future__ import annotations

import time

import pytest

from app.camera_hub import CameraHub
from app.control_loop import MIN_EPISODE_S, ControlLoop
from app.robots.sim_robot import SimRobot
from app.teleop import Teleop
from sim.actions import Action
from storage.datadir import DataDir


@pytest.fixture
def loop(tmp_path):
    robot = SimRobot("floor3", 64, 48)
    robot.connect()
    yield ControlLoop(robot, Teleop(), CameraHub(), DataDir(tmp_path / "data"))


def run_until_it_ends(loop, max_cycles):
    n = 0
    for n in range(max_cycles):  # noqa: B007 - the count is the answer
        if loop.recording() is None:
            break
        loop._cycle()
    deadline = time.monotonic() + 10  # the file is closed in the background
    while (loop.last_episode is None or loop.data.catalog.episodes(deleted=None) == []) \
            and time.monotonic() < deadline:
        time.sleep(0.02)
    return n


@pytest.mark.parametrize("task,outcome,within_s", [
    ("to_hallway", "success", 60.0),  # the expert reaches the hallway before the limit
    ("traverse_classroom", "success", 30.0),  # a traverse task succeeds by lasting its limit
])
def test_an_expert_recording_ends_on_its_tasks_own_rule(loop, task, outcome, within_s):
    loop.set_task(task)
    loop.reset_robot(task, seed=3)
    loop.set_mode("expert")
    eid = loop.start_recording()
    assert loop.snapshot().recording.time_limit_s == within_s
    cycles = run_until_it_ends(loop, int(within_s / loop.period) + 20)
    assert loop.recording() is None and cycles * loop.period <= within_s + 0.1
    last = loop.snapshot().last_episode
    assert (last.episode_id, last.outcome, last.ended_by, last.discarded) == (eid, outcome, "task", False)
    assert last.why and loop.data.catalog.episode(eid).outcome == outcome


def test_a_person_driving_into_a_wall_ends_a_hallway_traverse_as_a_failure(loop):
    loop.reset_robot("traverse_hallway", seed=2)
    eid = loop.start_recording()
    loop.teleop.claim("me")
    for i in range(int(60 / loop.period)):  # turn to a side, then full ahead
        loop.teleop.submit("me", Action(1.0, 0.0) if i < 7 else Action(0.0, 1.0))
        loop._cycle()
        if loop.recording() is None:
            break
    run_until_it_ends(loop, 0)
    last = loop.last_episode
    assert last.ended_by == "task" and last.outcome in ("collision", "entered_classroom")
    assert loop.data.catalog.episode(eid).outcome == last.outcome


def test_a_recording_shorter_than_the_minimum_is_set_aside(loop):
    eid = loop.start_recording()
    for _ in range(int(MIN_EPISODE_S / loop.period) - 4):
        loop._cycle()
    ep = loop.stop_recording()
    assert ep.id == eid and ep.deleted and "shorter than" in ep.notes
    assert loop.last_episode.discarded and loop.data.catalog.episodes() == []
    loop.start_recording()
    for _ in range(int(MIN_EPISODE_S / loop.period)):  # long enough: kept
        loop._cycle()
    assert not loop.stop_recording().deleted
