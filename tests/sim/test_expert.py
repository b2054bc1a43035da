"""The scripted expert succeeds on both floors and on maps it has never seen."""

import pytest

from sim.env import as_world
from sim.tasks import TASKS
from sim.trials import run_expert_trials, summarize


@pytest.mark.parametrize("floor", ["floor3", "floor1"])
@pytest.mark.parametrize("task", TASKS)
def test_expert_succeeds_on_seeded_trials(floor, task):
    results = run_expert_trials(as_world(floor), task, trials=3, seed=100)
    assert all(r.success for r in results), results


@pytest.mark.parametrize("task", TASKS)
def test_expert_works_on_any_valid_map(l_world, straight_world, task):
    for world in (l_world, straight_world):
        results = run_expert_trials(world, task, trials=2, seed=5)
        assert all(r.success for r in results), (world.spec.name, results)


def test_summary_has_the_contract_fields():
    results = run_expert_trials(as_world("floor3"), "to_hallway", trials=2, seed=0)
    s = summarize(results)["to_hallway"]
    assert s["trials"] == 2 and s["success_rate"] == 1.0
    assert s["mean_duration_s"] > 5 and s["std_duration_s"] >= 0


def test_unreachable_goal_is_reported_not_hidden(straight_world):
    from sim.expert import make_expert
    from sim.mapfile import parse_map
    from sim.world import World
    from tests.sim import maps

    d = maps.straight()  # wall off classroom A's interior behind a barrier at y = 3.9
    d["walls"].append({"from": [4, 3.9], "to": [10, 3.9], "material": "wall"})
    world = World(parse_map(d, "walled"))
    ex = make_expert(world, "to_hallway", 0)
    ex.reset((9.4, 8.4, -2.4))
    assert not ex.reachable
