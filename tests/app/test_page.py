"""The drive page in real headless Chromium (Debian's, driven by Playwright)."""

import math
import time

import pytest

from tests.app.conftest import open_page


@pytest.fixture
def page(browser, live):
    with live.client() as c:
        c.post("/api/mode", json={"mode": "manual"})
        c.post("/api/robot/reset", json={"task": "traverse_hallway"})
    yield from open_page(browser, live)


def test_page_shows_the_camera(page):
    page.wait_for_function("Number(document.getElementById('hud-fps').textContent) > 5",
                           timeout=15000)
    lit = page.evaluate("""() => {
        const c = document.getElementById('video');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let lit = 0;
        for (let i = 0; i < d.length; i += 4) if (d[i] + d[i + 1] + d[i + 2] > 60) lit++;
        return lit / (d.length / 4);
    }""")
    assert lit > 0.5  # the hallway, not a black canvas
    page.wait_for_function("document.getElementById('driver').textContent === 'you drive'")


def press_task_2(page):
    """Once this page drives, key 2 selects traverse_classroom."""
    page.wait_for_function("document.getElementById('driver').textContent === 'you drive'",
                           timeout=15000)
    page.keyboard.press("2")
    page.wait_for_function("document.querySelector('#tasks .active')?.dataset.task === "
                           "'traverse_classroom'")


def test_task_key_and_arrow_drive_the_robot(page, live):
    press_task_2(page)
    assert live.status()["task"] == "traverse_classroom"
    before = live.status()["robot"]["pose"]
    page.keyboard.down("ArrowUp")
    page.wait_for_timeout(2000)
    page.keyboard.up("ArrowUp")
    after = live.status()["robot"]["pose"]
    assert after[0] - before[0] > 0.3  # forward along the hallway


def test_dragging_the_on_screen_stick_drives_the_robot(page, live):
    with live.client() as c:
        c.post("/api/robot/reset", json={"task": "traverse_hallway"})
    box = page.locator("#joystick").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    before = live.status()["robot"]["pose"]
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx, cy - 40, steps=5)  # up: forward
    for _ in range(15):  # held: nipplejs reports moves, the page sends 30 a second
        page.mouse.move(cx + (_ % 2), cy - 40)
        page.wait_for_timeout(100)
    moving = live.status()
    page.mouse.up()
    assert moving["label"]["throttle"] > 0.5 and abs(moving["label"]["steering"]) < 0.1
    after = live.status()["robot"]["pose"]
    assert math.hypot(after[0] - before[0], after[1] - before[1]) > 0.2
    page.wait_for_timeout(500)  # let go: the stick springs back, the robot stops
    assert live.status()["label"] == {"steering": 0.0, "throttle": 0.0}


def test_recording_from_the_page_lands_in_the_catalog(page, live):
    press_task_2(page)
    with live.client() as c:
        known = {e["id"] for e in c.get("/api/episodes").json()}
    page.keyboard.press("r")
    page.wait_for_function("document.getElementById('rec-badge').hidden === false")
    page.keyboard.down("ArrowUp")
    page.wait_for_timeout(1000)
    page.keyboard.up("ArrowUp")
    page.keyboard.press("r")
    page.wait_for_function("document.getElementById('rec-badge').hidden === true")
    time.sleep(0.2)
    with live.client() as c:
        new = [e for e in c.get("/api/episodes").json() if e["id"] not in known]
    assert len(new) == 1
    assert new[0]["task_index"] == 1 and new[0]["frames"] >= 15


def test_dart_panel_shows_the_sigma_in_use_and_turns_noise_on(page, live):
    with live.client() as c:
        c.put("/api/dart", json={"enabled": False, "sigma": [[0.01, 0.0], [0.0, 0.004]]})
    page.wait_for_function("document.getElementById('dart-trace').textContent === '0.01400'",
                           timeout=15000)
    assert page.locator("#dart-sigma").inner_text() == "[[0.01,0],[0,0.004]]"
    page.locator("#dart-enabled").check()
    page.wait_for_timeout(500)
    assert live.status()["dart"]["enabled"] is True
    with live.client() as c:
        c.put("/api/dart", json={"enabled": False, "sigma": [[0, 0], [0, 0]]})


def test_space_engages_the_emergency_stop_and_a_click_releases_it(page, live):
    page.wait_for_function("document.getElementById('driver').textContent === 'you drive'",
                           timeout=15000)
    page.keyboard.press(" ")
    page.wait_for_function("document.getElementById('estop').classList.contains('active')")
    assert live.status()["estop"] is True
    before = live.status()["robot"]["pose"]
    page.keyboard.down("ArrowUp")
    page.wait_for_timeout(1000)
    page.keyboard.up("ArrowUp")
    assert live.status()["robot"]["pose"] == before  # held, whatever the keys say
    page.locator("#estop").click()
    page.wait_for_function("!document.getElementById('estop').classList.contains('active')")
    assert live.status()["estop"] is False


def test_without_chromium_the_browser_tests_fail_saying_how_to_install_it(tmp_path):
    """A green run must mean the browser tests ran: a missing browser is a failure."""
    import os
    import subprocess
    import sys

    env = os.environ | {"SMIL_TEST_CHROMIUM": str(tmp_path / "no-chromium")}
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        f"{__file__}::test_page_shows_the_camera"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 1, p.stdout
    assert "apt-get install chromium" in p.stdout and "1 error" in p.stdout
    assert "skipped" not in p.stdout


def test_the_header_stays_in_view_and_the_hash_selects_the_view(browser, live):
    for pg in open_page(browser, live, "drive"):
        pg.wait_for_function("document.getElementById('conn').textContent === 'online'")
        pg.wait_for_timeout(300)  # a browser that scrolls to an id named by the hash has done so
        top = lambda sel, pg=pg: pg.locator(sel).first.bounding_box()["y"]  # noqa: E731
        assert top("#tabs") < 60 and top("p.message") < 120
        pg.mouse.wheel(0, 3000)
        pg.wait_for_timeout(300)
        assert top("#tabs") < 60 and top("p.message") < 120  # sticky while the page scrolls
        visible = lambda pg=pg: pg.evaluate(  # noqa: E731
            "[...document.querySelectorAll('.view')].filter((v) => !v.hidden).map((v) => v.dataset.view)")
        pg.locator("#tabs button[data-view='episodes']").click()
        pg.locator("#tabs button[data-view='train']").click()
        assert visible() == ["train"] and pg.url.endswith("#train")
        pg.go_back()
        pg.wait_for_function("document.body.dataset.view === 'episodes'")
        assert visible() == ["episodes"]
        pg.go_back()
        pg.wait_for_function("document.body.dataset.view === 'drive'")
        pg.go_forward()
        pg.wait_for_function("document.body.dataset.view === 'episodes'")
        pg.goto(pg.url.split("#")[0] + "#nowhere")
        pg.wait_for_function("document.body.dataset.view === 'drive'")


def test_a_page_that_watches_cannot_change_the_drivers_robot(page, browser, live):
    page.wait_for_function("document.getElementById('driver').textContent === 'you drive'")
    for watcher in open_page(browser, live):
        watcher.wait_for_function(
            "document.getElementById('driver').textContent === 'someone else drives'")
        expert = watcher.locator("#modes button[data-mode='expert']")
        # the buttons come with the server's lists; the next status marks them
        watcher.wait_for_function("(document.querySelector(\"#modes button[data-mode='expert']\")"
                                  "?.title || '').includes('press Take over')")
        watcher.keyboard.press("r")
        watcher.wait_for_function("document.querySelector('p.message').textContent.includes('Take over')")
        assert expert.get_attribute("aria-disabled") == "true"
        watcher.evaluate("document.querySelector('p.message').textContent = ''")
        expert.click(force=True)  # a person may click it anyway: it says why and does nothing
        watcher.wait_for_function("document.querySelector('p.message').textContent.includes('Take over')")
        watcher.locator("#tasks button").nth(3).click(force=True)
        watcher.wait_for_timeout(500)
        s = live.status()
        assert (s["recording"], s["mode"], s["task"]) == (None, "manual", "traverse_hallway")
        watcher.locator("#estop").click()  # anyone may stop the robot
        watcher.wait_for_function("document.getElementById('estop').classList.contains('active')")
        assert live.status()["estop"]
        watcher.locator("#estop").click()
        watcher.locator("#takeover").click()
        watcher.wait_for_function("document.getElementById('driver').textContent === 'you drive'")
        assert expert.get_attribute("title") in (None, "")
        expert.click()
        watcher.wait_for_function("document.querySelector('#modes .active')?.dataset.mode === 'expert'")
        assert live.status()["mode"] == "expert"
        with live.client() as c:
            c.post("/api/mode", json={"mode": "manual"})


def test_an_expert_episode_ends_on_its_task_and_x_discards_it(page, live):
    page.wait_for_function("document.getElementById('driver').textContent === 'you drive'")
    page.keyboard.press("4")  # to hallway: from a classroom to the hallway
    page.wait_for_function("document.querySelector('#tasks .active')?.dataset.task === 'to_hallway'")
    page.locator("#reset").click()
    page.locator("#modes button[data-mode='expert']").click()
    page.keyboard.press("r")
    page.wait_for_function("document.getElementById('recording').textContent.includes('/ 60 s')")
    page.wait_for_function(
        "document.getElementById('last-episode').textContent.includes('ended by its task: success')",
        timeout=90_000)
    eid = live.status()["last_episode"]["episode_id"]
    with live.client() as c:
        assert c.get(f"/api/episodes/{eid}").json()["outcome"] == "success"
        c.post("/api/mode", json={"mode": "manual"})
    page.keyboard.press("x")
    page.wait_for_function("document.querySelector('p.message').textContent.includes('set aside')")
    with live.client() as c:
        assert c.get(f"/api/episodes/{eid}").json()["deleted"]


def test_space_stops_the_robot_after_the_record_button_was_clicked(page, live):
    page.wait_for_function("document.getElementById('driver').textContent === 'you drive'")
    page.locator("#record").click()
    page.wait_for_function("document.getElementById('rec-badge').hidden === false")
    page.keyboard.press(" ")
    page.wait_for_function("document.getElementById('estop').classList.contains('active')")
    status = live.status()
    assert status["estop"] and status["recording"] is not None  # the stop, not the button
    with live.client() as c:
        c.put("/api/estop", json={"engaged": False})
        c.post("/api/recording/stop")


def test_question_mark_shows_the_keys_and_a_422_reads_as_words(page):
    page.wait_for_function("document.getElementById('conn').textContent === 'online'")
    page.keyboard.press("?")
    keys = page.locator("#shortcuts")
    assert keys.is_visible() and "emergency stop" in keys.inner_text()
    page.keyboard.press("Escape")
    assert not page.locator("#shortcuts").is_visible()
    page.evaluate("api('PUT', '/api/teleop', { max_throttle: 3 }).catch(() => {})")
    page.wait_for_function("document.querySelector('p.message').textContent.includes('max_throttle')")
    assert "[object Object]" not in page.locator("p.message").inner_text()
    listed = page.evaluate("detailText([{ loc: ['body', 'task'], msg: 'Field required' }, 'and this'])")
    assert listed == "task: Field required; and this"


def test_the_hud_turns_red_and_says_so_when_the_loop_falls_behind(page):
    page.wait_for_function("lastStatus !== null")
    # a status document as the server sends it, with the loop's figures set (this machine's
    # own loop may be behind or not), read back before the next one arrives
    shown = """(loop) => { showStatus({ ...lastStatus, loop: { ...lastStatus.loop, ...loop } });
        return [document.getElementById('loop-behind').hidden,
                document.getElementById('hud-hz').classList.contains('behind'),
                document.getElementById('loop-behind').textContent]; }"""
    hidden, red, _ = page.evaluate(shown, {"hz": 20, "period_p99_ms": 51})
    assert hidden and not red
    hidden, red, text = page.evaluate(shown, {"hz": 7.7, "period_p99_ms": 260})
    assert not hidden and red and "7.7 of 20" in text


def test_the_dart_panel_says_when_noise_is_on_with_nothing_to_add(page, live):
    with live.client() as c:
        c.put("/api/dart", json={"enabled": True, "sigma": [[0, 0], [0, 0]]})
    page.wait_for_function("document.getElementById('dart-hint').hidden === false", timeout=15000)
    with live.client() as c:
        c.put("/api/dart", json={"enabled": True, "sigma": [[0.01, 0], [0, 0.004]]})
    page.wait_for_function("document.getElementById('dart-hint').hidden === true", timeout=15000)
    assert page.locator("#dart-history thead").inner_text().split("\t")[:2] == ["k", "α"]
    with live.client() as c:
        c.put("/api/dart", json={"enabled": False, "sigma": [[0, 0], [0, 0]]})


def test_on_a_1400x900_screen_the_camera_is_sharp_and_the_3d_view_in_sight(browser, live):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    try:
        pg = context.new_page()
        pg.goto(f"{live.url}/?token={live.token}#drive")
        pg.wait_for_function("document.getElementById('conn').textContent === 'online'")
        video = pg.locator("#video").bounding_box()
        assert video["width"] <= 2 * 320 + 1  # at most twice the stream: whole pixels
        view = pg.locator("#viser").bounding_box()
        assert view["y"] >= 0 and view["y"] + view["height"] <= 900  # no scrolling to see it
    finally:
        context.close()
