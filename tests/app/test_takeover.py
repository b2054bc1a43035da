"""Shared autonomy: the driver takes over from a deployed policy by moving the stick and
hands back by letting go for the hold time; the episode keeps the policy's command, the
person's and which frames were interventions. The loop is stepped by hand on the teleop's
own clock (one call, one period): no wall-clock timing."""

from __future__ import annotations

import numpy as np
import pytest

from app.camera_hub import CameraHub
from app.control_loop import ControlLoop
from app.dart_noise import DartSettings
from app.robots.sim_robot import SimRobot
from app.status import PolicyStatus
from app.takeover import DEFAULT_HOLD_S, Takeover
from app.teleop import DEADMAN_S, Teleop
from sim.actions import STOP, Action
from sim.tasks import TASKS
from storage.datadir import DataDir
from storage.training_view import Selection, selection_summary, training_view

POLICY = Action(0.1, 0.2)  # what the stand-in policy always commands
PERSON = Action(-0.8, 0.5)


class StepClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class SteadyPolicy:
    """A command source with a policy's interface that always says POLICY (the control
    loop treats it as any deployed checkpoint)."""

    checkpoint_id = "steady"
    tasks = list(TASKS)

    def decide(self, obs) -> Action:
        return POLICY

    def describe(self, previous_id=None) -> PolicyStatus:
        return PolicyStatus(checkpoint_id=self.checkpoint_id, variant="smil", preset="cpu-quick",
                            input_size=[80, 60], inference_ms=0.0, previous_id=previous_id,
                            tasks=self.tasks)


@pytest.fixture
def rig(tmp_path):
    clock = StepClock()
    robot = SimRobot("floor3", 64, 48)
    robot.connect()
    teleop = Teleop(clock=clock)
    loop = ControlLoop(robot, teleop, CameraHub(), DataDir(tmp_path / "data"))
    loop.policy.put(SteadyPolicy())
    loop.set_mode("autonomous")
    teleop.claim("page")
    return loop, teleop, clock


def cycle(loop, clock, person: Action | None = None):
    """One control period: the driver's command (if any) arrives, then the loop runs."""
    if person is not None:
        loop.teleop.submit("page", person)
    loop._cycle()
    clock.now += loop.period
    return loop.last_action, loop.snapshot().takeover


def test_takeover_and_hand_back_follow_the_stick_and_the_hold(rig):
    loop, _, clock = rig
    action, state = cycle(loop, clock)
    assert action == POLICY and state.driver == "policy" and state.person is None
    action, state = cycle(loop, clock, PERSON)  # past the deadzone: the person, this cycle
    assert action == PERSON and state.driver == "person" and state.interventions == 1
    assert (state.policy.steering, state.person.steering) == (POLICY.steering, PERSON.steering)
    for _ in range(5):
        assert cycle(loop, clock, PERSON)[0] == PERSON
    released = Action(0.05, 0.0)  # inside the deadzone: let go
    hold_cycles = round(DEFAULT_HOLD_S / loop.period)
    for _ in range(hold_cycles):  # the person still drives (their released stick) until the hold
        action, state = cycle(loop, clock, released)
        assert state.driver == "person" and action == released
    action, state = cycle(loop, clock, released)
    assert action == POLICY and state.driver == "policy" and state.interventions == 1
    cycle(loop, clock, PERSON)
    assert loop.snapshot().takeover.interventions == 2


def test_a_deadman_expiry_during_a_takeover_is_a_stop_not_a_hand_back(rig):
    loop, _, clock = rig
    cycle(loop, clock, PERSON)
    cycles = round((DEADMAN_S + 3 * DEFAULT_HOLD_S) / loop.period)
    actions = [cycle(loop, clock)[0] for _ in range(cycles)]  # the page goes quiet
    assert actions[-1] == STOP and POLICY not in actions
    assert loop.snapshot().takeover.driver == "person"
    for _ in range(round(DEFAULT_HOLD_S / loop.period) + 1):  # back, and letting go on purpose
        action, state = cycle(loop, clock, Action(0.0, 0.0))
    assert action == POLICY and state.driver == "policy"


def test_the_emergency_stop_and_the_throttle_limit_hold_during_a_takeover(rig):
    loop, teleop, clock = rig
    teleop.max_throttle = 0.2
    assert cycle(loop, clock, PERSON)[0] == Action(PERSON.steering, 0.2)
    loop.set_estop(True)
    assert cycle(loop, clock, PERSON)[0] == STOP
    assert cycle(loop, clock)[0] == STOP  # and the policy gets nothing either
    loop.set_estop(False)


def test_dart_noise_applies_to_the_person_not_to_the_policy(rig):
    loop, _, clock = rig
    loop.dart.configure(DartSettings(enabled=True, sigma=((0.04, 0.0), (0.0, 0.01))), seed=1)
    assert all(cycle(loop, clock)[0] == POLICY for _ in range(3))
    noisy = [cycle(loop, clock, PERSON)[0] for _ in range(3)]
    assert all(a != PERSON for a in noisy)
    assert all(abs(a.steering - PERSON.steering) < 0.8 for a in noisy)


def test_a_mixed_episode_keeps_both_commands_and_trains_on_the_corrections_only(rig):
    loop, _, clock = rig
    loop.reset_robot("traverse_hallway")  # rules that cannot end it in 26 cycles
    episode_id = loop.start_recording()
    script = [None] * 6 + [PERSON] * 4 + [Action(0.0, 0.0)] * 11 + [None] * 5
    for person in script:
        cycle(loop, clock, person)
    ep = loop.stop_recording()
    assert ep.id == episode_id and ep.frames == len(script)
    # 4 frames pressed + 10 frames of the hold (released, still the person's)
    assert ep.interventions == 1 and ep.intervention_spans == [[6, 20]]
    assert ep.policy_spans == [[0, 6], [20, 26]]
    assert ep.autonomy == pytest.approx(12 / 26, abs=1e-4)
    with loop.data.open_episode(ep.id) as view:
        frames = list(view.frames())
    assert [f.intervention for f in frames] == [6 <= i < 20 for i in range(26)]
    assert all(f.policy.steering == POLICY.steering and f.policy.source == "policy" for f in frames)
    assert [f.label.source for f in frames] == ["human" if f.intervention else "policy" for f in frames]
    assert frames[7].label.steering == PERSON.steering and frames[2].label.steering == POLICY.steering

    def view_of(**kw):
        v = training_view(loop.data, Selection(**kw), (16, 12), ["hallway", "classroom"], 0.0)
        return sorted(v.frame_index.tolist()), v
    used, v = view_of()
    assert used == list(range(6, 20)) and v.correction.all()  # never the policy's own labels
    assert v.corrected == {"checkpoints": ["steady"], "dagger_iterations": []}  # whose
    assert view_of(policy_frames=True)[0] == list(range(26))
    assert view_of(corrections=False, policy_frames=True)[0] == list(range(6)) + list(range(20, 26))
    assert selection_summary(loop.data, Selection(), 0.0)["corrections"] == 14  # the form's count
    used, v = view_of(correction_window=3)
    assert used == list(range(3, 20)) and v.correction.all()
    before = v.frame_index < 6  # the window takes the correction's first command as its label
    assert np.allclose(v.actions[before], [PERSON.steering, PERSON.throttle])


def test_the_takeover_decision_on_its_own():
    clock = StepClock()
    t = Takeover(clock, hold_s=0.2, deadzone=0.1)
    assert t.decide(Action(0.05, 0.05), True, POLICY).driver == "policy"  # inside the deadzone
    d = t.decide(Action(0.0, -0.5), True, POLICY)  # reversing counts as input too
    assert d.driver == "person" and d.started and t.interventions == 1
    clock.now += 0.1
    assert t.decide(Action(0.0, 0.0), True, POLICY).driver == "person"
    clock.now += 0.15
    assert t.decide(Action(0.0, 0.0), True, POLICY).driver == "person"  # 0.15 s released
    clock.now += 0.06
    assert t.decide(Action(0.0, 0.0), True, POLICY).driver == "policy"
    t.reset()
    assert t.interventions == 0 and t.driver == "policy"
