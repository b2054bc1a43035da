"""A real PostgreSQL server for the tests, started in a temporary folder (Debian's
`postgresql` package, which .ci/run installs) and stopped after.

PostgreSQL refuses to run as root; as root the server runs as the `postgres` user the
package creates. Each test gets a database of its own (`PgServer.new_database`).
"""

from __future__ import annotations

import glob
import itertools
import os
import pwd
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import psycopg

from tests.ports import free_port


def pg_bin(name: str) -> str:
    """A server program of the newest installed PostgreSQL (Debian keeps them out of PATH)."""
    found = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"),
                   key=lambda p: int(Path(p).parts[-3]))
    path = found[-1] if found else shutil.which(name)
    if not path:
        raise RuntimeError(f"PostgreSQL's {name} is not installed: the catalog tests need a real "
                           "server (apt-get install postgresql; .ci/run does this)")
    return path


@dataclass
class PgServer:
    root: Path
    port: int
    user: str
    _n: itertools.count = field(default_factory=itertools.count)

    def url(self, database: str = "postgres") -> str:
        return f"postgresql+psycopg://{self.user}@127.0.0.1:{self.port}/{database}"

    def connect(self, database: str = "postgres") -> psycopg.Connection:
        return psycopg.connect(host="127.0.0.1", port=self.port, user=self.user,
                               dbname=database, autocommit=True)

    def new_database(self) -> str:
        """The URL of a new, empty database."""
        name = f"t{os.getpid()}_{next(self._n)}"
        with self.connect() as c:
            c.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)


def _as_postgres() -> dict:
    """Keyword arguments that run a program as `postgres` when we are root."""
    if os.geteuid() != 0:
        return {}
    pw = pwd.getpwnam("postgres")
    return {"user": pw.pw_uid, "group": pw.pw_gid, "extra_groups": []}


def start_postgres() -> PgServer:
    root = Path(tempfile.mkdtemp(prefix="smil-pg-"))
    run_as = _as_postgres()
    if run_as:
        os.chmod(root, 0o755)
        shutil.chown(root, run_as["user"], run_as["group"])
    data = root / "data"
    user = "smil"
    subprocess.run([pg_bin("initdb"), "-D", str(data), "-U", user, "-A", "trust", "-E", "UTF8",
                    "--no-sync"], check=True, capture_output=True, **run_as)
    port = free_port()
    subprocess.run([pg_bin("pg_ctl"), "-D", str(data), "-l", str(root / "log.txt"), "-w", "-o",
                    f"-p {port} -k {root} -c listen_addresses=127.0.0.1 -c fsync=off "
                    "-c max_connections=200", "start"], check=True, capture_output=True, **run_as)
    server = PgServer(root, port, user)
    deadline = time.monotonic() + 30
    while True:
        try:
            server.connect().close()
            return server
        except psycopg.OperationalError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def stop_postgres(server: PgServer) -> None:
    subprocess.run([pg_bin("pg_ctl"), "-D", str(server.root / "data"), "-m", "fast", "-w", "stop"],
                   capture_output=True, **_as_postgres())
    shutil.rmtree(server.root, ignore_errors=True)
