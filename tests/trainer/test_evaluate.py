"""Closed-loop evaluation drives the policy under the task rules, many trials at once."""

import pytest

from sim.mapfile import parse_map
from sim.trials import summarize
from sim.world import World
from tests.sim import maps
from tests.trainer.conftest import tiny_config
from trainer.evaluate import evaluate
from trainer.runtime import PolicyRuntime
from trainer.train import train


@pytest.fixture(scope="module")
def runtime(tiny_view, tmp_path_factory):
    path = tmp_path_factory.mktemp("eval") / "p.ckpt"
    train(tiny_view, tiny_config(), path, progress=False, max_steps=3)
    return PolicyRuntime.load(path)


def test_evaluate_reports_every_trial_under_the_rules(runtime):
    world = World(parse_map(maps.straight(), "straight"))
    # a small camera keeps the test quick; `smil eval` uses the recorded 320x240
    results = evaluate(runtime, world, trials=3, seed=0, tasks=("to_hallway",), camera=(64, 48))
    assert [r.task for r in results] == ["to_hallway"] * 3
    assert [r.seed for r in results] == [0, 1, 2]
    for r in results:
        assert r.success or r.failure_reason in {"second_collision", "timeout"}
        assert r.duration_s <= 60.0
    s = summarize(results)
    assert s["to_hallway"]["trials"] == 3 and 0 <= s["to_hallway"]["success_rate"] <= 1
