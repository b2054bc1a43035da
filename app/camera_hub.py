"""One JPEG per camera frame, shared by every viewer and the recorder.

Each viewer has its own latest-frame slot: the control loop only replaces the slot and
wakes the viewer's task (a non-blocking call into the event loop), so a slow or stalled
viewer skips frames and never delays the loop or the other viewers.
"""

from __future__ import annotations

import asyncio
import struct
import threading
import time
from dataclasses import dataclass

HEADER = struct.Struct("<QQQ")  # sequence, capture time ns, send time ns (time.time_ns)


@dataclass(frozen=True)
class EncodedFrame:
    seq: int
    capture_ns: int
    jpeg: bytes

    def message(self) -> bytes:
        return HEADER.pack(self.seq, self.capture_ns, time.time_ns()) + self.jpeg


class Viewer:
    def __init__(self, loop: asyncio.AbstractEventLoop):
        self._loop = loop
        self._event = asyncio.Event()
        self._latest: EncodedFrame | None = None
        self.sent = 0
        self.skipped = 0

    def offer(self, frame: EncodedFrame) -> None:  # any thread
        if self._latest is not None:
            self.skipped += 1  # the viewer did not take the previous one in time
        self._latest = frame
        self._loop.call_soon_threadsafe(self._event.set)

    async def next(self) -> EncodedFrame:
        while self._latest is None:
            self._event.clear()
            await self._event.wait()
        frame, self._latest = self._latest, None
        self.sent += 1
        return frame


class CameraHub:
    def __init__(self):
        self._lock = threading.Lock()
        self._viewers: set[Viewer] = set()
        self.latest: EncodedFrame | None = None
        self.published = 0

    def add(self, loop: asyncio.AbstractEventLoop) -> Viewer:
        v = Viewer(loop)
        with self._lock:
            self._viewers.add(v)
            if self.latest is not None:
                v.offer(self.latest)
        return v

    def remove(self, viewer: Viewer) -> None:
        with self._lock:
            self._viewers.discard(viewer)

    def publish(self, frame: EncodedFrame) -> None:
        with self._lock:
            self.latest = frame
            self.published += 1
            viewers = list(self._viewers)
        for v in viewers:
            v.offer(frame)

    @property
    def viewers(self) -> int:
        with self._lock:
            return len(self._viewers)
