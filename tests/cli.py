"""`smil` as the tests run it.

`smil(...)` runs the command line in a process of its own, as a user does. `smil_here(...)`
runs the same `app.cli.main` in the test's process and answers the same way; it is for the
quick catalog commands (`smil episodes ...`), where a process of their own spends most of
its seconds importing the app again. Both leave out the server's SMIL_DATABASE_URL, so the
catalog is the data folder's own SQLite file unless a test says otherwise.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys


def _env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k != "SMIL_DATABASE_URL"}


def smil(*args: str, check: bool = True, timeout: float = 300) -> subprocess.CompletedProcess:
    p = subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True,
                       timeout=timeout, env=_env())
    if check:
        assert p.returncode == 0, p.stderr
    return p


def smil_here(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    from app.cli import main

    out, err = io.StringIO(), io.StringIO()
    saved = os.environ.pop("SMIL_DATABASE_URL", None)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(args))
            except SystemExit as e:  # argparse's usage errors
                code = e.code if isinstance(e.code, int) else 2
    finally:
        if saved is not None:
            os.environ["SMIL_DATABASE_URL"] = saved
    p = subprocess.CompletedProcess(["smil", *args], code, out.getvalue(), err.getvalue())
    if check:
        assert p.returncode == 0, p.stderr
    return p
