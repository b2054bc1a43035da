"""What the server relies on when several processes share one catalog (a lab's robots and
GPU workers on one PostgreSQL): two writers lose nothing, and a queued job is claimed by
exactly one worker. Run on both databases, with real processes."""

from __future__ import annotations

import multiprocessing as mp
from pathlib import Path

from storage.catalog import Catalog
from storage.datadir import DataDir
from storage.models import Job
from tests.storage.helpers import record

WORKERS = 4
JOBS = 24


def _claim_all(url: str, name: str, out) -> None:
    catalog = Catalog(url)
    mine = []
    while (job := catalog.claim_job(name, ("train", "eval"))) is not None:
        mine.append(job.id)
    out.put((name, mine))


def test_each_queued_job_is_claimed_by_exactly_one_of_several_workers(catalog_url):
    catalog = Catalog(catalog_url)
    for i in range(JOBS):
        catalog.put(Job(id=f"job-{i:03d}", kind="train" if i % 3 else "eval", runs_on="worker"))
    catalog.put(Job(id="local-1", kind="train"))  # the server's own runner keeps this one
    catalog.put(Job(id="dart-1", kind="dart_estimate", runs_on="worker"))  # a kind not asked for
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    procs = [ctx.Process(target=_claim_all, args=(catalog_url, f"w{k}", out)) for k in range(WORKERS)]
    for p in procs:
        p.start()
    results = dict(out.get(timeout=120) for _ in procs)
    for p in procs:
        p.join(timeout=30)
        assert p.exitcode == 0
    claimed = [j for ids in results.values() for j in ids]
    assert sorted(claimed) == sorted(f"job-{i:03d}" for i in range(JOBS))  # each once, none lost
    for name, ids in results.items():
        for job_id in ids:
            job = catalog.job(job_id)
            assert (job.status, job.worker) == ("running", name)
            assert job.started_at is not None and job.heartbeat_at is not None
    assert catalog.job("local-1").status == "queued" and catalog.job("dart-1").status == "queued"


def test_a_late_report_cannot_overwrite_what_was_decided_meanwhile(catalog_url):
    catalog = Catalog(catalog_url)
    catalog.put(Job(id="j", kind="train", runs_on="worker"))
    catalog.claim_job("w0", ("train",))
    assert catalog.update_job_if("j", "running", status="interrupted", error="worker gone")
    assert not catalog.update_job_if("j", "running", status="done")  # the worker came back late
    assert catalog.job("j").status == "interrupted"


def _record_some(root: str, url: str, task: str, n: int) -> None:
    import os

    os.environ["SMIL_DATABASE_URL"] = url
    data = DataDir(Path(root))
    for _ in range(n):
        ep = record(data, n=8, task=task)
        data.catalog.put_episode(ep)  # and write the row again, as an edit would


def test_two_recording_processes_on_one_catalog_lose_no_episode(catalog_url, tmp_path):
    root = tmp_path / "data"
    DataDir(root, database=catalog_url)  # migrated once, before both start
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_record_some, args=(str(root), catalog_url, task, 10))
             for task in ("to_classroom", "to_hallway")]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
        assert p.exitcode == 0
    rows = Catalog(catalog_url).episodes()
    assert len(rows) == 20 and len({r.id for r in rows}) == 20
    assert sorted(r.task for r in rows) == ["to_classroom"] * 10 + ["to_hallway"] * 10
