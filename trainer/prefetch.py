"""Preparing the next batches in a thread while the current one trains.

Gathering a batch from the frame cache, moving it to the device and augmenting it are
tensor operations that release the GIL, so a second thread overlaps them with the model's
step instead of adding their time to it. Items come out in order; the worker's error is
raised in the consumer; stopping early (break, exception) ends the worker."""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")
_DONE = object()


class _Failed:
    def __init__(self, error: BaseException):
        self.error = error


def prefetched(make: Callable[[T], R], items: Iterable[T], depth: int = 2) -> Iterator[R]:
    """make(item) for each item, up to `depth` computed ahead in a worker thread."""
    q: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def work() -> None:
        try:
            for item in items:
                if stop.is_set():
                    return
                out = make(item)
                while not stop.is_set():
                    try:
                        q.put(out, timeout=0.1)
                        break
                    except queue.Full:
                        continue
            q.put(_DONE)
        except BaseException as e:  # handed to the consumer
            q.put(_Failed(e))

    worker = threading.Thread(target=work, name="batch-prefetch", daemon=True)
    worker.start()
    try:
        while (out := q.get()) is not _DONE:
            if isinstance(out, _Failed):
                raise out.error
            yield out
    finally:
        stop.set()
        while worker.is_alive():  # unblock a worker waiting to put
            try:
                q.get_nowait()
            except queue.Empty:
                worker.join(0.05)
