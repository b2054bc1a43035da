"""Expert demonstrations recorded many robots at a time: a demonstration's file is the
same whether it drives alone or beside others, nothing is dropped, every robot keeps its
own look, and each episode is catalogued with its outcome."""

import numpy as np
import simplejpeg

from app.collection import noise_settings
from app.expert_recording import Demo, record_demos
from sim.clutter import Arrangement
from sim.mapfile import load_map
from storage.datadir import DataDir
from storage.reader import EpisodeReader

DEMOS = [Demo("to_hallway", 3), Demo("traverse_classroom", 4), Demo("to_hallway", 5)]


def _record(folder, demos, noise, appearance, robots):
    """Each demonstration's catalog row, file metadata and frames, keyed by its seed."""
    data = DataDir(folder)
    eps = record_demos(data, load_map("floor3"), demos, noise_settings(noise), (64, 48),
                       appearance, robots=robots)
    out = {}
    for ep in eps:
        with EpisodeReader(data.root / ep.file) as r:
            out[int(r.meta.extra["seed"])] = (ep, r.meta, list(r.frames()))
    return out


def test_a_demonstration_is_the_same_alone_or_beside_others(tmp_path):
    for appearance in ("fixed", "random"):
        alone = _record(tmp_path / f"a-{appearance}", DEMOS, (0.25, 0.05), appearance, robots=1)
        many = _record(tmp_path / f"m-{appearance}", DEMOS, (0.25, 0.05), appearance, robots=3)
        assert sorted(alone) == sorted(many) == [3, 4, 5]
        for seed in alone:
            (ep_a, _, fa), (ep_m, meta_m, fm) = alone[seed], many[seed]
            assert ep_a.outcome == ep_m.outcome == "success"
            assert ep_a.frames == ep_m.frames == len(fa) == len(fm) and ep_m.dropped == 0
            assert meta_m.extra["appearance"] == appearance and meta_m.task == ep_m.task
            assert [f.label for f in fa] == [f.label for f in fm]
            assert [f.executed for f in fa] == [f.executed for f in fm]
            assert [f.jpeg for f in fa] == [f.jpeg for f in fm]  # the same pixels, look included
            assert fa[0].label != fa[0].executed  # the noise is executed, the label kept clean


def test_random_and_wide_appearance_change_how_each_episode_looks_not_where_it_starts(tmp_path):
    demos = [Demo("traverse_hallway", s) for s in (10, 11)]
    fixed = _record(tmp_path / "fixed", demos, (0.0, 0.0), "fixed", robots=2)
    for appearance in ("random", "wide"):
        looks = _record(tmp_path / appearance, demos, (0.0, 0.0), appearance, robots=2)
        for seed in (10, 11):
            f0, r0 = fixed[seed][2][0], looks[seed][2][0]
            assert f0.pose == r0.pose and f0.label == r0.label
            assert looks[seed][1].extra["appearance"] == appearance
            a, b = (simplejpeg.decode_jpeg(f.jpeg).astype(float) for f in (f0, r0))
            assert np.abs(a - b).mean() > 5  # other materials, light and colour


def test_spread_starts_are_recorded_where_they_start_and_say_so(tmp_path):
    from sim.spread_starts import spread_start
    from sim.world import World

    data = DataDir(tmp_path)
    spec = load_map("floor3")
    eps = record_demos(data, spec, [Demo("to_classroom", 21)], noise_settings((0.0, 0.0)),
                       (64, 48), robots=1, starts="spread")
    with EpisodeReader(data.root / eps[0].file) as r:
        first = next(iter(r.frames()))
        assert r.meta.extra["starts"] == "spread"
    assert eps[0].outcome == "success"
    assert np.allclose(first.pose, spread_start(World(spec), "to_classroom", 21))


def test_a_demonstration_with_a_clutter_seed_drives_among_the_rearranged_clutter(tmp_path):
    from app.collection import collect_episodes

    demos = [Demo("traverse_hallway", 10), Demo("traverse_hallway", 10, clutter=Arrangement(3))]
    own, moved = (_record(tmp_path / name, [d], (0.0, 0.0), "fixed", robots=1)[10]
                  for name, d in zip(("own", "moved"), demos))
    assert "clutter" not in own[1].extra and moved[1].extra["clutter"] == "3"
    assert own[0].map == moved[0].map == "floor3"  # the same floor, selected by its name
    assert own[2][0].pose == moved[2][0].pose  # from the same start, past other obstacles
    n = min(len(own[2]), len(moved[2]))
    assert any(a.jpeg != b.jpeg for a, b in zip(own[2][:n], moved[2][:n]))

    data = DataDir(tmp_path / "collected")  # j-th episodes of every task share an arrangement
    collect_episodes(data, [load_map("floor3")], {"traverse_hallway": 1, "to_hallway": 3},
                     ["traverse_hallway", "to_hallway"],
                     noise_settings((0.0, 0.0)), seed=40, size=(32, 24), clutter="full")
    seen = {}
    for ep in data.catalog.episodes():
        with EpisodeReader(data.root / ep.file) as r:
            extra = r.meta.extra
            seen[(ep.task, int(extra["seed"]))] = (extra["clutter"], extra["clutter_doors"],
                                                   extra["clutter_full"])
    assert seen == {("traverse_hallway", 40): ("40", "true", "true"),
                    ("to_hallway", 3040): ("40", "true", "true"),
                    ("to_hallway", 3041): ("41", "true", "true"),
                    ("to_hallway", 3042): ("42", "true", "true")}  # a count for each task
    # random moves the loose obstacles only
    assert "clutter_full" not in moved[1].extra and "clutter_doors" not in moved[1].extra
    assert Demo("to_hallway", 1, clutter=Arrangement.of_kind(3, "pillars")).extra() == \
        {"seed": "1", "clutter": "3", "clutter_pillars": "true"}  # added pillars are said too


def test_runs_are_spread_over_the_floors_with_a_count_for_each_task():
    """What collection and HG-DAgger's runs under watch both drive (`--task-weights`)."""
    from app.collection import spread_runs

    runs = spread_runs(2, {"traverse_hallway": 1, "to_hallway": 3}, ["traverse_hallway", "to_hallway"],
                       seed=40, clutter="random")
    assert [[(d.task, d.seed) for d in floor] for floor in runs] == [
        [("traverse_hallway", 40), ("to_hallway", 3040), ("to_hallway", 3042)],
        [("to_hallway", 3041)]]
    assert [d.clutter for d in runs[0]] == [Arrangement.of_kind(40, "random")] * 2 + \
        [Arrangement.of_kind(41, "random")]  # the j-th run on a floor: arrangement j
    assert [len(f) for f in spread_runs(3, 2, ["to_classroom", "to_hallway"], 0, "fixed")] == [2, 2, 0]
    # HG-DAgger's rounds of six runs a task on eight floors: the second goes on where the first
    # stopped, so every floor is driven (the first round alone leaves two out)
    rounds = [spread_runs(8, 6, ["to_hallway"], 0, "fixed", rounds_before=r) for r in (0, 1)]
    assert [len(f) for f in rounds[0]] == [1] * 6 + [0] * 2
    assert [len(f) for f in rounds[1]] == [1] * 4 + [0] * 2 + [1] * 2
    assert [d.seed for f in rounds[1] for d in f] == [3002, 3003, 3004, 3005, 3000, 3001]
