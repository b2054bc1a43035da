"""A recording in the simulator ends itself by its task's own rules (the paper's Table I):
success, a failure (a collision too many, the wrong room, the time limit) or, for the
traverse tasks, lasting the time limit. The control loop asks after every step.

Only where the robot knows its world (the simulator, the emulated Create 2): on a real
robot nothing knows where the classroom is, and the person ends the recording.
A forgiven collision is counted as the rules count it, but the robot is not moved back
(the evaluation's second chance): the person driving backs out.
"""

from __future__ import annotations

from dataclasses import dataclass

from sim.rules import TASK_RULES, StepContext, TaskMonitor, Verdict
from sim.world import World

OUTCOME_WORDS = {  # what each rule's outcome means, for a person
    "success": "the task's goal was reached (or it lasted its time limit)",
    "timeout": "the time limit passed before the goal was reached",
    "collision": "it hit something",
    "second_collision": "it hit something a second time",
    "entered_classroom": "it entered a classroom",
    "left_classroom": "it left the classroom",
    "passed_two_classrooms": "it drove past the two nearest classrooms",
}


@dataclass(frozen=True)
class TaskEnd:
    outcome: str  # "success" or the failure reason
    t: float  # s into the episode


class TaskWatch:
    def __init__(self, world: World, task: str, pose: tuple[float, float, float],
                 collisions: int, period: float):
        self.world, self.task, self.period = world, task, period
        self.time_limit = TASK_RULES[task].time_limit
        self.monitor = TaskMonitor(task)
        x, y, _ = pose
        self.start_region = world.region_at(x, y)
        self.monitor.reset(world, x, y, self.start_region)
        self.t = 0.0
        self._collisions0 = self._seen = collisions

    def step(self, pose: tuple[float, float, float], collisions: int) -> TaskEnd | None:
        """After one control period: the end of the episode, if its rules say so."""
        self.t += self.period
        x, y, _ = pose
        collided = collisions > self._seen
        self._seen = collisions
        v: Verdict = self.monitor.check(StepContext(
            self.world, x, y, self.t, self.world.region_at(x, y), self.start_region, collided,
            collisions - self._collisions0))
        if not v.done:
            return None
        return TaskEnd("success" if v.success else (v.failure_reason or "failed"), self.t)
