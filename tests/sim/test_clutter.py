"""Clutter randomization: a seed gives one arrangement of the loose obstacles (the hallway
clutter, what stands against a classroom's wall) and of the closed doors on the hallway's
walls, the rest of the floor stays the floor,
each obstacle stays in its region, the arrangement obeys the placement rules (doors,
starts, passage, spacing, walls), and the expert still drives every task on it."""

import dataclasses
import math

import numpy as np
import pytest

from sim import clutter
from sim.clutter import Arrangement, extent
from sim.generate import floor_for_seed
from sim.mapfile import load_map, parse_map
from sim.tasks import TASKS
from sim.trials import run_expert_trials
from sim.world import World


def _walls(spec) -> World:
    return World(dataclasses.replace(spec, obstacles=()))


def _region(spec, ob) -> str:
    return _walls(spec).region_at(*ob.center).id


def _loose(spec):
    """The obstacles rearranged: every one in a hallway, and the classrooms' against a wall."""
    walls = _walls(spec)
    return [o for o in spec.obstacles
            if walls.region_at(*o.center).kind == "hallway" or clutter._against_wall(walls, o)]


def _closed_doors(spec):
    """The walls mounted flat on a hallway wall."""
    return [spec.walls[i] for i in sorted(clutter._panels(spec, _walls(spec)))]


def _floors():
    yield load_map("floor3")
    yield load_map("floor1")
    for seed in (2, 5):  # generated: other hallway shapes, widths and clutter
        doc = floor_for_seed(seed, 0)
        yield parse_map(doc, source=doc["name"])


def _furniture(spec):
    """What stays in its room but moves with it: the classrooms' free-standing pieces."""
    loose = set(_loose(spec))
    return [o for o in spec.obstacles if o not in loose]


def test_a_seed_gives_one_arrangement_and_only_the_loose_obstacles_go_elsewhere():
    spec = load_map("floor1")
    a, b, c = Arrangement(4).apply(spec), Arrangement(4).apply(spec), Arrangement(5).apply(spec)
    assert a == b and a != c and a != spec
    assert (a.name, a.walls, a.regions, a.starts, a.materials) == \
        (spec.name, spec.walls, spec.regions, spec.starts, spec.materials)
    before = _loose(spec)
    furniture = _furniture(spec)
    assert a.obstacles[:len(furniture)] == tuple(furniture)  # first, in the floor's order, unmoved
    moved = a.obstacles[len(furniture):]
    full = Arrangement(4, doors=True, furniture=True).apply(spec)  # the closed doors, the furniture move too
    assert set(spec.walls) - set(full.walls) == set(_closed_doors(spec))
    assert full.obstacles[:len(furniture)] != tuple(furniture)
    doors = Arrangement(4, doors=True).apply(spec)  # the closed doors move, the furniture stays
    assert set(spec.walls) - set(doors.walls) == set(_closed_doors(spec))
    assert doors.obstacles[:len(furniture)] == tuple(furniture)
    kinds = {k: Arrangement.of_kind(4, k).apply(spec) for k in clutter.KINDS}
    assert (kinds["random"], kinds["doors"], kinds["full"]) == (a, doors, full)
    assert sorted((o.material, _region(a, o)) for o in moved) == \
        sorted((o.material, _region(spec, o)) for o in before)  # each in its own room
    assert {o.center for o in moved}.isdisjoint({o.center for o in before})
    assert any(_walls(spec).region_at(*o.center).kind == "classroom" for o in moved)  # floor 1's pillars


def test_a_classrooms_desks_and_chairs_move_together_and_stay_in_it():
    spec = load_map("floor1")
    furniture = _furniture(spec)
    rooms = {_region(spec, o) for o in furniture}
    assert len(rooms) == 4 and all(_walls(spec).region_at(*o.center).kind == "classroom" for o in furniture)
    shifted = 0
    for seed in range(3):
        floor = Arrangement(seed, doors=True, furniture=True).apply(spec, check=False)
        after = floor.obstacles[:len(furniture)]
        assert [(o.material, _region(spec, o)) for o in furniture] == \
            [(o.material, _region(floor, o)) for o in after]
        for room in rooms:
            moves = np.array([np.subtract(n.center, o.center) for o, n in zip(furniture, after)
                              if _region(spec, o) == room])
            shift = moves.mean(axis=0)
            assert np.abs(shift).max() <= clutter.FURNITURE_SHIFT + clutter.FURNITURE_JITTER
            assert np.abs(moves - shift).max() <= 2 * clutter.FURNITURE_JITTER + 1e-3  # rows stay rows
            shifted += np.hypot(*shift) > 0.1
    assert shifted >= 6  # of 12 rooms drawn, most move


@pytest.mark.parametrize("spec", list(_floors()), ids=lambda s: s.name)
def test_every_arrangement_keeps_doors_starts_and_a_way_past_clear(spec):
    doors = [r.door.center for r in spec.regions if r.door is not None]
    starts = [p[:2] for poses in spec.starts.values() for p in poses]
    for seed in range(3):
        floor = Arrangement(seed, doors=True, furniture=True).apply(spec, check=False)
        assert floor != spec
        moved = floor.obstacles[len(_furniture(spec)):]
        for o in moved:
            e = extent(o)
            assert min(math.dist(o.center, d) for d in doors) >= e + clutter.DOOR_CLEAR
            assert min(math.dist(o.center, s) for s in starts) >= e + clutter.START_CLEAR
            assert all(math.dist(o.center, p.center) >= e + extent(p) + clutter.APART
                       for p in floor.obstacles if p != o)
        # what stood against a wall still does (as far from it); a free-standing one may too
        assert sum(clutter._against_wall(_walls(floor), o) for o in moved) >= \
            sum(clutter._against_wall(_walls(spec), o) for o in _loose(spec)) > 0


def test_closed_doors_move_to_either_side_of_the_hallway_clear_of_the_doorways():
    spec = load_map("floor3")  # its six closed doors all hang on the right-hand wall (y = 0)
    before = _closed_doors(spec)
    assert len(before) == 6 and all(w.start[1] < 0.1 for w in before)
    fixed = [w for w in spec.walls if w not in before]
    fixed_segs = np.array([(*w.start, *w.end) for w in fixed])
    doorways = [r.door.center for r in spec.regions if r.door is not None]
    left = 0
    for seed in range(4):
        floor = Arrangement(seed, doors=True, furniture=True).apply(spec, check=False)
        after = [w for w in floor.walls if w not in fixed]
        assert [w for w in floor.walls if w in fixed] == fixed  # the walls stay the walls
        assert set(after).isdisjoint(before)
        assert sorted((w.material, round(math.dist(w.start, w.end), 2)) for w in after) == \
            sorted((w.material, round(math.dist(w.start, w.end), 2)) for w in before)
        assert _closed_doors(floor) == after  # each flat on a wall, facing the hallway
        for w in after:
            half = math.dist(w.start, w.end) / 2
            middle = np.add(w.start, w.end) / 2
            assert min(math.dist(middle, d) for d in doorways) >= half + clutter.DOOR_CLEAR
            assert all(clutter._nearest_wall(fixed_segs, *end)[0] <= clutter.PANEL_GAP
                       for end in (w.start, w.end))
        left += sum(w.start[1] > 2.9 and w.end[1] > 2.9 for w in after)
    assert left > 0  # the classroom doors' side holds closed doors too


def test_the_expert_drives_every_task_on_a_rearranged_floor():
    world = World(Arrangement(11, doors=True, furniture=True).apply(load_map("floor3")))
    for task in TASKS:
        results = run_expert_trials(world, task, 4, seed=300)
        assert all(r.success for r in results), (task, [r.failure_reason for r in results])


def test_a_floor_no_arrangement_fits_keeps_its_own_clutter(monkeypatch):
    spec = load_map("floor3")
    monkeypatch.setattr(clutter, "PASSAGE", 50.0)  # no hallway leaves 50 m to pass
    assert Arrangement(1).apply(spec) == spec


def test_pillars_adds_one_against_a_wall_of_every_classroom_and_the_expert_still_drives():
    spec = load_map("floor3")  # its classrooms have no pillar; floor 1's have one each
    random = Arrangement.of_kind(4, "random").apply(spec)
    floor = Arrangement.of_kind(4, "pillars").apply(spec)
    assert floor == Arrangement.of_kind(4, "pillars").apply(spec) != random
    assert floor.walls == spec.walls and floor.starts == spec.starts
    added = floor.obstacles[len(spec.obstacles):]
    classrooms = [r.id for r in spec.regions if r.kind == "classroom"]
    assert sorted(_region(spec, o) for o in added) == sorted(classrooms)  # one in each
    walls = _walls(spec)
    doors = [r.door.center for r in spec.regions if r.door is not None]
    starts = [p[:2] for poses in spec.starts.values() for p in poses]
    for o in added:
        assert o.size == (clutter.PILLAR_SIDE, clutter.PILLAR_SIDE) and o.height == spec.wall_height
        assert o.material == "concrete"  # the floor's own pillars' material
        hug = clutter.PILLAR_SIDE / 2 + clutter.PILLAR_GAP
        assert walls.clearance_at(*o.center) == pytest.approx(hug, abs=0.01)  # against a wall
        assert min(math.dist(o.center, d) for d in doors) >= extent(o) + clutter.DOOR_CLEAR
        assert min(math.dist(o.center, s) for s in starts) >= extent(o) + clutter.START_CLEAR
        assert all(math.dist(o.center, p.center) >= extent(o) + extent(p) + clutter.PILLAR_APART
                   for p in floor.obstacles if p != o)
    # across arrangements they stand by every kind of wall, the side walls between the desk rows too
    sides = {round(abs(math.sin(o.yaw))) for s in range(4)
             for o in Arrangement.of_kind(s, "pillars").apply(spec).obstacles[len(spec.obstacles):]}
    assert sides == {0, 1}
    world = World(floor)
    for task in TASKS:
        results = run_expert_trials(world, task, 3, seed=500)
        assert all(r.success for r in results), (task, [r.failure_reason for r in results])
