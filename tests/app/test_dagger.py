"""Learning from corrections in the simulator: the expert as a safety driver takes over
where a policy goes wrong and hands back; `smil dagger` runs demonstrations, a deployed
policy under the expert's watch and a retraining end to end on a tiny configuration, and
records each iteration; `smil eval --safety-driver expert` reports the interventions."""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from app import cli
from sim.actions import Action
from sim.env import as_world, start_pose
from sim.expert import make_expert
from sim.safety_driver import SafetyDriver, SafetySettings
from storage.datadir import DataDir


def _driver(task="traverse_hallway", seed=0):
    world = as_world("floor3")
    pose = start_pose(world, task, seed)
    expert = make_expert(world, task, seed)
    expert.reset(pose)
    return world, pose, SafetyDriver(world, expert, 0.05, SafetySettings(hand_back_s=0.2))


def test_the_safety_driver_takes_over_where_the_policy_departs_and_hands_back():
    _, pose, d = _driver()
    own = d.expert.act(pose)
    assert d.decide(pose, own) == (own, False)  # the policy agrees: it drives
    wrong = Action(-own.steering if abs(own.steering) > 0.5 else 0.9, own.throttle)
    action, intervening = d.decide(pose, wrong)
    assert intervening and action == d.expert.act(pose) and d.interventions == 1
    for _ in range(3):  # agreeing again, but not yet for the hand-back time (0.2 s)
        assert d.decide(pose, own)[1]
    assert d.decide(pose, own) == (own, False)
    assert d.interventions == 1


def test_the_safety_driver_takes_over_before_a_collision():
    world, _, d = _driver()
    # facing a wall 0.3 m away, the policy drives straight at it at full speed
    x, y = 1.0, 0.5
    while world.clearance_at(x, y) > 0.35:
        y -= 0.05
    pose = (x, y, -1.5708)
    assert d.would_hit(pose, Action(0.0, 1.0))
    assert not d.would_hit(pose, Action(0.5, 0.0))  # turning in place never hits


@pytest.fixture(scope="module")
def dagger(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dagger")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = cli.main(["dagger", "--map", "floor3", "--iterations", "2",
                       "--episodes-per-iteration", "1", "--max-steps", "3", "--size", "80x60",
                       "--tasks", "traverse_classroom,to_hallway",  # the short ones
                       "--json", "--data", str(folder)])
    assert rc == 0
    return folder, json.loads(out.getvalue())


def test_smil_dagger_demonstrates_deploys_corrects_and_retrains(dagger):
    folder, result = dagger
    first, second = result["iterations"]
    assert first["iteration"] == 0 and first["checkpoint_id"] is None
    assert first["episodes"] == 2 and first["interventions"] == 0 and first["autonomy"] is None
    assert second["checkpoint_id"] == first["trained_checkpoint_id"]  # the policy of 0 drove
    assert second["episodes"] == 2 and second["interventions"] > 0  # three steps of training
    assert second["interventions_per_minute"] > 0 and 0 <= second["autonomy"] < 1
    assert result["checkpoint"] == second["trained_checkpoint_id"]
    data = DataDir(folder)
    rows = data.catalog.dagger_iterations()
    assert [r.iteration for r in rows] == [0, 1]
    driven = [e for e in data.catalog.episodes() if e.mode == "autonomous"]
    assert len(driven) == 2 and all(e.intervention_spans or e.autonomy == 1.0 for e in driven)
    assert sum(e.interventions for e in driven) == second["interventions"]
    with data.open_episode(driven[0].id) as view:
        frames = list(view.frames())
    assert all(f.policy is not None and f.intervention is not None for f in frames)
    assert {f.label.source for f in frames if f.intervention} <= {"expert"}
    ckpt = data.catalog.checkpoint(second["trained_checkpoint_id"])
    assert ckpt.metrics["correction_iterations"] == [1]
    assert ckpt.metrics["corrected_checkpoints"] == [first["trained_checkpoint_id"]]
    # (how many are in its training split depends on which episodes the split holds out)
    assert ckpt.metrics["correction_frames"] <= sum(b - a for e in driven for a, b in e.intervention_spans)
    assert data.catalog.checkpoint(first["trained_checkpoint_id"]).metrics["correction_frames"] == 0


def test_smil_dagger_wants_a_folder_of_its_own(dagger, capsys):
    folder, _ = dagger
    assert cli.main(["dagger", "--map", "floor3", "--iterations", "1",
                     "--episodes-per-iteration", "1", "--data", str(folder)]) == 2
    assert "new --data folder" in capsys.readouterr().err


def test_eval_with_the_expert_as_safety_driver_reports_interventions(dagger, capsys):
    folder, result = dagger
    ckpt = DataDir(folder).catalog.checkpoint(result["checkpoint"])
    assert cli.main(["eval", "--checkpoint", str(folder / ckpt.path), "--map", "floor3",
                     "--trials", "1", "--tasks", "to_hallway", "--safety-driver", "expert",
                     "--json", "--data", str(folder)]) == 0
    out = json.loads(capsys.readouterr().out)
    d = out["safety_driver"]
    assert d["driver"] == "expert" and d["interventions"] >= 1
    assert d["mean_time_between_s"] > 0 and d["mean_distance_between_m"] >= 0
    assert 0 <= d["autonomy"] < 1 and d["floors"]["floor3"]["interventions"] == d["interventions"]
    assert out["tasks"]["to_hallway"]["trials"] == 1


def test_the_dart_panel_lists_the_dagger_iterations(dagger):
    from tests.app.conftest import start_server

    folder, result = dagger
    live, server, thread = start_server(folder.parent / "serve", data=folder)
    try:
        with live.client() as c:
            rows = c.get("/api/dart").json()["dagger"]
    finally:
        server.should_exit = True
        thread.join(timeout=10)
    assert [r["iteration"] for r in rows] == [0, 1]
    assert rows[1]["interventions"] == result["iterations"][1]["interventions"]


def test_each_dagger_iteration_goes_on_at_the_floor_where_the_last_one_stopped(dagger, tmp_path):
    """With fewer runs a task than floors, iteration k's runs start where k - 1's stopped
    (one run on two floors: iteration 1 on the first floor, iteration 2 on the second)."""
    import shutil

    from app.checkpoints import checkpoint_path
    from app.dagger_loop import DaggerPlan, drive_under_watch
    from sim.mapfile import load_map

    folder, result = dagger
    data = DataDir(tmp_path / "data")
    target = checkpoint_path(data, result["checkpoint"])
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(checkpoint_path(DataDir(folder), result["checkpoint"]), target)
    floors = [load_map("floor3"), load_map("floor1")]
    plan = DaggerPlan(iterations=3, episodes=1, tasks=("traverse_classroom",), size=(80, 60))
    driven = {k: drive_under_watch(data, floors, plan, k, result["checkpoint"], seed=k, log=io.StringIO())
              for k in (1, 2)}
    assert [[e.map for e in driven[k]] for k in (1, 2)] == [["floor3"], ["floor1"]]
