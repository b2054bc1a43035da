"""The scripted expert succeeds on both floors and on maps it has never seen."""

import pytest

from sim.env import as_world
from sim.expert import ToClassroomExpert, distinct_door_rules, make_expert
from sim.tasks import DOOR_RULES, TASKS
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


def _offsets_from_the_middle(world, seeds: int = 4) -> list[float]:
    """How far the to_classroom expert drives from the hallway's middle line, over its
    runs' hallway stretches (past their first 3 m, and 5 m or more from any door)."""
    import numpy as np

    from sim.expert import make_expert
    from sim.planner import grid_for
    from sim.trials import run_trials

    grid = grid_for(world)
    experts, trails = [], [[] for _ in range(seeds)]

    def act(env, _obs):  # the expert of each run, recording where it drives
        if not experts:
            for i in range(seeds):
                experts.append(make_expert(world, "to_classroom", i))
                experts[-1].reset(tuple(env.poses[i]))
        for i in np.flatnonzero(~env.done):
            trails[i].append(tuple(env.poses[i]))
        return [ex.act(tuple(env.poses[i])) for i, ex in enumerate(experts)]

    assert all(r.success for r in run_trials(world, "to_classroom", list(range(seeds)), act))
    doors = [r.door.center for r in world.regions if r.kind == "classroom" and r.door]
    out = []
    for trail in trails:
        x0, y0, _ = trail[0]
        out += [float(grid.hallway_offset[grid.cell(x, y)]) for x, y, _ in trail
                if np.hypot(x - x0, y - y0) > 3.0 and min(np.hypot(x - dx, y - dy) for dx, dy in doors) > 5.0]
    assert len(out) > 100 * seeds  # tens of metres of hallway each
    return out


@pytest.mark.parametrize("floor", ["floor3", "floor1"])
def test_to_classroom_keeps_to_the_middle_of_the_hallway_until_near_the_door(floor, monkeypatch):
    """A person drives down the hallway and turns in at the door; the shortest way drifts
    across the hallway towards a door 15 m off, which no camera image explains."""
    import numpy as np

    import sim.expert

    middle = np.median(_offsets_from_the_middle(as_world(floor)))
    monkeypatch.setattr(sim.expert, "CENTRE_PENALTY", 0.0)  # the shortest way
    shortest = np.median(_offsets_from_the_middle(as_world(floor)))
    assert middle < 0.4 and middle < 0.5 * shortest, (middle, shortest)


def _door_crossings(world, task: str, trials: int = 4, doors: str = "square") -> list[float]:
    """Where the expert's runs cross a classroom's door line: the distance from the door's
    centre as a share of the half width the robot's centre can use (0: the middle, 1: the
    frame grazed)."""
    results = run_expert_trials(world, task, trials, seed=100000, doors=doors)
    assert all(r.success for r in results), results
    out = []
    for r in results:
        regions = [world.region_at(x, y) for x, y, _ in r.path]
        for (x, y, _), a, b in zip(r.path[1:], regions, regions[1:]):
            if a is not None and b is not None and (a.kind == "classroom") != (b.kind == "classroom"):
                door = (a if a.kind == "classroom" else b).door
                out.append(door.off_axis(x, y) / (door.width / 2 - world.robot_radius))
                break
    assert len(out) == trials
    return out


@pytest.mark.parametrize("floor", ["floor3", "floor1"])
def test_to_classroom_goes_through_the_door_near_its_middle(floor):
    """The shortest way (the door rule `shortest`, one world for both: its door fields are
    kept per rule) cuts the corner and passes the near frame by about 0.1 m, where a policy
    that turns a little early hits it; the expert's way crosses near the middle."""
    import numpy as np

    world = as_world(floor)
    square = np.median(_door_crossings(world, "to_classroom"))
    cut = np.median(_door_crossings(world, "to_classroom", doors="shortest"))
    assert square < 0.35 and square < 0.6 * cut, (square, cut)


def test_square_in_takes_doors_square_into_a_classroom_and_the_shortest_way_out():
    world = as_world("floor1")
    for task, like in (("to_classroom", "square"), ("to_hallway", "shortest")):
        assert _door_crossings(world, task, doors="square-in") == _door_crossings(world, task, doors=like)
    assert _door_crossings(world, "to_hallway") != _door_crossings(world, "to_hallway", doors="shortest")
    # the way in is square's, so are its door fields: built once for both (a Dijkstra a classroom)
    fields = {rule: ToClassroomExpert(world, doors=rule).door_fields() for rule in DOOR_RULES}
    assert fields["square-in"] is fields["square"] and fields["shortest"] is not fields["square"]


def test_one_door_rule_a_route_is_what_drives_every_rule():
    """The rules distinct_door_rules leaves out drive routes of a rule it keeps (so the
    generator's check drives four goal-task runs, not six)."""
    world = as_world("floor1")
    assert distinct_door_rules("to_classroom") == ("square", "shortest")
    assert distinct_door_rules("to_hallway") == ("square", "square-in")
    assert distinct_door_rules("traverse_hallway") == distinct_door_rules("traverse_classroom") == ("square",)
    for task in ("to_classroom", "to_hallway"):
        routes = {rule: _door_crossings(world, task, doors=rule) for rule in DOOR_RULES}
        kept = distinct_door_rules(task)
        assert len({repr(routes[r]) for r in kept}) == len(kept)  # each kept rule its own route
        assert all(any(routes[r] == routes[k] for k in kept) for r in DOOR_RULES)


def test_an_unknown_door_rule_is_refused(straight_world):
    with pytest.raises(ValueError, match="square, square-in, shortest"):
        make_expert(straight_world, "to_classroom", 0, doors="round")
