"""A job's process ends with the runner that started it.

A job runs as a `smil` process of its own (app/jobs.py), in a session of its own so that a
cancel stops its whole group. If the server or the worker that started it is killed, no one
is left to read its events or take its checkpoint, and a training would go on using the
machine (a GPU box's GPU) until the next runner's start stopped it. The runner names itself
in the child's environment; the child watches that its parent is still that process and, if
not, sends itself SIGTERM: a training stops at the next step without writing a checkpoint,
anything else ends at once. Processes the job starts itself (torchrun's ranks) are not the
runner's children: the variable is taken out of the environment they inherit.
"""

from __future__ import annotations

import os
import signal
import threading
import time

ENV = "SMIL_EXIT_WITH_PARENT"  # the runner's pid
POLL_S = 0.5


def runner_env() -> dict[str, str]:
    """What a runner adds to its job's environment."""
    return {ENV: str(os.getpid())}


def watch_parent_if_asked() -> bool:
    """Start the watch if this process is a runner's job; whether it was started."""
    runner = os.environ.pop(ENV, None)
    if not runner or not runner.isdigit() or int(runner) != os.getppid():
        return False  # not a job, or not the runner's own child
    parent = int(runner)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(POLL_S)
        os.kill(os.getpid(), signal.SIGTERM)  # orphaned: the runner is gone

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    return True
