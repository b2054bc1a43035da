"""The episodes view in real headless Chromium: trim with the handles, step frames, the
chart follows, relabel, mark the environment, delete and restore."""

from __future__ import annotations

import numpy as np
import pytest

from app.episode_ops import Delete
from sim.tasks import ENVIRONMENTS
from storage.training_view import Selection, training_view
from tests.app.conftest import hold_the_first_answer, open_page, server_with_episodes
from tests.storage.helpers import frame, meta

N = 40


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    yield from server_with_episodes(tmp_path_factory, "review", ["traverse_hallway", "to_classroom"],
                                    per_task=1, frames=N)


@pytest.fixture
def page(browser, server):
    yield from open_page(browser, server, "episodes")


def open_episode(page, episode_id):
    page.locator(f"#episodes-table tr[data-id='{episode_id}']").click()
    page.wait_for_selector("#episode-view:not([hidden])")
    page.wait_for_function("document.getElementById('ep-frame').dataset.index !== undefined")


def drag(page, handle, timeline, fraction):
    h = page.locator(handle).bounding_box()
    t = page.locator(timeline).bounding_box()
    page.mouse.move(h["x"] + h["width"] / 2, h["y"] + h["height"] / 2)
    page.mouse.down()
    page.mouse.move(t["x"] + fraction * t["width"], t["y"] + t["height"] / 2, steps=8)
    page.mouse.up()


def test_trim_with_the_handles_and_training_leaves_the_trimmed_frames_out(page, server):
    ep = server.episodes[0]
    page.wait_for_selector(f"#episodes-table tr[data-id='{ep.id}']")
    open_episode(page, ep.id)
    message = "document.querySelector('.message').textContent"
    drag(page, "#trim-in", "#ep-timeline", 0.25)
    page.wait_for_function(f"{message}.startsWith('trim saved: frames 10')")
    drag(page, "#trim-out", "#ep-timeline", 0.75)
    page.wait_for_function(f"{message}.includes('10–30 of 40')")
    assert server.state.data.catalog.episode(ep.id).used_range == (10, 30)
    view = training_view(server.state.data, Selection(episode_ids=(ep.id,)), (32, 24), ENVIRONMENTS)
    assert view.frame_index.tolist() == list(range(10, 30))
    # the list shows it trimmed, and the training form counts what training will use
    page.locator("#ep-back").click()
    row = page.locator(f"#episodes-table tr[data-id='{ep.id}']")
    assert "20 of 40" in row.inner_text() and "trimmed" in row.inner_text()
    page.locator("#tabs button[data-view='train']").click()
    page.wait_for_function("document.getElementById('t-selection').dataset.frames === '60'")


def test_frames_step_by_key_and_the_chart_cursor_follows(page, server):
    ep = server.episodes[1]
    open_episode(page, ep.id)
    start = int(page.locator("#ep-index").inner_text())
    for _ in range(3):
        page.keyboard.press("ArrowRight")
    page.wait_for_function(f"document.getElementById('ep-frame').dataset.index === '{start + 3}'")
    # the chart follows the frame (its series may arrive after the keys: wait for it)
    page.wait_for_function(f"review.chart && review.chart.cursor.idx === {start + 3}")
    page.locator("#ep-play").click()
    page.wait_for_function(f"Number(document.getElementById('ep-index').textContent) === {N - 1}",
                           timeout=10000)  # 40 frames at 20 fps: about 2 s of playback
    # the last frame's picture arrives after its index is shown: wait until it is decoded
    page.wait_for_function(f"""() => {{ const i = document.getElementById('ep-frame');
        return i.dataset.index === '{N - 1}' && i.complete && i.naturalWidth > 0; }}""")
    pixels = page.evaluate("""() => { const i = document.getElementById('ep-frame');
        return [i.naturalWidth, i.naturalHeight]; }""")
    assert pixels == [64, 48]  # the recorded JPEG itself


def test_relabel_mark_the_environment_delete_and_restore(page, server):
    ep = server.episodes[1]
    catalog = server.state.data.catalog
    open_episode(page, ep.id)
    page.locator("#ep-task").select_option("to_hallway")
    page.locator("#ep-relabel").click()
    page.wait_for_function("document.getElementById('ep-meta').textContent.startsWith('to_hallway')")
    assert catalog.episode(ep.id).task == "to_hallway"
    page.locator("#ep-scrub").fill("12")
    page.locator("#ep-env-mark").click()
    page.wait_for_function("document.getElementById('ep-env').textContent === 'classroom from frame 12'")
    assert catalog.episode(ep.id).env_change["frame"] == 12
    page.wait_for_function("review.series.environment[12] === 1")  # the chart shows the mark
    env = page.evaluate("() => review.series.environment")
    assert env[:12] == [0] * 12 and env[12:] == [1] * (N - 12)
    page.locator("#ep-delete").click()
    page.wait_for_function("document.getElementById('ep-delete').textContent === 'Restore'")
    assert catalog.episode(ep.id).deleted
    view = training_view(server.state.data, Selection(), (32, 24), ENVIRONMENTS)
    assert ep.id not in view.episode_ids
    page.locator("#ep-delete").click()
    page.wait_for_function("document.getElementById('ep-delete').textContent === 'Delete'")
    assert not catalog.episode(ep.id).deleted
    view = training_view(server.state.data, Selection(episode_ids=(ep.id,)), (32, 24), ENVIRONMENTS)
    assert np.bincount(view.environment_index).tolist() == [12, N - 12]
    assert set(view.task_index.tolist()) == {3}


def test_the_list_filters_and_sorts(page, server):
    page.wait_for_selector("#episodes-table tbody tr")
    assert page.locator("#episodes-table tbody tr").count() == 2
    page.locator("#f-task").select_option("traverse_hallway")
    page.wait_for_function("document.querySelectorAll('#episodes-table tbody tr').length === 1")
    page.locator("#f-task").select_option("")
    page.wait_for_function("document.querySelectorAll('#episodes-table tbody tr').length === 2")
    page.locator("#episodes-table th[data-key='task']").click()
    first = page.locator("#episodes-table tbody tr").first.get_attribute("data-id")
    page.locator("#episodes-table th[data-key='task']").click()
    assert page.locator("#episodes-table tbody tr").first.get_attribute("data-id") != first


def test_an_older_filters_answer_arriving_late_does_not_replace_the_newer_list(page):
    page.wait_for_selector("#episodes-table tbody tr")
    held = hold_the_first_answer(page, "**/api/episodes?*")
    page.locator("#f-task").select_option("to_classroom")
    page.locator("#f-task").select_option("traverse_hallway")
    page.wait_for_function("document.querySelectorAll('#episodes-table tbody tr').length === 1")
    assert len(held) == 1 and "hallway" in page.locator("#episodes-table tbody tr").inner_text()
    with page.expect_response("**/api/episodes?*"):
        held[0].continue_()
    page.wait_for_timeout(500)  # time for the stale answer to be drawn, were it drawn
    rows = page.locator("#episodes-table tbody tr").all_inner_texts()
    assert len(rows) == 1 and "hallway" in rows[0].lower()


def test_marking_an_episode_recorded_in_a_classroom_keeps_its_start_a_classroom(page, server):
    data = server.state.data
    rec = data.start_recording(meta(data, "traverse_classroom", "manual"))
    for i in range(N):  # the whole recording in a classroom
        rec.put(frame(i, "traverse_classroom", env="classroom", dart=(i == 0)))
    ep = data.finish_recording(rec, "stopped")
    page.reload()
    page.wait_for_selector(f"#episodes-table tr[data-id='{ep.id}']")
    open_episode(page, ep.id)
    page.wait_for_function("review.series !== null")
    page.locator("#ep-scrub").fill("30")
    page.locator("#ep-env-mark").click()
    page.wait_for_function("document.getElementById('ep-env').textContent === 'hallway from frame 30'")
    mark = data.catalog.episode(ep.id).env_change
    assert (mark["before"], mark["after"]) == ("classroom", "hallway")
    page.wait_for_function("review.series.environment[30] === 0")
    env = page.evaluate("() => review.series.environment")
    assert env == [1] * 30 + [0] * (N - 30)  # frames 0-29 stay the classroom they were
    page.locator("#ep-env-before").select_option("classroom")
    page.locator("#ep-env-after").select_option("classroom")
    page.locator("#ep-env-mark").click()  # a person's choice overrides the guess
    page.wait_for_function("review.series.environment[30] === 1")
    data.edit(ep.id, Delete())  # the other tests count two episodes


def test_the_list_marks_edited_episodes_and_the_chart_has_task_and_environment_lanes(page, server):
    from app.episode_ops import MarkEnvironment, Notes, Relabel

    ep = server.episodes[0]
    data = server.state.data
    data.edit(ep.id, Relabel("to_hallway", from_frame=20), MarkEnvironment(15), Notes("wobbly"))
    page.reload()
    row = page.locator(f"#episodes-table tr[data-id='{ep.id}']")
    row.wait_for()
    assert all(w in row.inner_text() for w in ("relabelled", "env-marked", "notes"))
    open_episode(page, ep.id)
    page.wait_for_function("review.chart !== null && review.series !== null")
    labels = page.evaluate("review.chart.series.map((s) => s.label)")
    assert "task (index)" in labels and "environment (classroom = 1)" in labels
    lanes = page.evaluate("[review.chart.data[5], review.chart.data[6]]")
    assert lanes[0][14:16] == [0, 1] and lanes[1][19:21] == [0, 3]
    page.locator("#ep-env-clear").click()
    page.wait_for_function("document.querySelector('p.message').textContent.includes('mark cleared')")


def test_the_list_shows_a_thumbnail_of_each_episode(page, server):
    page.wait_for_selector("#episodes-table tbody tr")
    page.wait_for_function("[...document.querySelectorAll('#episodes-table img.thumb')]"
                           ".every((i) => i.complete && i.naturalWidth > 0)")
    assert page.locator("#episodes-table img.thumb").count() >= 2


def test_the_review_shows_the_floor_with_the_path_driven(page, server):
    ep = server.episodes[1]
    with server.client() as c:
        r = c.get(f"/api/episodes/{ep.id}/map.png")
    assert r.status_code == 200 and r.content[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    from sim.mapfile import load_map
    from sim.topdown import draw_topdown

    picture = Image.open(__import__("io").BytesIO(r.content))
    assert picture.size == draw_topdown(load_map("floor3"), scale=12.0).size  # floor 3, drawn
    open_episode(page, ep.id)
    page.wait_for_function("document.getElementById('ep-map').naturalWidth > 0")


def test_an_episode_on_a_floor_the_server_lacks_shows_its_path_alone(server):
    from dataclasses import replace

    data = server.state.data
    m = replace(meta(data, "traverse_hallway", "manual"), robot="create2", map="odometry")
    rec = data.start_recording(m)
    for i in range(20):
        rec.put(frame(i, "traverse_hallway", dart=(i == 0)))
    ep = data.finish_recording(rec, "stopped")
    with server.client() as c:
        r = c.get(f"/api/episodes/{ep.id}/map.png")
    from PIL import Image

    picture = Image.open(__import__("io").BytesIO(r.content)).convert("RGB")
    assert r.status_code == 200 and picture.size == (360, 360)
    assert (255, 80, 60) in {color for _, color in picture.getcolors(360 * 360)}  # the path
    data.edit(ep.id, Delete())
