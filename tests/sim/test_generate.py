"""Generated floors: they load, their starts obey Table I, the same seed gives the same
floor, the expert drives them, and rejected draws are not written."""

import json
import math
import subprocess
import sys

import pytest

import sim.generate as gen
from sim.mapfile import parse_map
from sim.world import World

SEEDS = range(12)


@pytest.fixture(scope="module")
def floors():
    return {s: gen.floor_for_seed(s) for s in SEEDS}


def test_the_same_seed_gives_the_same_floor_and_seeds_differ(floors):
    assert gen.floor_for_seed(3) == floors[3]
    assert len({json.dumps(f, sort_keys=True) for f in floors.values()}) == len(floors)


def test_generated_floors_load_and_vary_what_buildings_vary(floors):
    widths, hall_patterns, room_patterns, sides = set(), set(), set(), set()
    for doc in floors.values():
        spec = parse_map(doc, doc["name"])  # a valid smil-map/1 file: unknown keys would fail
        hall = next(r for r in spec.regions if r.kind == "hallway")
        w = max(p[1] for p in hall.polygon) - min(p[1] for p in hall.polygon)
        assert 1.8 <= w <= 3.5
        widths.add(round(w, 1))
        hall_patterns.add(doc["materials"]["hall_wall"]["pattern"])
        room_patterns.add(doc["materials"]["room_wall"]["pattern"])
        sides.add(tuple(sorted({int(math.copysign(1, r.door.start[1] - 0.01)) for r in spec.regions
                                if r.kind == "classroom"})))
    assert len(widths) >= 6 and len(sides) >= 2
    shapes = {d["description"].split("(")[1].split("-")[0] if "shaped" in d["description"] else "straight"
              for d in floors.values()}
    assert shapes == {"straight", "L", "T"}
    branched = [d for d in floors.values() if "shaped" in d["description"]]
    assert all(sum(r["kind"] == "hallway" for r in d["regions"]) == 2 for d in branched)
    assert len(hall_patterns) >= 3 and len(room_patterns) >= 3  # no pattern marks a kind


def test_every_tasks_starts_obey_table_one(floors):
    for doc in floors.values():
        world = World(parse_map(doc, doc["name"]))
        rooms = [r for r in world.spec.regions if r.kind == "classroom"]
        for task, starts in world.spec.starts.items():
            assert starts, (doc["name"], task)
            for x, y, _ in starts:
                region = world.region_at(x, y)
                assert region is not None and world.clearance_at(x, y) >= 0.2, (doc["name"], task)
                if task in ("traverse_hallway", "to_classroom"):
                    assert region.kind == "hallway", (doc["name"], task)
                else:
                    assert region.kind == "classroom", (doc["name"], task)
                if task == "to_classroom":  # about 15 m from the nearest classroom door
                    d = min(math.dist((x, y), r.door.center) for r in rooms)
                    assert 13.0 <= d <= 16.5, (doc["name"], d)
                if task == "traverse_classroom":  # at the door
                    assert math.dist((x, y), region.door.center) < 1.0
                if task == "to_hallway":  # the corner farthest from the door
                    xs = [p[0] for p in region.polygon]
                    ys = [p[1] for p in region.polygon]
                    corners = [(a, b) for a in (min(xs), max(xs)) for b in (min(ys), max(ys))]
                    far = max(corners, key=lambda c: math.dist(c, region.door.center))
                    assert math.dist((x, y), far) < 1.0, (doc["name"], (x, y), far)


def test_the_expert_drives_a_generated_floor_on_every_task():
    doc, rates = gen.generate(4, trials=6)
    assert doc == gen.floor_for_seed(4) and min(rates.values()) >= gen.MIN_SUCCESS


def test_the_goal_tasks_are_checked_under_every_door_rule_and_the_worst_counts(monkeypatch):
    """A collection may take doors by any rule, so a floor one rule cannot drive is rejected."""
    import dataclasses

    import sim.trials

    real, driven = sim.trials.run_expert_trials, []

    def shortest_fails_out(world, task, trials, seed=0, doors="square", **kw):
        driven.append((task, doors))
        results = real(world, task, trials, seed=seed, doors=doors, **kw)
        if (task, doors) == ("to_hallway", "square-in"):  # as if the shortest way out could not
            results = [dataclasses.replace(r, success=False) for r in results]  # leave a room
        return results

    monkeypatch.setattr(sim.trials, "run_expert_trials", shortest_fails_out)
    rates = gen.check_floor(gen.floor_for_seed(4), trials=2)
    # each route once: to_classroom's square-in is square's way in, to_hallway's shortest is
    # square-in's way out (tests/sim/test_expert.py)
    assert sorted(driven) == sorted([("traverse_hallway", "square"), ("traverse_classroom", "square"),
                                     ("to_classroom", "square"), ("to_classroom", "shortest"),
                                     ("to_hallway", "square"), ("to_hallway", "square-in")])
    assert rates["to_hallway"] == 0.0 and min(rates[t] for t in rates if t != "to_hallway") >= gen.MIN_SUCCESS


def test_a_floor_the_expert_cannot_drive_is_rejected(monkeypatch):
    calls = []

    def picky(doc, trials):
        calls.append(doc)
        return {"traverse_hallway": 1.0, "to_classroom": 0.5 if len(calls) == 1 else 1.0}

    monkeypatch.setattr(gen, "check_floor", picky)
    doc, _ = gen.generate(7, trials=1)
    assert doc == gen.floor_for_seed(7, attempt=1) != gen.floor_for_seed(7, attempt=0)
    monkeypatch.setattr(gen, "check_floor", lambda doc, trials: {"to_classroom": 0.0})
    with pytest.raises(ValueError, match="no floor for seed 7"):
        gen.generate(7, trials=1, attempts=3)


def test_smil_sim_generate_writes_floors_the_other_commands_take(tmp_path):
    out = tmp_path / "floors"
    p = subprocess.run([sys.executable, "-m", "app.cli", "sim", "generate", "--seed", "20",
                        "--count", "2", "--out", str(out), "--trials", "2", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    written = json.loads(p.stdout)["floors"]
    assert [w["seed"] for w in written] == [20, 21]
    assert sorted(f.name for f in out.iterdir()) == ["gen-20.json", "gen-21.json"]
    assert json.loads((out / "gen-20.json").read_text()) == gen.floor_for_seed(20)
    e = subprocess.run([sys.executable, "-m", "app.cli", "sim", "expert", "--map",
                        str(out / "gen-21.json"), "--task", "to_hallway", "--trials", "2", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert e.returncode == 0 and json.loads(e.stdout)["tasks"]["to_hallway"]["trials"] == 2


def test_every_draw_of_many_seeds_is_a_valid_map():
    """Seed 98's first draw once had a zero-length wall (an L's gap at the hallway's end)
    and stopped an experiment: every draw the generator makes must parse."""
    for seed in range(150):
        parse_map(gen.floor_for_seed(seed), source=f"gen-{seed}")
    parse_map(gen.floor_for_seed(98, 0), source="gen-98")


def test_a_map_error_raised_in_a_worker_process_crosses_back_whole():
    import pickle

    from sim.mapfile import MapError

    e = pickle.loads(pickle.dumps(MapError("gen-1", "$.walls[7]", "wall has zero length")))
    assert (e.source, e.path, e.message) == ("gen-1", "$.walls[7]", "wall has zero length")
    assert str(e) == "gen-1: $.walls[7]: wall has zero length"
