"""Closed-loop evaluation drives the policy under the task rules, many trials at once."""

import numpy as np
import pytest

from sim.mapfile import parse_map
from sim.tasks import UnknownTask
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
    s = summarize(results)["to_hallway"]  # the table is what the trials say
    assert s["trials"] == 3
    assert s["success_rate"] == pytest.approx(sum(r.success for r in results) / 3, abs=1e-4)
    assert s["ci95"][0] <= s["success_rate"] <= s["ci95"][1]
    assert s["mean_duration_s"] == pytest.approx(sum(r.duration_s for r in results) / 3, abs=1e-2)


def test_every_task_drives_at_once_and_results_keep_task_then_seed_order(runtime):
    world = World(parse_map(maps.straight(), "straight"))
    done = []
    results = evaluate(runtime, world, trials=2, seed=5, tasks=("to_hallway", "traverse_classroom"),
                       camera=(64, 48), on_done=done.append)
    assert [(r.task, r.seed) for r in results] == [("to_hallway", 5), ("to_hallway", 6),
                                                   ("traverse_classroom", 5),
                                                   ("traverse_classroom", 6)]
    assert sorted(done, key=lambda r: (r.task, r.seed)) == results
    # the same starts driven one task at a time give the same trials: robots do not interact
    alone = evaluate(runtime, world, trials=2, seed=5, tasks=("traverse_classroom",), camera=(64, 48))
    assert alone == results[2:]


@pytest.mark.parametrize("camera", [(320, 240), (48, 36)])
def test_the_fast_camera_shows_the_policy_what_the_recorded_jpeg_shows(runtime, camera):
    """Rendering at the policy's scale (no JPEG) against the recorded camera's JPEG decoded
    as the training cache decodes it, on a real floor's starts."""
    from sim.env import start_pose
    from sim.mapfile import load_map
    from sim.render import Renderer
    from sim.tasks import TASK_INDEX, TASKS
    from trainer.evaluate import policy_view

    world = World(load_map("floor1"))
    fast = policy_view(runtime, camera)
    exact = policy_view(runtime, camera, exact=True)
    assert exact.camera == camera and exact.binning == 1
    if camera == (320, 240):  # an exact multiple of the input: twice it, read out in 2x2 blocks
        assert fast.camera == (64, 48) and fast.binning == 2
    poses = [start_pose(world, t, s) for t in TASKS for s in range(3)]
    tasks = np.array([TASK_INDEX[t] for t in TASKS for _ in range(3)])
    a = fast.see(np.stack([Renderer(world, *fast.camera, binning=fast.binning).render(p)
                           for p in poses]))
    b = exact.see(np.stack([Renderer(world, *exact.camera).render(p) for p in poses]))
    assert a.shape == b.shape == (len(poses), runtime.height, runtime.width, 3)
    assert np.abs(a.astype(int) - b).mean() < 4  # of 255: JPEG and filtering differences
    assert np.abs(a.astype(int) - b[:, :, ::-1]).mean() > 8  # a mirrored view would not pass
    steer = runtime.act_batch(a, tasks)[:, 0] - runtime.act_batch(b, tasks)[:, 0]
    assert np.abs(steer).max() < 0.02


def test_mirror_tasks_average_the_command_with_the_mirror_images(runtime):
    """For the tasks named, the command is the mean of the network's on the frame and on its
    mirror image with that one's steering negated back: a frame that is its own mirror image
    steers straight ahead. Other tasks' commands are exactly as without."""
    from sim.tasks import TASK_INDEX

    mirrored = PolicyRuntime(runtime.ckpt, mirror_tasks=("to_classroom", "to_hallway"))
    assert mirrored.mirror_tasks == ("to_classroom", "to_hallway")
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (8, runtime.height, runtime.width, 3), dtype=np.uint8)
    tasks = np.array([TASK_INDEX[t] for t in ("traverse_hallway", "to_classroom", "to_hallway",
                                              "traverse_classroom")] * 2)
    plain, both = runtime.act_batch(images, tasks), mirrored.act_batch(images, tasks)
    flipped = runtime.act_batch(np.ascontiguousarray(images[:, :, ::-1]), tasks)
    asked = np.isin(tasks, [TASK_INDEX["to_classroom"], TASK_INDEX["to_hallway"]])
    np.testing.assert_allclose(both[~asked], plain[~asked], atol=1e-6)
    np.testing.assert_allclose(both[asked, 0], (plain[asked, 0] - flipped[asked, 0]) / 2, atol=1e-6)
    np.testing.assert_allclose(both[asked, 1], (plain[asked, 1] + flipped[asked, 1]) / 2, atol=1e-6)
    assert np.abs(plain[asked, 0] - both[asked, 0]).max() > 1e-4  # a second opinion, not a copy
    symmetric = np.concatenate([images[:, :, : runtime.width // 2],
                                images[:, :, : runtime.width // 2][:, :, ::-1]], axis=2)
    assert np.abs(mirrored.act_batch(symmetric, tasks)[asked, 0]).max() < 1e-6
    with pytest.raises(UnknownTask, match="tasks to mirror: unknown task fly"):
        PolicyRuntime(runtime.ckpt, mirror_tasks=("fly",))
