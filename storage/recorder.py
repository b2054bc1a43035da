"""The recorder: a writer thread behind a bounded queue, so the caller never waits on disk.

`put(frame)` never blocks: when the queue is full the frame is dropped and counted (the
target is zero). The file is `<id>.mcap.part` until `finish()` renames it to `<id>.mcap`, and locked (flock)
while it is written: another process opening the data folder (a job, a second recorder)
leaves a live recording alone and salvages only the `.part` files nobody holds.
Chunks are closed and handed to the OS every `flush_interval_s` of recording time, so a
crash loses at most that much (see `storage.recovery`).
"""

from __future__ import annotations

import fcntl
import os
import queue
import threading
from dataclasses import dataclass
from pathlib import Path

from errors import SmilError
from storage.mcap_file import EpisodeFile
from storage.schema import EpisodeEnd, EpisodeMeta, FrameRecord

PART_SUFFIX = ".mcap.part"
DEFAULT_QUEUE_FRAMES = 512  # about 17 s of 30 fps: only a stalled disk fills it
FLUSH_INTERVAL_S = 0.5


class RecordingFailed(SmilError, RuntimeError):
    """The writer stopped (disk full, unwritable); the frames it wrote are in `part`, which
    opening the data folder salvages (once there is space to)."""

    def __init__(self, episode_id: str, part: Path, cause: BaseException):
        self.episode_id, self.part, self.cause = episode_id, part, cause
        super().__init__(f"recording {episode_id} stopped: {cause}")


@dataclass(frozen=True)
class RecordingResult:
    meta: EpisodeMeta
    path: Path
    end: EpisodeEnd
    file_size: int

    @property
    def frames(self) -> int:
        return self.end.frames


class Recorder:
    def __init__(self, episodes_dir: Path, meta: EpisodeMeta, period_s: float = 0.05,
                 queue_frames: int = DEFAULT_QUEUE_FRAMES, flush_interval_s: float = FLUSH_INTERVAL_S):
        self.meta = meta
        self.period_s = period_s
        self.final_path = Path(episodes_dir) / f"{meta.id}.mcap"
        self.part_path = Path(episodes_dir) / f"{meta.id}{PART_SUFFIX}"
        self._queue: queue.Queue[FrameRecord | None] = queue.Queue(maxsize=queue_frames)
        self._flush_ns = int(flush_interval_s * 1e9)
        self.dropped = 0
        self.accepted = 0
        self._error: BaseException | None = None
        self._stream = open(self.part_path, "xb")  # noqa: SIM115 - closed by the thread
        try:
            # held until the file is renamed or the writer fails (storage.recovery.claimed)
            fcntl.flock(self._stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            self._file = EpisodeFile(self._stream, meta, writeback=True)
            self._file.flush()  # header, schemas, channels and metadata are on disk at once
        except OSError:  # no room even for the header: nothing worth keeping
            try:
                self._stream.close()  # flushes the buffer: fails again on a full disk
            except OSError:
                pass
            self.part_path.unlink(missing_ok=True)
            raise
        self._thread = threading.Thread(target=self._run, name=f"recorder-{meta.id}", daemon=True)
        self._thread.start()

    @property
    def frames_written(self) -> int:
        return self._file.frames

    @property
    def error(self) -> BaseException | None:
        """Why the writer stopped (a full disk, say); None while it writes."""
        return self._error

    def put(self, frame: FrameRecord, wait: bool = False) -> bool:
        """Queue a frame for writing; False (and counted) if the queue was full or the
        writer has stopped. `wait`: when the queue is full, wait for room instead (offline
        recording, where no control loop waits on the caller)."""
        while self._error is None:  # a writer that stops while we wait ends the wait
            try:
                if wait:
                    self._queue.put(frame, timeout=0.1)
                else:
                    self._queue.put_nowait(frame)
            except queue.Full:
                if not wait:
                    break
                continue
            self.accepted += 1
            return True
        self.dropped += 1
        return False

    def _run(self) -> None:
        last_flush: int | None = None
        try:
            while (frame := self._queue.get()) is not None:
                self._file.write(frame)
                if last_flush is None:
                    last_flush = frame.time_ns
                elif frame.time_ns - last_flush >= self._flush_ns:
                    self._file.flush()
                    last_flush = frame.time_ns
        except BaseException as e:  # surfaced by finish(); the .part file stays for recovery
            self._error = e

    def finish(self, outcome: str | None = None) -> RecordingResult:
        """Write what is queued, close the file and rename it; returns what was recorded."""
        while self._thread.is_alive():  # a dead writer leaves a full queue: never wait on it
            try:
                self._queue.put(None, timeout=0.1)
                break
            except queue.Full:
                continue
        self._thread.join()
        if self._error is not None:
            try:
                self._stream.close()  # what reached the disk stays in the .part file
            except OSError:
                pass
            raise RecordingFailed(self.meta.id, self.part_path, self._error) from self._error
        duration = round(self._file.duration_s(self.period_s), 6)
        end = self._file.finish(EpisodeEnd(self._file.frames, self.dropped, duration, outcome))
        os.fsync(self._stream.fileno())  # durable before the rename makes it final
        os.replace(self.part_path, self.final_path)  # renamed while still locked
        self._stream.close()
        return RecordingResult(self.meta, self.final_path, end, self.final_path.stat().st_size)
