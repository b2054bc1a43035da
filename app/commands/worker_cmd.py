"""`smil worker`: run a server's queued jobs on this machine (app/worker.py)."""

from __future__ import annotations

import logging
import os
import signal
import socket
from pathlib import Path

from app.commands.common import names_from
from app.jobs import JOB_KINDS
from errors import UsageError


def register(sub) -> None:
    p = sub.add_parser("worker", help="run the training, evaluation and DART jobs a server queues "
                                      "for workers, here (a GPU box)")
    p.add_argument("--server", required=True, help="the server's URL, e.g. http://robot:8000")
    p.add_argument("--token", default=os.environ.get("SMIL_TOKEN"),
                   help="the server's access token (default: $SMIL_TOKEN)")
    p.add_argument("--data", type=Path, default=Path(os.environ.get("SMIL_WORKER_DATA", "worker-data")),
                   help="this worker's own folder: the episodes and checkpoints it fetched, "
                        "its jobs (default: $SMIL_WORKER_DATA or ./worker-data)")
    p.add_argument("--name", default=socket.gethostname(),
                   help="how the page shows this worker (default: the host name)")
    p.add_argument("--kinds", type=names_from(JOB_KINDS, "job kind", tuple(JOB_KINDS)),
                   default=tuple(JOB_KINDS), help="the kinds of job it takes: all (the default) "
                                                  "or some of " + ", ".join(JOB_KINDS))
    p.add_argument("--poll", type=float, default=2.0, metavar="S",
                   help="seconds between asks while nothing is queued")
    p.add_argument("--once", action="store_true", help="run one job (if one is queued) and stop")
    p.set_defaults(run=run)


def run(args) -> int:
    from app.worker import Worker, WorkerConfig

    if not args.token:
        raise UsageError("the server's token is needed: --token T or SMIL_TOKEN")
    if not args.server.startswith(("http://", "https://")):
        raise UsageError(f"--server must be an http(s) URL, got {args.server!r}")
    if not args.poll > 0:
        raise UsageError(f"--poll must be positive, got {args.poll}")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    worker = Worker(WorkerConfig(server=args.server, token=args.token, data=args.data,
                                 name=args.name, kinds=args.kinds, poll_s=args.poll))
    print(f"smil worker {args.name}: taking {', '.join(args.kinds)} jobs from {args.server}",
          flush=True)
    # SIGTERM (docker stop, systemd) ends the loop as Ctrl-C does: the job running here is
    # stopped and reported interrupted, so the server can retry it at once
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        worker.run(once=args.once)
    except KeyboardInterrupt:
        print(f"smil worker {args.name}: stopped", flush=True)
    finally:
        worker.close()
    return 0


def _interrupt(_signum, _frame) -> None:
    raise KeyboardInterrupt
