"""The iRobot Create 2 Open Interface (OI spec, 2015 edition): the bytes we send and the
sensor stream we read. Pure functions and a parser; no I/O here."""

from __future__ import annotations

import struct
from dataclasses import dataclass

from sim.actions import MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED, Action

BAUD = 115200
START, SAFE, FULL, STOP = 128, 131, 132, 173  # opcodes
DRIVE_DIRECT, STREAM, PAUSE_RESUME_STREAM = 145, 148, 150
STREAM_HEADER = 19
STREAM_PERIOD_S = 0.015  # the robot sends a stream packet every 15 ms

MAX_WHEEL_MM_S = 500
WHEEL_BASE_M = 0.235
COUNTS_PER_REV = 508.8
WHEEL_DIAMETER_M = 0.072
M_PER_COUNT = 3.141592653589793 * WHEEL_DIAMETER_M / COUNTS_PER_REV

# sensor packets we stream: id -> struct format of its data (big-endian)
BUMPS_WHEEL_DROPS, OI_MODE, VOLTAGE, BATTERY_CHARGE, BATTERY_CAPACITY = 7, 35, 22, 25, 26
LEFT_ENCODER, RIGHT_ENCODER = 43, 44
PACKETS: dict[int, str] = {BUMPS_WHEEL_DROPS: ">B", OI_MODE: ">B", VOLTAGE: ">H",
                           BATTERY_CHARGE: ">H", BATTERY_CAPACITY: ">H",
                           LEFT_ENCODER: ">h", RIGHT_ENCODER: ">h"}
STREAMED = (BUMPS_WHEEL_DROPS, LEFT_ENCODER, RIGHT_ENCODER, OI_MODE, VOLTAGE,
            BATTERY_CHARGE, BATTERY_CAPACITY)
OI_MODES = {0: "off", 1: "passive", 2: "safe", 3: "full"}


def wheel_speeds(action: Action) -> tuple[int, int]:
    """(right, left) wheel speeds in mm/s for an action: throttle × 0.5 m/s forward,
    steering × 4.5 rad/s counter-clockwise. Past the wheels' ±500 mm/s both are scaled
    down together, so the robot keeps the curvature it was asked for."""
    v = action.throttle * MAX_LINEAR_SPEED
    w = action.steering * MAX_ANGULAR_SPEED
    right = (v + w * WHEEL_BASE_M / 2) * 1000
    left = (v - w * WHEEL_BASE_M / 2) * 1000
    peak = max(abs(right), abs(left))
    if peak > MAX_WHEEL_MM_S:
        right, left = right * MAX_WHEEL_MM_S / peak, left * MAX_WHEEL_MM_S / peak
    return round(right), round(left)


def drive_direct(right_mm_s: int, left_mm_s: int) -> bytes:
    """Opcode 145: right then left wheel velocity, signed 16-bit big-endian, ±500 mm/s."""
    for v in (right_mm_s, left_mm_s):
        if not -MAX_WHEEL_MM_S <= v <= MAX_WHEEL_MM_S:
            raise ValueError(f"wheel speed {v} mm/s is outside ±{MAX_WHEEL_MM_S}")
    return struct.pack(">Bhh", DRIVE_DIRECT, right_mm_s, left_mm_s)


def request_stream(packet_ids=STREAMED) -> bytes:
    return bytes([STREAM, len(packet_ids), *packet_ids])


def pause_stream() -> bytes:
    return bytes([PAUSE_RESUME_STREAM, 0])


def checksum(body: bytes) -> int:
    """The byte that makes the sum of a stream packet, header to checksum, 0 mod 256."""
    return -sum(body) & 0xFF


def stream_packet(values: dict[int, int]) -> bytes:
    """A stream packet as the robot sends it: 19, n, (id, data)..., checksum."""
    payload = b"".join(bytes([pid]) + struct.pack(PACKETS[pid], v) for pid, v in values.items())
    body = bytes([STREAM_HEADER, len(payload)]) + payload
    return body + bytes([checksum(body)])


def encoder_delta(new: int, old: int) -> int:
    """Counts moved between two readings of a signed 16-bit counter that rolls over."""
    return (new - old + 32768) % 65536 - 32768


@dataclass
class StreamParser:
    """Bytes from the serial port in, decoded stream packets out. A packet with a bad
    checksum or an unknown id is dropped and the parser looks for the next header, as
    the OI spec advises (the stream has no framing beyond header, length and checksum)."""

    dropped: int = 0

    def __post_init__(self):
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[dict[int, int]]:
        self._buf += data
        out = []
        while True:
            start = self._buf.find(STREAM_HEADER)
            if start < 0:
                self._buf.clear()
                return out
            del self._buf[:start]
            if len(self._buf) < 2:
                return out
            n = self._buf[1]
            if len(self._buf) < n + 3:
                return out
            packet = bytes(self._buf[:n + 3])
            values = _decode(packet[2:-1]) if sum(packet) & 0xFF == 0 else None
            if values is None:  # not a packet after all: skip this header byte
                self.dropped += 1
                del self._buf[:1]
                continue
            del self._buf[:n + 3]
            out.append(values)


def _decode(payload: bytes) -> dict[int, int] | None:
    values, i = {}, 0
    while i < len(payload):
        fmt = PACKETS.get(payload[i])
        size = struct.calcsize(fmt) if fmt else 0
        if fmt is None or i + 1 + size > len(payload):
            return None
        values[payload[i]] = struct.unpack_from(fmt, payload, i + 1)[0]
        i += 1 + size
    return values
