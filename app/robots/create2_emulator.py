"""A Create 2 on the far side of a pseudo-terminal, speaking the Open Interface.

It stands in for the robot's serial port where no robot is: the tests, and
`smil serve --robot create2 --serial emulator`. It keeps the OI's rules that the backend
relies on: Start puts it in passive mode, where drive commands are ignored; Safe and Full
accept them; Stop turns the interface off. Drive Direct sets the wheel speeds, which move
the wheels, so the encoder counts it streams (signed 16-bit, rolling over) follow the
commands. Stream packets go out every 15 ms with header, length and checksum. On a map,
walls and obstacles stop the wheels and press the bumpers.
"""

from __future__ import annotations

import math
import os
import select
import struct
import threading
import time
import tty

import numpy as np

from app.robots import create2_protocol as oi
from sim.dynamics import wrap_angle
from sim.world import World

ARGUMENT_BYTES = {oi.START: 0, oi.SAFE: 0, oi.FULL: 0, oi.STOP: 0, 7: 0,  # 7: reset
                  oi.DRIVE_DIRECT: 4, oi.PAUSE_RESUME_STREAM: 1}


class Create2Emulator:
    def __init__(self, world: World | None = None, pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 encoders: tuple[int, int] = (0, 0)):
        self.world = world
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._lock = threading.Lock()
        self.mode = 0  # off
        self.wheels = (0, 0)  # right, left mm/s as commanded
        self.pose = pose
        self._counts = [float(encoders[0]), float(encoders[1])]  # left, right
        self.bumps = 0  # bit 0 right, bit 1 left
        self.streaming: tuple[int, ...] = ()
        self.paused = False
        self.responding = True  # False: a robot that is off or out of range
        self.accepts_safe = True  # False: Safe mode falls back to passive (a wheel lifted)
        self.received: list[tuple[int, bytes]] = []  # (opcode, arguments), in order
        self._buf = bytearray()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="create2-emulator", daemon=True)

    def start(self) -> Create2Emulator:
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop and release the pseudo-terminal (once: a closed fd number may be reused)."""
        if self._stop.is_set():
            return
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> Create2Emulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def opcodes(self) -> list[int]:
        with self._lock:
            return [op for op, _ in self.received]

    def press_bumpers(self, left: bool = False, right: bool = False) -> None:
        with self._lock:
            self.bumps = (2 if left else 0) | (1 if right else 0)

    def _run(self) -> None:
        last = next_packet = time.monotonic()
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], max(0.0, next_packet - time.monotonic()))
            if ready:
                try:
                    data = os.read(self._master, 4096)
                except OSError:
                    return
                if self.responding:
                    self._commands(data)
            now = time.monotonic()
            if now >= next_packet:
                self._move(now - last)
                last, next_packet = now, now + oi.STREAM_PERIOD_S
                packet = self._packet()
                if packet and self.responding:
                    try:
                        os.write(self._master, packet)
                    except OSError:
                        return

    def _commands(self, data: bytes) -> None:
        self._buf += data
        while self._buf:
            op = self._buf[0]
            if op == oi.STREAM:
                need = 2 + (self._buf[1] if len(self._buf) > 1 else 255)
            elif op in ARGUMENT_BYTES:
                need = 1 + ARGUMENT_BYTES[op]
            else:  # the robot ignores bytes that are not an opcode
                del self._buf[:1]
                continue
            if len(self._buf) < need:
                return
            args = bytes(self._buf[1:need])
            del self._buf[:need]
            with self._lock:
                self.received.append((op, args))
                self._apply(op, args)

    def _apply(self, op: int, args: bytes) -> None:
        if op == oi.START:
            self.mode = 1
        elif op in (oi.SAFE, oi.FULL) and self.mode and self.accepts_safe:
            self.mode = 2 if op == oi.SAFE else 3
        elif op in (oi.STOP, 7):
            self.mode, self.wheels, self.streaming = 0, (0, 0), ()
        elif op == oi.DRIVE_DIRECT and self.mode >= 2:  # ignored in passive mode
            right, left = struct.unpack(">hh", args)
            self.wheels = (max(-500, min(500, right)), max(-500, min(500, left)))
        elif op == oi.STREAM and self.mode:
            self.streaming, self.paused = tuple(args[1:]), False
        elif op == oi.PAUSE_RESUME_STREAM:
            self.paused = args[0] == 0

    def _move(self, dt: float) -> None:
        with self._lock:
            right, left = (s / 1000.0 for s in self.wheels)
            if right == 0 and left == 0:
                return
            x, y, yaw = self.pose
            v, w = (right + left) / 2, (right - left) / oi.WHEEL_BASE_M
            mid = yaw + 0.5 * w * dt
            nx, ny = x + v * dt * math.cos(mid), y + v * dt * math.sin(mid)
            if v != 0 and self._blocked(nx, ny):
                self.bumps = 3  # against a wall: both bumpers, the wheels stall
                return
            if self.world is not None:
                self.bumps = 0
            self.pose = (nx, ny, wrap_angle(yaw + w * dt))
            self._counts[0] += left * dt / oi.M_PER_COUNT
            self._counts[1] += right * dt / oi.M_PER_COUNT

    def _blocked(self, x: float, y: float) -> bool:
        return self.world is not None and bool(self.world.collides(np.array([x]), np.array([y]))[0])

    def _packet(self) -> bytes | None:
        with self._lock:
            if not self.streaming or self.paused:
                return None
            values = {oi.BUMPS_WHEEL_DROPS: self.bumps, oi.OI_MODE: self.mode, oi.VOLTAGE: 15600,
                      oi.BATTERY_CHARGE: 2400, oi.BATTERY_CAPACITY: 2696,
                      oi.LEFT_ENCODER: _counter(self._counts[0]),
                      oi.RIGHT_ENCODER: _counter(self._counts[1])}
            return oi.stream_packet({pid: values[pid] for pid in self.streaming if pid in values})


def _counter(counts: float) -> int:
    """Whole counts as the robot's signed 16-bit encoder register holds them (rolling over)."""
    return (math.floor(counts) + 32768) % 65536 - 32768
