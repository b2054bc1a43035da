"""Floor SPECs: names, files and generated:A-B; generated floors are made once and kept."""

import json
import subprocess
import sys

import pytest

import sim.generate
from sim.floors import Floor, floor_names, load_floors, parse_floor_spec
from sim.mapfile import MAPS_DIR


def test_a_spec_lists_names_files_and_generated_seeds():
    spec = f"floor3, generated:2-4,{MAPS_DIR / 'floor1.json'},generated:9"
    floors = parse_floor_spec(spec)
    assert floors[0] == Floor(source="floor3") and floors[-1] == Floor(seed=9)
    assert [f.seed for f in floors[1:4]] == [2, 3, 4]
    assert floor_names(spec) == ("floor3", "gen-2", "gen-3", "gen-4", "floor1", "gen-9")


@pytest.mark.parametrize("spec", ["", " , ", "generated:5-2", "generated:x", "generated",
                                  "generated:0-5000", "no-such-map"])
def test_a_bad_spec_is_a_clear_error(spec):
    with pytest.raises(ValueError):
        floor_names(spec)


def test_a_generated_floor_is_made_once_and_then_read_from_the_cache(tmp_path, monkeypatch):
    made = []
    real = sim.generate.generate

    def counting(seed, *a, **k):
        made.append(seed)
        return real(seed, trials=2)

    monkeypatch.setattr(sim.generate, "generate", counting)
    first = Floor(seed=6).load(cache=tmp_path)
    second = Floor(seed=6).load(cache=tmp_path)
    assert made == [6] and first.name == second.name == "gen-6"
    assert json.loads((tmp_path / "gen-6.json").read_text()) == sim.generate.floor_for_seed(6)


def test_floors_not_yet_made_are_made_in_parallel_in_the_specs_order(tmp_path, monkeypatch):
    real = sim.generate.generate
    monkeypatch.setattr(sim.generate, "generate", lambda seed, *a, **k: real(seed, trials=2))
    floors = parse_floor_spec("generated:3,floor1,generated:4")
    seen = []
    specs = load_floors(floors, tmp_path, workers=2, on_loaded=seen.append)
    assert [s.name for s in specs] == ["gen-3", "floor1", "gen-4"]
    assert sorted(seen, key=str) == sorted(floors, key=str)  # each floor reported once
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gen-3.json", "gen-4.json"]
    assert specs[2] == Floor(seed=4).load(cache=tmp_path)  # what the cache gives back


def test_collect_spreads_episodes_over_the_floors(tmp_path, put_generated_floor_3):
    data = tmp_path / "data"
    put_generated_floor_3(data)  # made once a session: making it is the tests above
    p = subprocess.run([sys.executable, "-m", "app.cli", "collect", "--floors", "floor3,generated:3",
                        "--episodes", "2", "--tasks", "to_hallway", "--size", "64x48",
                        "--data", str(data)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    eps = json.loads(subprocess.run([sys.executable, "-m", "app.cli", "episodes", "list", "--data",
                                     str(data), "--json"], capture_output=True, text=True,
                                    timeout=120).stdout)
    assert sorted(e["map"] for e in eps) == ["floor3", "gen-3"]
