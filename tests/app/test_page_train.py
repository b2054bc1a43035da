"""The train & deploy view in real headless Chromium: start a cpu-quick job on a small
recorded set, watch its curve grow, deploy its checkpoint and see the robot drive itself."""

from __future__ import annotations

import time

import pytest

from tests.app.conftest import hold_the_first_answer, open_page, server_with_episodes
from tests.storage.helpers import TASKS


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    yield from server_with_episodes(tmp_path_factory, "train", TASKS, per_task=3, frames=40)


@pytest.fixture
def page(browser, server):
    yield from open_page(browser, server, "train")


def start_from_the_form(page, epochs: int) -> None:
    page.locator("#t-epochs").fill(str(epochs))
    page.locator("#t-train").click()
    page.wait_for_selector("#job-view:not([hidden])")


def wait_done(page) -> None:
    page.wait_for_function("document.getElementById('job-status').textContent === 'done'",
                           timeout=240_000)


def test_a_recipe_fills_in_its_training_and_the_checkpoint_is_trained_so(page, server):
    from sim.tasks import TASKS
    from trainer.checkpoint import load_checkpoint

    page.wait_for_function("document.getElementById('t-selection').dataset.frames === '480'")
    page.locator("#t-recipe").select_option("one-network")  # smil experiment table2's training
    filled = {f: page.locator(f"#t-{f}").input_value() for f in ("epochs", "members", "steer", "flip", "ema")}
    assert filled == {"epochs": "4", "members": "1", "steer": "4", "flip": "all", "ema": "0.998"}
    start_from_the_form(page, epochs=1)
    wait_done(page)
    job_id = page.locator("#job-id").inner_text()
    with server.client() as c:
        ckpt = c.get(f"/api/jobs/{job_id}").json()["checkpoint_id"]
    trained = load_checkpoint(server.state.data.root / "checkpoints" / f"{ckpt}.safetensors")
    assert trained.config.ema == 0.998 and trained.config.steer_weight == 4.0
    assert tuple(trained.config.flip_tasks) == TASKS and trained.config.members == 1
    page.locator("#t-recipe").select_option("")  # back to the preset's
    filled = {f: page.locator(f"#t-{f}").input_value() for f in ("epochs", "members", "steer", "flip", "ema")}
    assert filled == {"epochs": "", "members": "1", "steer": "", "flip": "", "ema": ""}


def test_the_forms_selectors_come_from_the_servers_lists(page):
    from trainer.config import VARIANTS

    page.wait_for_function("document.querySelectorAll('#t-tasks input').length === 4")
    variants = page.locator("#t-variant option").all_inner_texts()
    assert variants == list(VARIANTS) and page.locator("#t-variant").input_value() == "smil"
    assert page.locator("#t-preset").input_value() == "cpu-quick"


def test_train_watch_the_curve_deploy_and_drive(page, server):
    page.wait_for_function("document.getElementById('t-selection').dataset.frames === '480'")
    start_from_the_form(page, epochs=4)
    page.wait_for_function("Number(document.getElementById('job-chart').dataset.points) >= 2",
                           timeout=120_000)
    wait_done(page)
    points = int(page.locator("#job-chart").get_attribute("data-points"))
    assert points >= 4  # a step or epoch point per event: the curve grew while it ran
    # the log is fetched again when the job ends; it may land just after the status
    page.wait_for_function("document.getElementById('job-log').textContent.includes('wrote')")
    speed = page.locator("#job-speed").inner_text()  # e.g. "step 12 · 900 images/s · 4 % ..."
    assert "images/s" in speed and "% of the time making batches" in speed
    row = page.locator("#checkpoints-table tbody tr").first
    row.wait_for()
    with server.client() as c:
        c.post("/api/robot/reset", json={"task": "traverse_hallway"})
    before = server.status()["robot"]["pose"]
    row.locator("button.deploy").click()
    page.wait_for_function("document.getElementById('policy-badge').textContent.startsWith('policy: ')")
    status = server.status()
    assert status["mode"] == "autonomous"
    assert status["policy"]["checkpoint_id"] == row.get_attribute("data-id")
    time.sleep(1.5)
    after = server.status()["robot"]["pose"]
    assert sum(abs(a - b) for a, b in zip(after, before)) > 1e-3  # it drives itself
    page.locator("#tabs button[data-view='drive']").click()
    page.wait_for_function("document.querySelector('#modes .active')?.dataset.mode === 'autonomous'")
    page.locator("#tasks button[data-task='to_classroom']").click()  # the sub-policy follows
    page.wait_for_function("document.querySelector('#tasks .active')?.dataset.task === 'to_classroom'")
    assert server.status()["mode"] == "autonomous"


def test_evaluate_a_checkpoint_on_test_floors_including_a_generated_one(page, server, put_generated_floor_3):
    put_generated_floor_3(server.state.data.root)
    row = page.locator("#checkpoints-table tbody tr").first
    row.wait_for()
    page.locator("#c-eval-trials").fill("1")
    page.locator("#c-eval-map").fill("floor1, generated:3")
    row.locator("button.evaluate").click()
    page.wait_for_function("Number(document.getElementById('job-speed').dataset.trials) >= 1",
                           timeout=240_000)  # progress per trial while it runs
    assert " of 8 · " in page.locator("#job-speed").inner_text()
    page.wait_for_selector("#job-eval:not([hidden])", timeout=240_000)
    cells = [c.split("\t") for c in page.locator("#job-eval tbody tr").all_inner_texts()]
    floors = ["all floors"] * 4 + ["floor1"] * 4 + ["generated:3"] * 4
    assert [c[0] for c in cells] == floors and [c[1] for c in cells] == list(TASKS) * 3
    assert all(c[2].endswith("%") and "–" in c[3] for c in cells)  # rate and its interval
    assert all("{" not in c[6] for c in cells)  # failures in words, not JSON
    assert "Traverse hallway" in page.locator("#jobs-table").inner_text()  # full task names
    assert page.locator("#job-what").inner_text().startswith("checkpoint ")
    assert not page.locator("#job-chart").is_visible()  # an evaluation has no loss curve


def test_estimate_sigma_for_the_next_iteration_and_apply_it(page, server):
    page.locator("#tabs button[data-view='drive']").click()
    page.locator("#dart-estimate").click()
    page.wait_for_selector("#dart-proposal:not([hidden])", timeout=120_000)
    assert page.locator("#dart-next").inner_text() == "1"
    proposed = page.locator("#dart-prop-alpha").inner_text()
    page.locator("#dart-apply").click()
    page.wait_for_function("document.getElementById('dart-iteration').textContent === '1'")
    assert page.locator("#dart-enabled").is_checked()
    rows = page.locator("#dart-history tbody tr").all_inner_texts()
    assert [r.split("\t")[0] for r in rows] == ["0", "1"]
    dart = server.state.loop.dart.settings
    assert dart.iteration == 1 and dart.enabled
    assert [[round(v, 6) for v in r] for r in dart.sigma] == __import__("json").loads(proposed)
    with server.client() as c:
        c.put("/api/dart", json={"enabled": False})


def test_train_and_deploy_in_one_click(page, server):
    with server.client() as c:
        if server.status()["policy"] is None:  # run alone: a first policy to roll back to
            job = c.post("/api/jobs", json={"kind": "train", "epochs": 1, "deploy": True}).json()
            deadline = time.monotonic() + 240
            while server.status()["policy"] is None and time.monotonic() < deadline:
                time.sleep(0.5)
            assert server.status()["policy"]["checkpoint_id"] == job["id"]
        c.post("/api/mode", json={"mode": "manual"})
    page.locator("#t-epochs").fill("1")
    page.locator("#t-train-deploy").click()
    page.wait_for_function("document.getElementById('job-status').textContent === 'done; deployed'",
                           timeout=240_000)
    job_id = page.locator("#job-id").inner_text()
    deadline = time.monotonic() + 30
    while server.status()["mode"] != "autonomous" and time.monotonic() < deadline:
        time.sleep(0.2)
    status = server.status()
    assert status["mode"] == "autonomous" and status["policy"]["checkpoint_id"] == job_id
    page.wait_for_function(f"document.getElementById('c-driving').textContent.startsWith('{job_id}')")
    page.locator("#c-rollback").click()  # one click back to the policy of the first test
    page.wait_for_function(f"!document.getElementById('c-driving').textContent.startsWith('{job_id}')")
    with server.client() as c:
        c.post("/api/mode", json={"mode": "manual"})


def test_the_form_selects_floors(page, server):
    page.wait_for_selector("#t-floors input[value='floor3']")
    page.wait_for_function("document.getElementById('t-selection').dataset.frames === '480'")
    page.locator("#t-floors input[value='floor3']").uncheck()
    page.wait_for_function("document.getElementById('t-selection').dataset.frames === '0'")
    page.locator("#t-floors input[value='floor3']").check()
    page.wait_for_function("document.getElementById('t-selection').dataset.frames === '480'")


def test_an_older_answer_arriving_late_does_not_replace_the_newer_selection(page):
    page.wait_for_function("document.getElementById('t-selection').dataset.frames === '480'")
    held = hold_the_first_answer(page, "**/api/training/selection?*")
    page.locator("#t-tasks input[value='to_classroom']").uncheck()
    page.locator("#t-tasks input[value='to_hallway']").uncheck()
    page.wait_for_function("document.querySelectorAll('#t-split tbody tr').length === 2")
    assert len(held) == 1
    with page.expect_response("**/api/training/selection?*"):
        held[0].continue_()
    page.wait_for_timeout(500)  # time for the stale answer to be drawn, were it drawn
    assert page.locator("#t-split tbody tr").count() == 2


def test_the_form_shows_each_split_and_trains_the_tasks_ticked(page, server):
    page.wait_for_function("document.getElementById('t-selection').dataset.frames === '480'")
    for task in ("to_classroom", "to_hallway"):
        page.locator(f"#t-tasks input[value='{task}']").uncheck()
    page.wait_for_function("document.querySelectorAll('#t-split tbody tr').length === 2")
    rows = [r.split("\t") for r in page.locator("#t-split tbody tr").all_inner_texts()]
    assert [r[0] for r in rows] == ["Traverse hallway", "Traverse classroom"]
    assert all(int(r[1]) > 0 and int(r[2]) > 0 for r in rows)  # training and validation frames
    page.locator("#t-floors input[value='floor3']").uncheck()
    page.wait_for_function("document.getElementById('t-problems').textContent.includes('floor')")
    page.locator("#t-train").click()
    page.wait_for_function("document.querySelector('p.message').textContent.includes('floor')")
    page.locator("#t-floors input[value='floor3']").check()
    page.wait_for_function("document.querySelectorAll('#t-split tbody tr').length === 2")
    page.locator("#t-members").fill("2")  # an ensemble of two networks
    page.locator("#t-input-size").fill("48 by 36")
    page.locator("#t-train").click()
    page.wait_for_function("document.querySelector('p.message').textContent.includes('WIDTHxHEIGHT')")
    page.locator("#t-backbone").select_option("lite")  # half compact's cost, at a smaller input
    page.locator("#t-input-size").fill("48x36")
    start_from_the_form(page, epochs=1)
    wait_done(page)
    job_id = page.locator("#job-id").inner_text()
    with server.client() as c:
        ckpt = c.get(f"/api/jobs/{job_id}").json()["checkpoint_id"]
    from trainer.checkpoint import load_checkpoint

    path = server.state.data.root / "checkpoints" / f"{ckpt}.safetensors"
    trained = load_checkpoint(path)
    assert trained.trained_tasks == ["traverse_hallway", "traverse_classroom"]
    assert trained.config.members == 2 and trained.metrics["member_seeds"] == [0, 1]
    assert trained.config.backbone == "lite" and tuple(trained.config.input_size) == (48, 36)
    for task in ("to_classroom", "to_hallway"):
        page.locator(f"#t-tasks input[value='{task}']").check()
