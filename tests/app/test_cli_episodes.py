"""`smil collect` and `smil episodes` as a user runs them."""

import json

import pytest

from tests.cli import smil, smil_here


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    data = tmp_path_factory.mktemp("cli") / "data"
    p = smil("collect", "--map", "floor3", "--episodes", "2", "--tasks", "to_hallway,to_classroom",
             "--size", "64x48", "--data", str(data))
    assert "recorded 4 episodes" in p.stderr
    return data


def test_collect_records_and_catalogues_expert_episodes(collected):
    eps = json.loads(smil_here("episodes", "list", "--data", str(collected), "--json").stdout)
    assert sorted(e["task"] for e in eps) == ["to_classroom"] * 2 + ["to_hallway"] * 2
    for e in eps:
        assert e["mode"] == "expert" and e["robot"] == "sim" and e["map"] == "floor3"
        assert e["outcome"] == "success" and e["frames"] > 100 and e["dropped"] == 0
        assert abs(e["duration_s"] - e["frames"] * 0.05) < 1e-6
        assert (collected / e["file"]).exists()


def test_edit_commands_round_trip(collected, tmp_path):
    d = str(collected)
    eps = json.loads(smil_here("episodes", "list", "--data", d, "--task", "to_hallway", "--json").stdout)
    eid = eps[0]["id"]
    shown = json.loads(smil_here("episodes", "trim", eid, "--start", "10", "--end", "60", "--data", d,
                            "--json").stdout)
    assert shown["used_frames"] == [10, 60]
    shown = json.loads(smil_here("episodes", "relabel", eid, "--task", "traverse_classroom", "--data", d,
                            "--json").stdout)
    assert shown["task"] == "traverse_classroom" and shown["task_index"] == 1
    smil_here("episodes", "mark-env", eid, "--frame", "20", "--data", d)
    smil_here("episodes", "delete", eid, "--data", d)
    listed = json.loads(smil_here("episodes", "list", "--data", d, "--json").stdout)
    assert eid not in [e["id"] for e in listed]
    smil_here("episodes", "restore", eid, "--data", d)
    out = tmp_path / "trimmed.mcap"
    smil_here("episodes", "export", eid, "--out", str(out), "--data", d)
    assert out.stat().st_size > 0
    before = json.loads(smil_here("episodes", "show", eid, "--data", d, "--json").stdout)
    rebuilt = json.loads(smil_here("episodes", "rebuild", "--data", d, "--json").stdout)
    assert rebuilt["episodes"] == 4 and rebuilt["skipped"] == [] and rebuilt["moved_aside"] is None
    after = json.loads(smil_here("episodes", "show", eid, "--data", d, "--json").stdout)
    before.pop("updated_at"), after.pop("updated_at")
    assert after == before


@pytest.mark.parametrize("args,words", [
    (["episodes", "show", "nope"], "no episode 'nope'"),
    (["episodes", "relabel", "nope", "--task", "fly"], "invalid choice"),
])
def test_errors_exit_2(collected, args, words):
    p = smil_here(*args, "--data", str(collected), check=False)
    assert p.returncode == 2 and words in p.stderr and "Traceback" not in p.stderr


def test_bad_trim_exits_2_naming_the_range(collected):
    d = str(collected)
    eid = json.loads(smil_here("episodes", "list", "--data", d, "--json").stdout)[0]["id"]
    p = smil_here("episodes", "trim", eid, "--start", "50", "--end", "10", "--data", d, check=False)
    assert p.returncode == 2 and "trim 50..10 does not fit" in p.stderr


def test_dart_loop_records_each_iteration(tmp_path):
    data = tmp_path / "data"
    p = smil("dart", "--map", "floor3", "--iterations", "1", "--episodes-per-iteration", "2",
             "--epochs", "1", "--size", "64x48", "--data", str(data), "--json")
    (it,) = json.loads(p.stdout)["iterations"]
    assert it["trace_alpha"] == pytest.approx(2.0 / it["horizon"], rel=1e-3)
    from storage.catalog import Catalog

    rows = Catalog(f"sqlite:///{data / 'smil.db'}").dart_iterations()
    assert [r.iteration for r in rows] == [0, 1]
    assert rows[0].sigma_alpha == [[0.0, 0.0], [0.0, 0.0]]
    assert rows[1].samples > 0 and rows[1].episodes
    # the checkpoint Σ̂ came from is catalogued, with an id like a job's, as the page's are
    listed = Catalog(f"sqlite:///{data / 'smil.db'}").checkpoint(rows[1].checkpoint_id)
    assert rows[1].checkpoint_id.startswith("dart-2") and (data / listed.path).is_file()
    assert it["checkpoint_id"] == rows[1].checkpoint_id
    eps = json.loads(smil_here("episodes", "list", "--data", str(data), "--json").stdout)
    assert {e["dart_iteration"] for e in eps} == {0} and len(eps) == 8
    again = smil_here("dart", "--map", "floor3", "--iterations", "1", "--episodes-per-iteration",
                      "1", "--data", str(data), check=False)  # a second run on the same folder
    assert again.returncode == 2 and "already holds DART iterations 0 to 1" in again.stderr
    assert "Traceback" not in again.stderr
    assert len(json.loads(smil_here("episodes", "list", "--data", str(data), "--json").stdout)) == 8


def test_collect_a_dart_iteration_with_its_sigma_from_the_catalog(tmp_path):
    from storage.datadir import DataDir
    from storage.models import DartIteration

    data = tmp_path / "data"
    sigma = [[0.02, 0.0], [0.0, 0.01]]
    DataDir(data).catalog.put(DartIteration(iteration=1, alpha=2.0, horizon=100.0,
                                            sigma_hat=sigma, sigma_alpha=sigma))
    smil("collect", "--map", "floor3", "--episodes", "1", "--tasks", "traverse_hallway",
         "--size", "64x48", "--dart-iteration", "1", "--data", str(data))
    (ep,) = json.loads(smil_here("episodes", "list", "--data", str(data), "--json").stdout)
    assert ep["dart_iteration"] == 1
    with DataDir(data).open_episode(ep["id"]) as view:
        frames = list(view.frames())
    assert frames[0].dart is not None and [list(r) for r in frames[0].dart.sigma] == sigma
    noise = [f.executed.steering - f.label.steering for f in frames]
    assert sum(abs(n) > 1e-6 for n in noise) > len(frames) / 2  # the robot executed noise
    p = smil_here("collect", "--map", "floor3", "--episodes", "1", "--dart-iteration", "2",
                  "--data", str(data), check=False)
    assert p.returncode == 2 and "no DART iteration 2" in p.stderr and "have: 1" in p.stderr
