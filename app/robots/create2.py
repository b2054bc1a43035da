"""The real robot: an iRobot Create 2 on a serial port (Open Interface) and a camera.

The control loop never touches the port. `send_command` only replaces the command in a
slot; a writer thread sends Drive Direct when the command changes (and
repeats it every second), and a reader thread decodes the sensor stream into odometry,
bumper events and battery state. If no command arrives for WATCHDOG_S (the loop or the
server stalled), the writer stops the wheels by itself.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import serial

from app.robots import create2_protocol as oi
from app.robots.base import CameraFrame, Robot, RobotConfig
from app.robots.cameras import Camera, OpenCVCamera, RenderedCamera
from sim.actions import STOP, Action
from sim.dynamics import wrap_angle

log = logging.getLogger(__name__)
WATCHDOG_S = 0.5
REPEAT_S = 1.0  # resend an unchanged command this often
FIRST_PACKET_S = 2.0


@dataclass(frozen=True)
class Create2Config(RobotConfig):
    serial: str = field(default="/dev/ttyUSB0", metadata={
        "help": "the robot's serial port (any pyserial URL), or 'emulator' for an emulated "
                "Create 2 on --map"})
    camera: str = field(default="0", metadata={"help": "the USB camera's OpenCV index or device path"})
    map: str = field(default="floor3", metadata={"help": "with --serial emulator: the map it drives"})


class Create2Robot(Robot):
    kind = "create2"
    config_class = Create2Config

    def __init__(self, port: str, camera: Camera, start_pose=(0.0, 0.0, 0.0), on_close=None,
                 clock: Callable[[], float] = time.monotonic):
        self.port_name = port
        self.camera = camera
        self._on_close = on_close  # e.g. an emulator to shut down with the robot
        self._clock = clock  # seconds; the watchdog's time (a test's clock in the tests)
        self._lock = threading.Lock()
        self._command, self._command_t = STOP, clock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._pose = start_pose
        self._encoders: tuple[int, int] | None = None  # left, right at the last packet
        self.sensors: dict[int, int] = {}
        self.collisions = 0  # bumper presses (rising edges), as the status reports them
        self.sent: list[tuple[int, int]] = []  # the last wheel speeds written, newest last
        self._first_packet = threading.Event()
        self._threads: list[threading.Thread] = []
        self._serial: serial.SerialBase | None = None  # opened by connect()

    @classmethod
    def from_config(cls, config: Create2Config, dt: float) -> Create2Robot:
        """On `config.serial`, with an OpenCV camera; with serial "emulator", on an
        emulated Create 2 driving the map, whose camera renders the map at its true pose."""
        if config.serial != "emulator":
            device = int(config.camera) if config.camera.isdigit() else config.camera
            return cls(config.serial, OpenCVCamera(device, config.width, config.height))
        from app.robots.create2_emulator import Create2Emulator
        from sim.env import as_world, start_pose
        from sim.mapfile import load_map
        from sim.render import Renderer

        world = as_world(load_map(config.map))
        pose = start_pose(world, "traverse_hallway", None)
        emulator = Create2Emulator(world, pose).start()
        camera = RenderedCamera(Renderer(world, config.width, config.height).render,
                                lambda: emulator.pose)
        return cls(emulator.port, camera, start_pose=pose, on_close=emulator.close)

    # -- lifecycle --------------------------------------------------------------------------
    def connect(self) -> None:
        try:
            self._serial = serial.serial_for_url(self.port_name, baudrate=oi.BAUD, timeout=0.05,
                                                 write_timeout=0.5)
        except serial.SerialException as e:
            raise RuntimeError(f"Create 2: cannot open {self.port_name}: {e}") from e
        self._serial.write(bytes([oi.START, oi.SAFE]) + oi.request_stream())
        self._threads = [threading.Thread(target=self._read, name="create2-read", daemon=True),
                         threading.Thread(target=self._write, name="create2-write", daemon=True)]
        for t in self._threads:
            t.start()
        if not self._first_packet.wait(FIRST_PACKET_S):
            self.disconnect()
            raise RuntimeError(f"Create 2: no sensor stream on {self.port_name} within "
                               f"{FIRST_PACKET_S:.0f} s; is the robot on, and is this its port?")
        mode = oi.OI_MODES.get(self.sensors.get(oi.OI_MODE, -1), "unknown")
        if mode not in ("safe", "full"):
            self.disconnect()
            raise RuntimeError(f"Create 2: the robot stays in {mode} mode and will not drive "
                               "(a wheel lifted, or the battery low?)")
        self.camera.connect()
        log.info("Create 2 on %s: %s mode, battery %s of %s mAh", self.port_name, mode,
                 self.sensors.get(oi.BATTERY_CHARGE), self.sensors.get(oi.BATTERY_CAPACITY))

    def disconnect(self) -> None:
        self._stop.set()
        self._wake.set()
        for t in self._threads:
            t.join(timeout=2)
        port = self._serial
        if port is not None and port.is_open:
            try:  # wheels off, stream off, interface off
                port.write(oi.drive_direct(0, 0) + oi.pause_stream() + bytes([oi.STOP]))
                port.flush()
            except serial.SerialException:
                log.warning("Create 2: could not send the stop commands to %s", self.port_name)
            port.close()
        self.camera.disconnect()
        if self._on_close is not None:
            self._on_close()

    # -- the Robot interface -----------------------------------------------------------------
    def read_latest_frame(self) -> CameraFrame:
        return self.camera.read_latest()

    def send_command(self, action: Action, dt: float) -> None:
        """The robot moves in real time: nothing to step; the writer sends the change."""
        with self._lock:
            changed = action != self._command
            self._command, self._command_t = action, self._clock()
        if changed:
            self._wake.set()

    def pose(self) -> tuple[float, float, float]:
        with self._lock:
            return self._pose

    def environment(self) -> str | None:
        return None  # no map knowledge on the real robot

    def details(self) -> dict[str, object]:
        with self._lock:
            s = dict(self.sensors)
        bumps = s.get(oi.BUMPS_WHEEL_DROPS, 0)
        return {"port": self.port_name, "OI mode": oi.OI_MODES.get(s.get(oi.OI_MODE, -1), "unknown"),
                "battery": f"{s.get(oi.BATTERY_CHARGE, 0)} of {s.get(oi.BATTERY_CAPACITY, 0)} mAh, "
                           f"{s.get(oi.VOLTAGE, 0) / 1000:.1f} V",
                "bumpers": " ".join(n for n, bit in (("left", 2), ("right", 1)) if bumps & bit) or "free"}

    # -- threads ---------------------------------------------------------------------------
    def _write(self) -> None:
        last, last_t = None, 0.0
        while not self._stop.is_set():
            self._wake.wait(0.05)
            self._wake.clear()
            now = self._clock()
            with self._lock:
                stale = now - self._command_t > WATCHDOG_S
                action = STOP if stale else self._command
            speeds = oi.wheel_speeds(action)
            if speeds == last and now - last_t < REPEAT_S:
                continue
            if stale and last not in (None, (0, 0)):
                log.warning("Create 2: no command for %.1f s; stopping the wheels", WATCHDOG_S)
            try:
                self._serial.write(oi.drive_direct(*speeds))
            except serial.SerialException as e:
                log.error("Create 2: writing to %s failed: %s", self.port_name, e)
                continue
            last, last_t = speeds, now
            self.sent = [*self.sent[-63:], speeds]

    def _read(self) -> None:
        parser = oi.StreamParser()
        while not self._stop.is_set():
            try:
                data = self._serial.read(256)
            except serial.SerialException as e:
                log.error("Create 2: reading %s failed: %s", self.port_name, e)
                return
            for packet in parser.feed(data):
                self._update(packet)

    def _update(self, packet: dict[int, int]) -> None:
        with self._lock:
            bumps_before = self.sensors.get(oi.BUMPS_WHEEL_DROPS, 0) & 3
            self.sensors.update(packet)
            if packet.get(oi.BUMPS_WHEEL_DROPS, 0) & 3 and not bumps_before:
                self.collisions += 1
            if oi.LEFT_ENCODER in packet and oi.RIGHT_ENCODER in packet:
                now = (packet[oi.LEFT_ENCODER], packet[oi.RIGHT_ENCODER])
                if self._encoders is not None:
                    self._pose = _odometry(self._pose, now, self._encoders)
                self._encoders = now
        self._first_packet.set()


def _odometry(pose, encoders, before) -> tuple[float, float, float]:
    """The pose after the wheels moved from `before` to `encoders` counts (left, right)."""
    left = oi.encoder_delta(encoders[0], before[0]) * oi.M_PER_COUNT
    right = oi.encoder_delta(encoders[1], before[1]) * oi.M_PER_COUNT
    x, y, yaw = pose
    d, turn = (left + right) / 2, (right - left) / oi.WHEEL_BASE_M
    mid = yaw + turn / 2
    return x + d * math.cos(mid), y + d * math.sin(mid), wrap_angle(yaw + turn)
