"""Map files: the built-in floors meet the spec; every kind of mistake has a clear error."""

import json
import math

import pytest

from sim.mapfile import Box, Cylinder, MapError, load_map, parse_map
from sim.tasks import TASKS
from sim.world import World
from tests.sim import maps


@pytest.mark.parametrize("name", ["floor3", "floor1"])
def test_builtin_floor_has_what_the_paper_needs(name):
    m = load_map(name)
    halls = [r for r in m.regions if r.kind == "hallway"]
    xs = [p[0] for r in halls for p in r.polygon]
    assert max(xs) - min(xs) >= 30
    rooms = [r for r in m.regions if r.kind == "classroom"]
    assert len(rooms) >= 4 and all(r.door for r in rooms)
    assert len(m.obstacles) >= 15
    kinds = {ob.material for ob in m.obstacles}
    assert len(kinds) >= 3
    assert {type(ob) for ob in m.obstacles} == {Box, Cylinder}
    for task in TASKS:
        assert len(m.starts[task]) >= 5


def test_floors_differ_in_geometry_materials_and_obstacles():
    f3, f1 = load_map("floor3"), load_map("floor1")
    assert f3.bounds() != f1.bounds()
    assert f3.materials["hall_wall"] != f1.materials["hall_wall"]
    assert f3.materials["hall_floor"] != f1.materials["hall_floor"]
    assert {ob.center for ob in f3.obstacles}.isdisjoint({ob.center for ob in f1.obstacles})


def test_map_by_path_loads_any_file(tmp_path):
    p = tmp_path / "mine.json"
    p.write_text(json.dumps(maps.l_shaped()))
    assert load_map(str(p)).name == "l_shaped"


def _mutate(fn):
    d = maps.straight()
    fn(d)
    return d


BAD = {
    "wrong format": (lambda d: d.update(format="smil-map/2"), "$.format", "smil-map/1"),
    "unknown top-level key": (lambda d: d.update(colour=1), "$.colour", "unknown key"),
    "missing key": (lambda d: d.pop("walls"), "$.walls", "missing required key"),
    "unknown pattern": (lambda d: d["materials"]["wall"].update(pattern="zigzag"),
                        "$.materials.wall.pattern", "zigzag"),
    "colour out of range": (lambda d: d["materials"]["wall"].update(color=[300, 0, 0]),
                            "$.materials.wall.color[0]", "0-255"),
    "unknown material key": (lambda d: d["materials"]["wall"].update(shine=1),
                             "$.materials.wall.shine", "unknown key"),
    "undefined material": (lambda d: d["walls"][0].update(material="marble"),
                           "$.walls[0].material", "marble"),
    "coordinate not a number": (lambda d: d["walls"][0].update({"from": [0, "3"]}),
                                "$.walls[0].from[1]", "expected a number"),
    "unknown shape": (lambda d: d["obstacles"][0].update(shape="sphere"),
                      "$.obstacles[0].shape", "sphere"),
    "obstacle taller than walls": (lambda d: d["obstacles"][0].update(height=3.0),
                                   "$.obstacles[0].height", "wall height"),
    "negative size": (lambda d: d["obstacles"][0].update(size=[-1, 1]),
                      "$.obstacles[0].size", "positive"),
    "unknown region kind": (lambda d: d["regions"][1].update(kind="office"),
                            "$.regions[1].kind", "office"),
    "classroom without door": (lambda d: d["regions"][1].pop("door"),
                               "$.regions[1].door", "needs a door"),
    "door off the polygon": (lambda d: d["regions"][1].update(door={"from": [6, 4], "to": [7, 4]}),
                             "$.regions[1].door", "boundary"),
    "door walled up": (lambda d: d["walls"].append({"from": [5, 3], "to": [8, 3], "material": "wall"}),
                       "$.regions[1].door", "blocked by $.walls["),
    "start inside an obstacle": (lambda d: d["starts"].update(traverse_hallway=[[12, 0.6, 0]]),
                                 "$.starts.traverse_hallway[0]", "collides"),
    "start in the wrong region": (lambda d: d["starts"].update(to_hallway=[[1, 1.5, 0]]),
                                  "$.starts.to_hallway[0]", "must be in a classroom"),
    "task without starts": (lambda d: d["starts"].pop("to_hallway"),
                            "$.starts.to_hallway", "missing required key"),
    "start with two numbers": (lambda d: d["starts"].update(to_classroom=[[1, 1.5]]),
                               "$.starts.to_classroom[0]", "expected 3 items"),
}


@pytest.mark.parametrize("case", list(BAD), ids=list(BAD))
def test_bad_map_error_names_file_path_and_problem(case):
    mutate, path, words = BAD[case]
    with pytest.raises(MapError) as e:
        parse_map(_mutate(mutate), "bad.json")
    msg = str(e.value)
    assert msg.startswith(f"bad.json: {path}"), msg
    assert words in msg, msg


def test_invalid_json_and_missing_file(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text('{"format": "smil-map/1",\n "name": }')
    with pytest.raises(MapError, match=r"broken.json: \$: invalid JSON at line 2"):
        load_map(str(p))
    with pytest.raises(MapError, match="no such map file .*floor3"):
        load_map("floor9")


def test_start_poses_and_doors_are_usable():
    m = load_map("floor3")
    for r in m.regions:
        if r.door:
            assert 0.9 <= r.door.width <= 2.0
    assert all(math.isfinite(v) for poses in m.starts.values() for p in poses for v in p)


def test_a_classroom_door_normal_points_into_the_room_and_a_hallway_has_none():
    m = load_map("floor1")
    world = World(m)
    for r in m.regions:
        if r.door is None:
            with pytest.raises(ValueError, match="has no door"):
                r.door_inward()
            continue
        nx, ny = r.door_inward()
        assert math.isclose(math.hypot(nx, ny), 1.0)
        cx, cy = r.door.center
        # half a metre in from the door is in the room; half a metre out is not
        assert world.region_at(cx + 0.5 * nx, cy + 0.5 * ny) is r
        assert world.region_at(cx - 0.5 * nx, cy - 0.5 * ny) is not r
