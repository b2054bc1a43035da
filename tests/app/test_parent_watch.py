"""A job's process ends when the runner that started it is gone (app/parent_watch.py);
test_worker sees it for a real training whose worker is killed."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from tests.app.test_worker import _alive

CHILD = ("from app.parent_watch import watch_parent_if_asked; import time; "
         "print(watch_parent_if_asked(), flush=True); time.sleep(60)")
# a runner that starts the child with runner_env(), says its pid and whether it watches, and dies
RUNNER = f"""
import os, subprocess, sys
from app.parent_watch import runner_env
child = subprocess.Popen([sys.executable, "-c", {CHILD!r}], env=os.environ | runner_env(),
                         stdout=subprocess.PIPE, text=True, start_new_session=True)
print(child.pid, child.stdout.readline().strip(), flush=True)
os._exit(0)
"""


def test_a_job_stops_itself_when_its_runner_dies():
    out = subprocess.run([sys.executable, "-c", RUNNER], capture_output=True, text=True, timeout=60)
    pid, watching = out.stdout.split()
    assert watching == "True"
    deadline = time.monotonic() + 20
    while _alive(int(pid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(int(pid))


def test_only_the_runners_own_child_watches(monkeypatch):
    from app.parent_watch import ENV, watch_parent_if_asked

    assert not watch_parent_if_asked()  # not a job
    monkeypatch.setenv(ENV, str(os.getpid()))  # a torchrun rank: its parent is the launcher
    assert not watch_parent_if_asked()
    assert ENV not in os.environ  # and its own children do not inherit it
