"""Jobs run by a `smil worker` on another machine (a GPU box): the server's half.

A job queued with runs_on "worker" waits until a worker claims it: one conditional UPDATE,
so two workers never get the same job (storage.catalog.claim_job). The claim's answer
carries what the job needs from here: the episodes' catalog rows (trim, labels), the map
files the user added, and which checkpoint it reads. The worker fetches the files it lacks
over HTTP, runs the same `smil` command line there, and reports back about once a second:
new events and log lines, which are appended to the job's own files here (so the page's
live curves work as for a local job), and the answer says whether the job was cancelled.
A trained checkpoint comes back through the checks every upload passes, and is listed only
when the job ends well. A worker silent for `lease_s` has its job marked interrupted; a
retry is a new job with the same parameters.
"""

from __future__ import annotations

import json
import logging
import threading
from datetime import UTC, datetime
from pathlib import Path

from app.jobs import FINAL, JobError, JobRunner
from storage.models import Episode, Job

log = logging.getLogger(__name__)
LEASE_S = 30.0  # a worker reports every second; this long without a word, it is gone
EPISODE_KINDS = ("train", "dart_estimate")  # the kinds that read recorded episodes


class NotYourJob(JobError):
    """A report about a job this worker does not hold (any more): HTTP 409."""


def aware(t: datetime | None) -> datetime | None:
    """Databases hand datetimes back without their zone (they were stored in UTC)."""
    return t.replace(tzinfo=UTC) if t is not None and t.tzinfo is None else t


class WorkerJobs:
    def __init__(self, runner: JobRunner, lease_s: float = LEASE_S):
        self.runner = runner
        self.catalog = runner.data.catalog
        self.lease_s = lease_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch_leases, name="worker-leases", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    # -- claim --------------------------------------------------------------------------
    def claim(self, worker: str, kinds: tuple[str, ...]) -> Job | None:
        return self.catalog.claim_job(worker, kinds)

    def episodes_for(self, job: Job) -> list[Episode]:
        """The rows a job's command selects from (it applies its own filters again there)."""
        if job.kind not in EPISODE_KINDS:
            return []
        tasks, maps = job.params.get("tasks"), job.params.get("maps")
        return [e for e in self.catalog.episodes()
                if (not tasks or e.task in tasks) and (not maps or e.map in maps)]

    def maps_for(self, job: Job) -> dict[str, str]:
        """The map files the user put in this data folder (an evaluation may name them)."""
        if job.kind != "eval":
            return {}
        folder = self.runner.data.root / "maps"
        return {p.stem: p.read_text() for p in sorted(folder.glob("*.json"))} if folder.is_dir() else {}

    # -- reports ------------------------------------------------------------------------
    def held(self, job_id: str, worker: str) -> Job:
        job = self.catalog.job(job_id)
        if job.runs_on != "worker" or job.worker != worker or job.status != "running":
            raise NotYourJob(f"job {job_id} is not running on worker {worker!r} "
                             f"({job.status}{', on ' + job.worker if job.worker else ''})")
        return job

    def report(self, job_id: str, worker: str, events: list[dict], log_text: str) -> bool:
        """Append what the worker saw; True when the job is to be cancelled."""
        job = self.held(job_id, worker)
        paths = self.runner.paths(job_id)
        if events:
            with open(paths.events, "a") as f:
                f.write("".join(json.dumps(e) + "\n" for e in events))
        if log_text:
            with open(paths.log, "a") as f:
                f.write(log_text)
        self.catalog.update_job_if(job_id, "running", heartbeat_at=datetime.now(UTC))
        return job.cancel_requested

    def checkpoint_part(self, job_id: str, worker: str) -> tuple[Path, Path]:
        """Where an uploaded checkpoint is written (part) and where it goes once checked."""
        self.held(job_id, worker)
        final = self.runner.checkpoint_path(job_id)
        return final.with_suffix(".upload"), final

    def finish(self, job_id: str, worker: str, status: str, error: str | None,
               output: dict | None) -> Job:
        """The worker's process ended: conclude the job as a local one would be."""
        job = self.held(job_id, worker)
        paths = self.runner.paths(job_id)
        if status == "interrupted":  # retryable, as when a worker falls silent
            self.catalog.update_job_if(job_id, "running", status="interrupted",
                                       error=f"{error or 'the worker stopped'}; retry the job to "
                                             "run it again", finished_at=datetime.now(UTC))
            return self.catalog.job(job_id)
        if status == "done":
            if job.kind == "train" and not self.runner.checkpoint_path(job_id).exists():
                raise JobError(f"job {job_id}: upload the checkpoint before reporting it done")
            if job.kind != "train":
                if output is None:
                    raise JobError(f"job {job_id}: a finished {job.kind} job sends its output")
                paths.stdout.write_text(json.dumps(output))
        return self.runner.conclude(job, cancelled=status == "cancelled",
                                    error=(error or "the worker reported a failure")
                                    if status == "failed" else None)

    def retry(self, job_id: str) -> Job:
        job = self.catalog.job(job_id)
        if job.status not in FINAL or job.status == "done":
            raise JobError(f"job {job_id} is {job.status}: only a job that ended badly is retried")
        return self.runner.submit(job.kind, dict(job.params), runs_on=job.runs_on)

    # -- silent workers -------------------------------------------------------------------
    def _watch_leases(self) -> None:
        while not self._stop.wait(min(1.0, self.lease_s / 4)):
            try:
                self.expire(datetime.now(UTC))
            except Exception:  # a catalog hiccup: the next round tries again
                log.exception("checking the workers' leases")

    def expire(self, now: datetime) -> list[str]:
        """Mark the jobs of workers silent for longer than the lease; their ids."""
        gone = []
        for job in self.catalog.jobs(status="running", runs_on="worker"):  # once a second: not all
            last = aware(job.heartbeat_at or job.started_at)
            if last is not None and (now - last).total_seconds() <= self.lease_s:
                continue
            status = "cancelled" if job.cancel_requested else "interrupted"
            error = (f"worker {job.worker} stopped answering ({self.lease_s:g} s without a report); "
                     "retry the job to run it again")
            self.runner.checkpoint_path(job.id).with_suffix(".upload").unlink(missing_ok=True)
            if self.catalog.update_job_if(job.id, "running", status=status, error=error,
                                          finished_at=now):
                log.warning("job %s: %s", job.id, error)
                gone.append(job.id)
        return gone
