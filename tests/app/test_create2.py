"""The Create 2 backend against an emulated robot on a pseudo-terminal: the Open Interface
bytes, the sensor stream, odometry, the watchdog, and a server driving it."""

import json
import math
import sys
import time

import numpy as np
import pytest
from websockets.sync.client import connect

from app.robots import create2_protocol as oi
from app.robots.cameras import RenderedCamera
from app.robots.create2 import WATCHDOG_S, Create2Config, Create2Robot
from app.robots.create2_emulator import Create2Emulator
from sim.actions import Action
from tests.app.conftest import TOKEN, open_page, start_server


def blank_camera(emulator):
    return RenderedCamera(lambda pose: np.zeros((24, 32, 3), np.uint8), lambda: emulator.pose)


@pytest.fixture
def emulator():
    with Create2Emulator() as emu:
        yield emu


@pytest.fixture
def robot(emulator):
    r = Create2Robot(emulator.port, blank_camera(emulator))
    r.connect()
    yield r
    r.disconnect()


def drive(robot, action, seconds, rate=20):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        robot.send_command(action, 1 / rate)
        time.sleep(1 / rate)


def settle(emulator, robot, timeout=1.0):
    """Wait for the wheels to stop and a stream packet or two to come in after."""
    deadline = time.monotonic() + timeout
    while emulator.wheels != (0, 0) and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.1)


def test_wheel_speeds_follow_the_action_contract():
    assert oi.wheel_speeds(Action(0.0, 1.0)) == (500, 500)
    assert oi.wheel_speeds(Action(0.0, -1.0)) == (-500, -500)
    right, left = oi.wheel_speeds(Action(1.0, 0.0))  # steering > 0 turns left, on the spot
    assert right == 500 and left == -500
    right, left = oi.wheel_speeds(Action(0.1, 0.5))  # 0.25 m/s, 0.45 rad/s
    assert (right, left) == (round(250 + 450 * 0.1175), round(250 - 450 * 0.1175))
    right, left = oi.wheel_speeds(Action(0.5, 1.0))  # past 500 mm/s: same curvature
    assert right == 500 and left == round(500 * (500 - 2250 * 0.1175) / (500 + 2250 * 0.1175))


def test_drive_direct_and_stream_bytes_are_the_open_interface():
    assert oi.drive_direct(500, -500) == bytes([145, 0x01, 0xF4, 0xFE, 0x0C])
    with pytest.raises(ValueError, match="outside"):
        oi.drive_direct(501, 0)
    assert oi.request_stream((7, 43)) == bytes([148, 2, 7, 43])
    # the OI spec's stream example: 19 5 29 2 25 13 0 163
    assert oi.checksum(bytes([19, 5, 29, 2, 25, 13, 0])) == 163
    assert oi.encoder_delta(-32768 + 5, 32767 - 5) == 11  # the counter rolled over
    assert oi.encoder_delta(32767 - 5, -32768 + 5) == -11


def test_the_stream_parser_resynchronises_after_garbage_and_bad_checksums():
    good = oi.stream_packet({7: 2, 43: -1234, 44: 4321})
    bad = bytearray(oi.stream_packet({7: 0, 43: 1, 44: 2}))
    bad[-1] ^= 0xFF
    parser = oi.StreamParser()
    stream = b"\x13\x00junk" + bytes(bad) + good
    out = []
    for i in range(len(stream)):  # one byte at a time, as a slow port delivers them
        out += parser.feed(stream[i:i + 1])
    assert out == [{7: 2, 43: -1234, 44: 4321}]
    assert parser.dropped >= 1


def test_connect_starts_safe_mode_and_the_stream(robot, emulator):
    assert emulator.opcodes()[:3] == [oi.START, oi.SAFE, oi.STREAM]
    assert emulator.mode == 2 and set(emulator.streaming) == set(oi.STREAMED)
    assert robot.sensors[oi.BATTERY_CAPACITY] > 0


def test_odometry_follows_the_wheels(robot, emulator):
    drive(robot, Action(0.0, 0.6), 1.0)  # 0.3 m/s
    drive(robot, Action(0.6, 0.0), 0.5)  # then turn left on the spot
    drive(robot, Action(0.0, 0.0), 0.2)
    settle(emulator, robot)
    x, y, yaw = robot.pose()
    ex, ey, eyaw = emulator.pose
    assert 0.2 < ex < 0.45 and eyaw > 0.5  # it drove forward, then turned counter-clockwise
    assert math.hypot(x - ex, y - ey) < 0.005 and abs(yaw - eyaw) < 0.01


def test_odometry_is_continuous_when_the_encoders_roll_over():
    with Create2Emulator(encoders=(32600, 32600)) as emu:
        r = Create2Robot(emu.port, blank_camera(emu))
        r.connect()
        drive(r, Action(0.0, 1.0), 0.6)  # ~0.3 m = ~670 counts, past 32767
        drive(r, Action(0.0, 0.0), 0.2)
        settle(emu, r)
        assert r.sensors[oi.LEFT_ENCODER] < 0  # it did roll over
        assert abs(r.pose()[0] - emu.pose[0]) < 0.005 and emu.pose[0] > 0.2
        r.disconnect()


class StepClock:
    """The watchdog's time, moved by the test: real time passing changes nothing."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def until(condition, timeout=5.0):
    """Wait for the other threads (serial I/O) to make `condition` true."""
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.01)
    return condition()


def test_the_watchdog_stops_the_wheels_when_commands_stop(emulator):
    clock = StepClock()
    robot = Create2Robot(emulator.port, blank_camera(emulator), clock=clock)
    robot.connect()
    try:
        robot.send_command(Action(0.0, 1.0), 0.05)  # one command, then silence (a stalled loop)
        assert until(lambda: emulator.wheels == (500, 500))
        clock.now += WATCHDOG_S - 0.01  # not yet stale on its clock, whatever real time says:
        time.sleep(WATCHDOG_S + 0.2)  # the wheels keep turning
        assert emulator.wheels == (500, 500)
        clock.now += 0.02  # past the watchdog
        assert until(lambda: emulator.wheels == (0, 0)) and robot.sent[-1] == (0, 0)
        robot.send_command(Action(0.0, 0.5), 0.05)  # a fresh command drives again
        assert until(lambda: emulator.wheels == (250, 250))
    finally:
        robot.disconnect()


def test_bumper_presses_count_as_collisions(robot, emulator):
    emulator.press_bumpers(left=True)
    time.sleep(0.1)
    emulator.press_bumpers()
    time.sleep(0.1)
    emulator.press_bumpers(right=True)
    time.sleep(0.1)  # held over several packets: still one press
    assert robot.collisions == 2


def test_disconnect_stops_the_wheels_the_stream_and_the_interface(emulator):
    r = Create2Robot(emulator.port, blank_camera(emulator))
    r.connect()
    r.send_command(Action(0.0, 0.5), 0.05)
    time.sleep(0.1)
    r.disconnect()
    time.sleep(0.1)
    assert emulator.opcodes()[-3:] == [oi.DRIVE_DIRECT, oi.PAUSE_RESUME_STREAM, oi.STOP]
    assert emulator.wheels == (0, 0) and emulator.mode == 0


def test_a_silent_robot_or_one_stuck_in_passive_mode_is_a_clear_error(emulator):
    emulator.responding = False
    with pytest.raises(RuntimeError, match="no sensor stream on .* is the robot on"):
        Create2Robot(emulator.port, blank_camera(emulator)).connect()
    with Create2Emulator() as passive:
        passive.accepts_safe = False  # e.g. a wheel lifted: Safe mode falls back to passive
        with pytest.raises(RuntimeError, match="stays in passive mode"):
            Create2Robot(passive.port, blank_camera(passive)).connect()
    with pytest.raises(RuntimeError, match="cannot open /dev/nonexistent"):
        Create2Robot("/dev/nonexistent", blank_camera(emulator)).connect()


@pytest.fixture(scope="module")
def create2_live(tmp_path_factory):
    live, server, thread = start_server(tmp_path_factory.mktemp("create2"),
                                        robot=Create2Config(serial="emulator"))
    yield live
    server.should_exit = True
    thread.join(timeout=20)


def test_a_server_drives_an_emulated_create2(create2_live):
    live = create2_live
    status = live.status()
    assert status["robot"]["kind"] == "create2" and status["robot"]["details"]["OI mode"] == "safe"
    before = status["robot"]["pose"]
    with connect(f"{live.ws_url}/ws/teleop?token={TOKEN}", open_timeout=5) as sock:
        for _ in range(15):  # 0.5 s at 30 Hz
            sock.send(json.dumps({"steering": 0.0, "throttle": 0.8}))
            time.sleep(1 / 30)
    time.sleep(0.2)
    after = live.status()["robot"]["pose"]
    assert after[0] - before[0] > 0.05  # odometry from the emulated encoders
    with live.client() as c:
        assert c.post("/api/robot/reset", json={"task": "traverse_hallway"}).status_code == 409
        assert c.post("/api/mode", json={"mode": "expert"}).status_code == 409
    with connect(f"{live.ws_url}/ws/camera?token={TOKEN}", open_timeout=5) as cam:
        assert cam.recv(timeout=5)[24:26] == b"\xff\xd8"  # the emulator's rendered view


def test_teleop_on_a_create2_reaches_the_wheels_through_the_loop_with_dart_noise(create2_live):
    """The socket only stores the driver's command: the control loop adds the DART noise,
    and what the wheels are sent is what is recorded as executed, not the clean label."""
    live = create2_live
    robot = live.state.robot
    with live.client() as c:
        c.put("/api/dart", json={"enabled": True, "sigma": [[0.09, 0.0], [0.0, 0.0]], "seed": 3})
        try:
            with connect(f"{live.ws_url}/ws/teleop?token={TOKEN}", open_timeout=5) as sock:
                for _ in range(20):
                    sock.send(json.dumps({"steering": 0.0, "throttle": 0.5}))
                    time.sleep(1 / 30)
                executed, label = live.state.loop.last_action, live.state.loop.last_label
                time.sleep(0.1)  # the writer thread sends the change
                sent = robot.sent[-1]
        finally:
            c.put("/api/dart", json={"enabled": False, "sigma": [[0, 0], [0, 0]]})
    assert label == Action(0.0, 0.5) and executed.steering != 0.0  # noise, in steering only
    assert sent[0] != sent[1]  # the wheels turn: the noisy command, not the straight label


def test_the_drive_page_on_a_create2(browser, create2_live):
    live = create2_live
    for page in open_page(browser, live):
        page.wait_for_function("document.getElementById('driver').textContent === 'you drive'",
                               timeout=15000)
        assert page.locator("#robot").inner_text().startswith("create2 robot on /dev/")
        page.wait_for_function("document.getElementById('state').innerText.includes('mAh')")
        before = live.status()["robot"]["pose"]
        page.keyboard.down("ArrowUp")
        page.wait_for_timeout(1000)
        page.keyboard.up("ArrowUp")
        assert live.status()["robot"]["pose"][0] - before[0] > 0.1


def test_the_usb_camera_without_opencv_says_what_to_install(monkeypatch):
    from app.robots.cameras import OpenCVCamera

    monkeypatch.setitem(sys.modules, "cv2", None)  # as on a machine without OpenCV
    with pytest.raises(RuntimeError, match=r"needs OpenCV: pip install .*create2-camera"):
        OpenCVCamera(0).connect()
