"""The teleop command store on its own clock: the deadman, who may drive, the limit."""

from app.teleop import DEADMAN_S, Teleop
from sim.actions import Action


class StepClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_a_command_lives_for_the_deadman_and_then_reads_as_a_stop():
    clock = StepClock()
    t = Teleop(clock=clock)
    assert t.current() == (Action(0.0, 0.0), False)  # nobody driving, from the first instant
    assert t.claim("a") and t.current() == (Action(0.0, 0.0), False)  # driving, nothing sent
    assert t.submit("a", Action(0.2, 0.5))
    clock.now += DEADMAN_S - 0.01
    assert t.current() == (Action(0.2, 0.5), True)
    clock.now += 0.02
    assert t.current() == (Action(0.0, 0.0), False)
    assert t.submit("a", Action(0.0, 0.4)) and t.current() == (Action(0.0, 0.4), True)


def test_only_the_driver_commands_and_taking_over_or_leaving_stops():
    clock = StepClock()
    t = Teleop(clock=clock)
    t.claim("a")
    t.submit("a", Action(0.0, 1.0))
    assert not t.claim("b") and not t.submit("b", Action(0.0, -1.0))
    assert t.current() == (Action(0.0, 1.0), True)
    assert t.claim("b", take_over=True) and t.current() == (Action(0.0, 0.0), False)
    t.submit("b", Action(0.0, 0.3))
    t.release("b")
    assert t.driver() is None and t.current() == (Action(0.0, 0.0), False)


def test_the_throttle_limit_is_enforced_on_what_is_stored():
    t = Teleop(max_throttle=0.3, clock=StepClock())
    t.claim("a")
    t.submit("a", Action(0.5, -1.0))
    assert t.current()[0] == Action(0.5, -0.3)
