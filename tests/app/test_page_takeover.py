"""Shared autonomy in real headless Chromium: a deployed policy drives, the keys take over
and letting go hands back; the page shows who drives, the interventions and both commands;
the episode's takeovers are shaded in review and counted in the list; the emergency stop
is in view and on its key in every view."""

from __future__ import annotations

import time

import pytest

from tests.app.conftest import open_page, start_server
from tests.app.test_takeover import SteadyPolicy


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    live, server, thread = start_server(tmp_path_factory.mktemp("takeover"))
    live.state.loop.policy.put(SteadyPolicy())  # a command source with a policy's interface
    yield live
    server.should_exit = True
    thread.join(timeout=10)


@pytest.fixture
def page(browser, live):
    yield from open_page(browser, live)


def driving(page):
    page.wait_for_function("document.getElementById('driver').textContent === 'you drive'",
                           timeout=15000)


def who(page) -> str:
    return page.locator("#who-drives-name").inner_text()


def test_keys_take_over_from_the_policy_and_letting_go_hands_back(page, live):
    driving(page)
    with live.client() as c:
        c.post("/api/robot/reset", json={"task": "traverse_hallway"})
        assert c.post("/api/mode", json={"mode": "autonomous"}).status_code == 200
    page.wait_for_function("document.getElementById('who-drives').hidden === false")
    page.wait_for_function("document.getElementById('who-drives-name').textContent === 'policy drives'")
    assert page.locator("#hud-person").inner_text() == "0.00, 0.00"  # the stick at rest
    page.keyboard.down("ArrowLeft")
    page.wait_for_function("document.getElementById('who-drives-name').textContent.startsWith('you drive')")
    page.wait_for_function("document.getElementById('hud-person').textContent === '0.50, 0.00'")
    status = live.status()
    assert status["takeover"]["driver"] == "person" and status["command"]["steering"] == 0.5
    assert page.locator("#hud-policy").inner_text() == "0.10, 0.20"
    page.keyboard.up("ArrowLeft")
    page.wait_for_function("document.getElementById('who-drives-name').textContent === 'policy drives'",
                           timeout=5000)
    assert page.locator("#interventions").inner_text() == "1"
    assert live.status()["command"] == {"steering": 0.1, "throttle": 0.2}


def test_the_hold_time_is_a_setting_on_the_page(page, live):
    driving(page)
    page.locator("#inputs summary").click()
    page.locator("#takeover-hold").fill("1.5")
    page.locator("#takeover-hold").dispatch_event("change")
    page.wait_for_function("document.querySelector('p.message').textContent.includes('1.5 s')")
    assert live.status()["teleop"]["takeover_hold_s"] == 1.5
    with live.client() as c:
        assert c.put("/api/teleop", json={"takeover_hold_s": 0.5}).json()["takeover_hold_s"] == 0.5
        assert c.put("/api/teleop", json={"takeover_hold_s": 99}).status_code == 422


def test_an_episode_with_a_takeover_is_shaded_in_review_and_counted_in_the_list(page, live):
    driving(page)
    with live.client() as c:
        c.post("/api/robot/reset", json={"task": "traverse_hallway"})
        c.post("/api/mode", json={"mode": "autonomous"})
        episode_id = c.post("/api/recording/start", json={}).json()["episode_id"]
    time.sleep(0.5)
    page.keyboard.down("ArrowRight")
    time.sleep(0.6)
    page.keyboard.up("ArrowRight")
    page.wait_for_function("document.getElementById('who-drives-name').textContent === 'policy drives'",
                           timeout=5000)
    time.sleep(0.3)
    with live.client() as c:
        c.post("/api/recording/stop")
        ep = c.get(f"/api/episodes/{episode_id}").json()
        c.post("/api/mode", json={"mode": "manual"})
    assert ep["interventions"] == 1 and 0 < ep["autonomy"] < 1
    (a, b), = ep["intervention_spans"]
    assert b - a >= 10  # 0.6 s pressed and the 0.5 s hold, at 20 Hz
    page.locator("#tabs button[data-view='episodes']").click()
    page.locator("#f-interventions").select_option("true")
    page.wait_for_function("document.getElementById('episode-count').textContent === '1 episodes'")
    row = page.locator(f"#episodes-table tr[data-id='{episode_id}']")
    assert row.locator("td").nth(7).inner_text() == "1"
    assert row.locator("td").nth(8).inner_text() == f"{round(100 * ep['autonomy'])} %"
    page.locator("#f-interventions").select_option("false")
    page.wait_for_function("document.getElementById('episode-count').textContent === '0 episodes'")
    page.locator("#f-interventions").select_option("")
    page.wait_for_function("document.getElementById('episode-count').textContent === '1 episodes'")
    row.click()
    page.wait_for_selector("#ep-interventions .intervention")
    title = page.locator("#ep-interventions .intervention").get_attribute("title")
    assert title == f"the person took over: frames {a}–{b}"
    assert "1 interventions" in page.locator("#ep-meta").inner_text()


def test_the_emergency_stop_is_in_view_and_on_its_key_in_every_view(page, live):
    driving(page)
    for view in ("episodes", "train", "drive"):
        page.locator(f"#tabs button[data-view='{view}']").click()
        assert page.locator("#estop").is_visible()
        page.keyboard.press(" ")
        page.wait_for_function("document.getElementById('estop').classList.contains('active')")
        assert live.status()["estop"] is True
        page.locator("#estop").click()
        page.wait_for_function("!document.getElementById('estop').classList.contains('active')")
        assert live.status()["estop"] is False


def test_the_emergency_stop_holds_against_a_takeover_and_the_policy(page, live):
    driving(page)
    with live.client() as c:
        c.post("/api/mode", json={"mode": "autonomous"})
    page.keyboard.press(" ")
    page.wait_for_function("document.getElementById('estop').classList.contains('active')")
    page.keyboard.down("ArrowUp")
    time.sleep(0.5)
    assert live.status()["command"] == {"steering": 0.0, "throttle": 0.0}
    page.keyboard.up("ArrowUp")
    time.sleep(0.8)
    assert live.status()["command"] == {"steering": 0.0, "throttle": 0.0}  # nor the policy
    page.locator("#estop").click()
    page.wait_for_function("!document.getElementById('estop').classList.contains('active')")
    with live.client() as c:
        c.post("/api/mode", json={"mode": "manual"})
