"""`smil worker`: runs a server's queued jobs on this machine (a GPU box), over HTTP.

The worker keeps a data folder of its own, a mirror: the episodes' files it has fetched
(kept between jobs, fetched again only when they changed), their catalog rows as the
server has them (trim, labels, deleted), the checkpoints it evaluates and the maps the
user added. A claimed job runs there through the same job runner the server uses
(app.jobs: the same `smil` command line, its own process, niced); the worker tails its
events and log and reports them about once a second, and the answer says whether the
job was cancelled. A trained checkpoint is uploaded before the job is reported done.
"""

from __future__ import annotations

import json
import logging
import socket
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx

from app.checkpoints import checkpoint_path, register_checkpoint
from app.jobs import FINAL, JOB_KINDS, JobRunner
from storage.catalog import NotFound
from storage.datadir import DataDir
from storage.edits import Edits, save_edits
from storage.models import Episode, Job

log = logging.getLogger(__name__)
REPORT_BYTES = 48_000  # under the server's 64 KB bound on a JSON body
EPISODE_FIELDS = set(Episode.model_fields)


@dataclass
class WorkerConfig:
    server: str
    token: str
    data: Path = Path("worker-data")
    name: str = field(default_factory=socket.gethostname)
    kinds: tuple[str, ...] = tuple(JOB_KINDS)
    poll_s: float = 2.0  # between claims while nothing is queued
    report_s: float = 1.0  # between reports while a job runs


class ServerGone(RuntimeError):
    """The job is no longer this worker's (the server marked it, or it was never ours)."""


class Worker:
    def __init__(self, config: WorkerConfig):
        self.config = config
        self.http = httpx.Client(base_url=config.server.rstrip("/"), timeout=60,
                                 headers={"Authorization": f"Bearer {config.token}"})
        self.mirror = DataDir(config.data, database=f"sqlite:///{Path(config.data) / 'smil.db'}")
        self.runner = JobRunner(self.mirror)  # stops what a previous worker left running here

    def close(self) -> None:
        self.runner.shutdown()
        self.http.close()

    # -- the loop -----------------------------------------------------------------------
    def run(self, once: bool = False) -> int:
        """Claim and run jobs until stopped; with once, until one job ran (or none was
        queued at the first ask). The number of jobs run."""
        ran = 0
        while True:
            try:
                claim = self._post("/api/workers/claim",
                                   {"worker": self.config.name, "kinds": list(self.config.kinds)})
            except httpx.HTTPError as e:
                log.warning("cannot reach %s (%s); asking again in %g s", self.config.server, e,
                            self.config.poll_s)
                claim = None
            if claim and claim["job"]:
                self.run_job(claim)
                ran += 1
            if once:
                return ran
            if not (claim and claim["job"]):
                time.sleep(self.config.poll_s)

    def run_job(self, claim: dict) -> None:
        job = claim["job"]
        log.info("running %s %s", job["kind"], job["id"])
        with Heartbeat(self.config, job["id"]) as beat:  # fetching, training, uploading alike
            self._run_held(job, claim, beat)

    def _run_held(self, job: dict, claim: dict, beat: Heartbeat) -> None:
        try:
            self._mirror(job, claim)
            local = self.runner.submit(job["kind"], job["params"], runs_on="local")
        except Exception as e:  # nothing started: the server hears why
            log.exception("cannot start %s", job["id"])
            self._finish(job["id"], "failed", f"the worker could not start it: {e}", None)
            return
        try:
            local = self._follow(job["id"], local, beat)
        except ServerGone as e:
            log.warning("%s: %s; stopping it here", job["id"], e)
            self._stop_local(local.id)
            return
        except KeyboardInterrupt:  # this worker stops: the server may give the job to another
            self._stop_local(local.id)
            self._finish(job["id"], "interrupted", f"worker {self.config.name} was stopped", None)
            raise
        if local.status == "done" and job["kind"] == "train":
            self._upload(job["id"], checkpoint_path(self.mirror, local.id))
        status = local.status if local.status in ("done", "cancelled") else "failed"
        self._finish(job["id"], status, local.error, local.result if job["kind"] != "train" else None)

    # -- what the job reads ---------------------------------------------------------------
    def _mirror(self, job: dict, claim: dict) -> None:
        maps = self.mirror.root / "maps"
        for name, text in claim["maps"].items():
            maps.mkdir(exist_ok=True)
            target = maps / f"{Path(name).name}.json"
            if not target.exists() or target.read_text() != text:
                target.write_text(text)
        ckpt_id = job["params"].get("checkpoint_id")
        if ckpt_id:
            self._fetch_checkpoint(ckpt_id)
        if job["kind"] in ("train", "dart_estimate"):
            self._fetch_episodes(claim["episodes"])

    def _fetch_checkpoint(self, ckpt_id: str) -> None:
        try:
            self.mirror.catalog.checkpoint(ckpt_id)
            return
        except NotFound:
            pass
        path = checkpoint_path(self.mirror, ckpt_id)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._download(f"/api/checkpoints/{ckpt_id}/file", path)
        register_checkpoint(self.mirror, path, "uploaded", ckpt_id)

    def _fetch_episodes(self, rows: list[dict]) -> None:
        wanted = {}
        for row in rows:
            ep = Episode.model_validate({k: v for k, v in row.items() if k in EPISODE_FIELDS})
            path = self.mirror.root / ep.file
            if not path.exists() or path.stat().st_size != ep.file_size:
                path.parent.mkdir(parents=True, exist_ok=True)
                self._download(f"/api/episodes/{ep.id}/file", path)
            save_edits(self.mirror.path_of(ep), Edits.of_row(ep))
            self.mirror.catalog.put_episode(ep)
            wanted[ep.id] = ep
        for ep in self.mirror.catalog.episodes():  # gone on the server: not selected here
            if ep.id not in wanted:
                ep.deleted = True
                self.mirror.catalog.put_episode(ep)

    def _download(self, route: str, path: Path) -> None:
        part = path.with_name(path.name + ".download")
        with self.http.stream("GET", route) as r:
            _raise_for(r)
            with open(part, "wb") as f:
                for chunk in r.iter_bytes(1 << 20):
                    f.write(chunk)
        part.replace(path)

    # -- while it runs ----------------------------------------------------------------------
    def _follow(self, job_id: str, local: Job, beat: Heartbeat) -> Job:
        events_at, log_at = 0, 0
        while True:
            if beat.gone is not None:
                raise ServerGone(beat.gone)
            local = self.mirror.catalog.job(local.id)
            events, events_next = self.runner.events(local.id, events_at)
            text, log_next = _read_from(self.runner.paths(local.id).log, log_at)
            try:
                cancel = self._report(job_id, events, text)
                beat.reported()
                events_at, log_at = events_next, log_next
            except httpx.HTTPError as e:  # the server is away: keep running, tell it later
                log.warning("cannot report %s (%s)", job_id, e)
                cancel = False
            if local.status in FINAL:
                return local
            if (cancel or beat.cancel) and local.status not in FINAL:
                self._stop_local(local.id)
            time.sleep(self.config.report_s)

    def _report(self, job_id: str, events: list[dict], text: str) -> bool:
        cancel = False
        for batch_events, batch_text in _batches(events, text):
            answer = self._post("/api/workers/report", {"job_id": job_id, "worker": self.config.name,
                                                        "events": batch_events, "log": batch_text})
            cancel = cancel or answer["cancel"]
        return cancel

    def _stop_local(self, local_id: str) -> None:
        try:
            self.runner.cancel(local_id)
        except Exception:  # it ended meanwhile
            pass
        deadline = time.monotonic() + 30
        while self.mirror.catalog.job(local_id).status not in FINAL and time.monotonic() < deadline:
            time.sleep(0.2)

    # -- the end ----------------------------------------------------------------------------
    def _upload(self, job_id: str, path: Path) -> None:
        r = self.http.put("/api/workers/checkpoint", content=path.read_bytes(),  # MBs, not GBs
                          params={"job_id": job_id, "worker": self.config.name})
        _raise_for(r)

    def _finish(self, job_id: str, status: str, error: str | None, output: dict | None) -> None:
        body = {"job_id": job_id, "worker": self.config.name, "status": status,
                "error": error[-2000:] if error else None, "output": output}
        for attempt in range(10):  # the server may be restarting: the result is worth a wait
            try:
                self._post("/api/workers/finish", body)
                return
            except ServerGone as e:
                log.warning("%s: %s", job_id, e)
                return
            except httpx.HTTPError as e:
                log.warning("cannot report the end of %s (%s); again in %d s", job_id, e, attempt + 1)
                time.sleep(attempt + 1)

    def _post(self, route: str, body: dict) -> dict:
        r = self.http.post(route, json=body)
        _raise_for(r)
        return r.json()


class Heartbeat:
    """Reports "still here" every `report_s` from its own thread while a job is held, so
    a long fetch or upload never looks like a dead worker; notes a cancel or a lost job.
    While the job runs, the worker's own reports of its events renew the lease: the beat
    skips a turn after one (`reported`), so the server hears from the worker once a turn."""

    def __init__(self, config: WorkerConfig, job_id: str):
        self.config, self.job_id = config, job_id
        self.cancel = False
        self.gone: str | None = None
        self._stop = threading.Event()
        self._last_report = 0.0  # time.monotonic() of the worker's last report of this job
        self._thread = threading.Thread(target=self._beat, name=f"heartbeat-{job_id}", daemon=True)

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def reported(self) -> None:
        self._last_report = time.monotonic()

    def _beat(self) -> None:
        with httpx.Client(base_url=self.config.server.rstrip("/"), timeout=10,
                          headers={"Authorization": f"Bearer {self.config.token}"}) as http:
            while not self._stop.wait(self.config.report_s):
                if time.monotonic() - self._last_report < self.config.report_s:
                    continue  # the worker's own report renewed the lease this turn
                try:
                    r = http.post("/api/workers/report", json={"job_id": self.job_id,
                                                               "worker": self.config.name})
                    _raise_for(r)
                    self.cancel = self.cancel or r.json()["cancel"]
                except ServerGone as e:
                    self.gone = str(e)
                    return
                except httpx.HTTPError as e:  # away for a moment: the lease allows for it
                    log.warning("heartbeat of %s: %s", self.job_id, e)


def _raise_for(r: httpx.Response) -> None:
    if r.status_code == 409:
        r.read()
        raise ServerGone(r.json().get("detail", r.text))
    if r.status_code >= 400:
        r.read()
        raise httpx.HTTPStatusError(f"{r.status_code}: {r.text[:500]}", request=r.request, response=r)


def _read_from(path: Path, offset: int) -> tuple[str, int]:
    if not path.exists():
        return "", offset
    with open(path, "rb") as f:
        f.seek(offset)
        chunk = f.read()
    return chunk.decode(errors="replace"), offset + len(chunk)


def _batches(events: list[dict], text: str):
    """Reports under the server's body bound: events and log text in pieces."""
    batch, size = [], 0
    for e in events:
        n = len(json.dumps(e)) + 2
        if batch and size + n > REPORT_BYTES:
            yield batch, ""
            batch, size = [], 0
        batch.append(e)
        size += n
    pieces = [text[i:i + 16_000] for i in range(0, len(text), 16_000)] or [""]
    yield batch, pieces[0]
    for piece in pieces[1:]:
        yield [], piece
