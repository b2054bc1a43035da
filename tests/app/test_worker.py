"""`smil worker` against a real server on loopback, each its own process: a queued
training runs on the worker with live curves, its checkpoint comes back listed and
deployable, an evaluation reads that checkpoint there, a cancel from the API reaches the
worker, and a worker killed mid-job leaves its job interrupted (and retryable), nothing
half-listed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from tests.app.conftest import TOKEN, start_server
from tests.app.test_jobs import follow, wait_status
from tests.storage.helpers import TASKS, record

LEASE_S = 5.0
LONG = {"kind": "train", "variant": "smil", "preset": "cpu-quick", "epochs": 1000, "seed": 3}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    live, server, thread = start_server(tmp_path_factory.mktemp("workers"), jobs_run_on="worker",
                                        worker_lease_s=LEASE_S)
    live.episodes = [record(live.state.data, n=30, task=t) for t in TASKS for _ in range(2)]
    yield live
    server.should_exit = True
    thread.join(timeout=20)


def start_worker(server, folder, name="gpu-box") -> subprocess.Popen:
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "worker.log", "ab") as log:  # read it when a test here fails
        return subprocess.Popen([sys.executable, "-m", "app.cli", "worker", "--server", server.url,
                                 "--token", TOKEN, "--data", str(folder), "--name", name,
                                 "--poll", "0.2"],
                                stdout=log, stderr=log, start_new_session=True)


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def worker(server, tmp_path_factory):
    folder = tmp_path_factory.mktemp("worker")
    proc = start_worker(server, folder)
    proc.folder = folder
    yield proc
    stop(proc)


def test_a_queued_training_runs_on_the_worker_and_its_checkpoint_is_listed_and_deployable(server, worker):
    with server.client() as c:
        job = c.post("/api/jobs", json={"kind": "train", "variant": "smil", "preset": "cpu-quick",
                                        "epochs": 2, "max_steps": 12, "seed": 1}).json()
        assert job["runs_on"] == "worker" and job["status"] == "queued"
        events, end = follow(server, job["id"])
        assert end["status"] == "done", end
        assert end["worker"] == "gpu-box" and end["pid"] is None  # no process of the server's
        steps = [e for e in events if e["type"] == "step"]
        done = [e for e in events if e["type"] == "done"]  # the live curve, streamed from the worker
        assert steps and done and done[0]["val_loss"] > 0
        ckpt = end["result"]["checkpoint_id"]
        assert ckpt == job["id"] and ckpt in [x["id"] for x in c.get("/api/checkpoints").json()]
        assert (server.state.data.root / "checkpoints" / f"{ckpt}.safetensors").is_file()
        assert "training view" in c.get(f"/api/jobs/{job['id']}/log").text  # the worker's log
        r = c.post("/api/deploy", json={"checkpoint_id": ckpt})
        assert r.status_code == 200 and r.json()["policy"]["checkpoint_id"] == ckpt
        c.post("/api/mode", json={"mode": "manual"})
        # a DART estimate of it on the worker: it fetches the checkpoint it lacks (an evaluation
        # goes the same way, with its table as the output; test_jobs drives one on this machine)
        est = c.post("/api/dart/estimate", json={"checkpoint_id": ckpt}).json()
        assert est["runs_on"] == "worker"
        _, done = follow(server, est["id"])
        assert done["status"] == "done" and done["worker"] == "gpu-box", done
        assert done["result"]["next_iteration"] == 1 and done["result"]["samples"] > 0
        applied = c.post("/api/dart/apply", json={"job_id": est["id"]})
        assert applied.status_code == 200 and applied.json()["sigma"] == done["result"]["sigma_alpha"]
        c.put("/api/dart", json={"enabled": False})


def test_a_local_job_still_runs_here_beside_the_workers(server, worker):
    with server.client() as c:
        job = c.post("/api/jobs", json={"kind": "train", "runs_on": "local", "max_steps": 3,
                                        "epochs": 1}).json()
        _, end = follow(server, job["id"])
        assert end["status"] == "done" and end["runs_on"] == "local" and end["worker"] is None
        assert end["pid"] is not None


def test_the_page_shows_where_each_job_runs_and_queues_for_workers_by_default(browser, server, worker):
    from storage.models import Job
    from tests.app.conftest import open_page

    # one job of each place (the module's other tests add theirs): this server's, a
    # worker's, and one another server sharing this catalog ran on its own machine
    catalog = server.state.data.catalog
    catalog.put(Job(id="train-here", kind="train", status="done", runs_on="local",
                    server=server.state.jobs.server))
    catalog.put(Job(id="train-on-gpu", kind="train", status="done", runs_on="worker", worker="gpu-box"))
    catalog.put(Job(id="train-elsewhere", kind="train", status="done", runs_on="local",
                    server="lab-b:8001"))
    for page in open_page(browser, server, "train"):
        page.wait_for_function("document.getElementById('t-runs-on').value === 'worker'")
        page.wait_for_function("document.querySelectorAll('#jobs-table td.runs-on').length >= 3")
        where = page.locator("#jobs-table td.runs-on").all_inner_texts()
        assert "worker gpu-box" in where and "this machine" in where and "server lab-b:8001" in where


def test_a_cancel_from_the_api_reaches_the_worker(server, worker):
    with server.client() as c:
        job = c.post("/api/jobs", json=LONG).json()
        wait_status(server, job["id"], ("running",))
        wait_steps(c, job["id"])
        assert c.delete(f"/api/jobs/{job['id']}").json()["cancel_requested"] is True
        end = wait_status(server, job["id"], ("cancelled",), timeout=60)
        assert end["checkpoint_id"] is None
        # the worker's own copy of the job was stopped, not left training
        from storage.catalog import Catalog

        mirror = Catalog(f"sqlite:///{worker.folder / 'smil.db'}")
        deadline = time.monotonic() + 20
        while mirror.jobs()[-1].status != "cancelled" and time.monotonic() < deadline:
            time.sleep(0.2)
        assert mirror.jobs()[-1].status == "cancelled"


def test_a_worker_killed_mid_job_leaves_it_interrupted_and_retryable(server, worker, tmp_path):
    stop(worker)  # the doomed worker is the only one to claim the job
    folder = tmp_path / "doomed"
    proc = start_worker(server, folder, name="doomed")
    try:
        with server.client() as c:
            job = c.post("/api/jobs", json=LONG).json()
            wait_status(server, job["id"], ("running",))
            wait_steps(c, job["id"])
            listed = len(c.get("/api/checkpoints").json())
            os.kill(proc.pid, signal.SIGKILL)  # the worker only; its training goes on, orphaned
            end = wait_status(server, job["id"], ("interrupted",), timeout=LEASE_S + 20)
            assert "doomed stopped answering" in end["error"] and end["checkpoint_id"] is None
            assert len(c.get("/api/checkpoints").json()) == listed  # nothing half-listed
            assert not list((server.state.data.root / "checkpoints").glob("*.upload"))
            r = c.post(f"/api/jobs/{job['id']}/retry")
            assert r.status_code == 200 and r.json()["status"] == "queued"
            assert r.json()["params"] == end["params"] and r.json()["id"] != job["id"]
            assert c.post(f"/api/jobs/{job['id']}/retry").status_code == 200  # as often as asked
            for j in c.get("/api/jobs").json():
                if j["status"] == "queued":
                    assert c.delete(f"/api/jobs/{j['id']}").json()["status"] == "cancelled"
        # its training does not go on without it: it stops itself (app/parent_watch.py)
        from storage.catalog import Catalog

        orphan = Catalog(f"sqlite:///{folder / 'smil.db'}").jobs()[-1].pid
        assert orphan is not None
        deadline = time.monotonic() + 30
        while _alive(orphan) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _alive(orphan)
    finally:
        stop(proc)


def test_a_worker_stopped_on_purpose_hands_its_job_back_at_once(server, worker, tmp_path):
    stop(worker)
    proc = start_worker(server, tmp_path / "leaving", name="leaving")
    try:
        with server.client() as c:
            job = c.post("/api/jobs", json=LONG).json()
            wait_status(server, job["id"], ("running",))
            wait_steps(c, job["id"])
            os.killpg(proc.pid, signal.SIGTERM)  # docker stop, systemd: not a crash
            assert proc.wait(timeout=60) == 0
            end = c.get(f"/api/jobs/{job['id']}").json()
            assert end["status"] == "interrupted" and "leaving was stopped" in end["error"]
        from storage.catalog import Catalog

        local = Catalog(f"sqlite:///{tmp_path / 'leaving' / 'smil.db'}").jobs()[-1]
        assert local.status == "cancelled" and not _alive(local.pid)  # nothing left training
    finally:
        stop(proc)


def test_a_report_from_a_worker_that_does_not_hold_the_job_is_refused(server):
    with server.client() as c:
        r = c.post("/api/workers/report", json={"job_id": "train-nope", "worker": "x"})
        assert r.status_code == 404
        done = [j for j in c.get("/api/jobs").json() if j["status"] == "done"][0]
        r = c.post("/api/workers/report", json={"job_id": done["id"], "worker": "x"})
        assert r.status_code == 409 and "not running on worker" in r.json()["detail"]
        r = c.post("/api/workers/finish", json={"job_id": done["id"], "worker": "x", "status": "done"})
        assert r.status_code == 409
        r = c.put("/api/workers/checkpoint", params={"job_id": done["id"], "worker": "x"}, content=b"x")
        assert r.status_code == 409
        assert c.post("/api/workers/claim", json={"worker": "x", "kinds": ["nope"]}).status_code == 422
        assert c.post(f"/api/jobs/{done['id']}/retry").status_code == 409  # it ended well


def wait_steps(c, job_id, timeout=120):
    """Until the job's training has started on the worker (it is past fetching)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with c.stream("GET", f"/api/jobs/{job_id}/events", timeout=timeout) as r:
            for line in r.iter_lines():
                if line.startswith("data: ") and '"type": "start"' in line:
                    return
                if line.startswith("event: end"):
                    raise AssertionError(f"job {job_id} ended before it started training")
    raise AssertionError(f"job {job_id} did not start training in {timeout} s")


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False
