"""Jobs as their own processes (train, eval, DART estimate), checkpoint uploads and their
checks, deployment and rollback: through a real server on loopback."""

from __future__ import annotations

import json
import os
import pickle
import time

import pytest

from tests.app.conftest import server_with_episodes
from tests.storage.helpers import TASKS


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    yield from server_with_episodes(tmp_path_factory, "jobs", TASKS, per_task=2, frames=30)


def follow(live, job_id, timeout=240):
    """Read the job's event stream to its end: (events, the job as it ended)."""
    events, end = [], None
    with live.client() as c, c.stream("GET", f"/api/jobs/{job_id}/events",
                                      timeout=timeout) as r:
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
        kind = "message"
        for line in r.iter_lines():
            if line.startswith("event: "):
                kind = line[7:]
            elif line.startswith("data: "):
                payload = json.loads(line[6:])
                if kind == "end":
                    end = payload
                    break
                events.append(payload)
                kind = "message"
    return events, end


def wait_status(live, job_id, statuses, timeout=60):
    deadline = time.monotonic() + timeout
    with live.client() as c:
        while time.monotonic() < deadline:
            job = c.get(f"/api/jobs/{job_id}").json()
            if job["status"] in statuses:
                return job
            time.sleep(0.2)
    raise AssertionError(f"job {job_id} still {job['status']}")


@pytest.fixture(scope="module")
def trained(server):
    """One finished cpu-quick training job and its checkpoint id."""
    with server.client() as c:
        r = c.post("/api/jobs", json={"kind": "train", "variant": "smil", "preset": "cpu-quick",
                                      "epochs": 2, "max_steps": 12, "seed": 1})
        assert r.status_code == 200, r.text
        job = r.json()
    assert job["status"] in ("queued", "running")
    events, end = follow(server, job["id"])
    return events, end


def test_a_training_job_streams_its_curves_and_lists_its_checkpoint(server, trained):
    events, end = trained
    assert end["status"] == "done", end
    kinds = [e["type"] for e in events]
    assert kinds[0] == "start" and kinds[-1] == "done"
    assert [e["epoch"] for e in events if e["type"] == "epoch"] == [1, 2]
    assert kinds.count("step") >= 2 and all(e["train_loss"] > 0 for e in events if e["type"] == "step")
    assert "val_loss" in events[-1] and "env_accuracy" in events[-1]
    with server.client() as c:
        ckpts = c.get("/api/checkpoints").json()
        assert end["checkpoint_id"] in [k["id"] for k in ckpts]
        listed = next(k for k in ckpts if k["id"] == end["checkpoint_id"])
        assert listed["variant"] == "smil" and listed["source"] == "trained"
        assert listed["metrics"]["steps"] == events[-1]["steps"] == kinds.count("step")
        log = c.get(f"/api/jobs/{end['id']}/log").text
        assert "training view" in log and "wrote" in log
        # which server ran it: host:data folder unless `smil serve --name` says
        assert end["server"] == c.get("/api/meta").json()["server"] == server.state.jobs.server
        assert end["server"].endswith(f":{server.state.data.root.resolve()}")


def test_an_ensemble_job_draws_one_curve_and_lists_one_checkpoint(server):
    with server.client() as c:
        r = c.post("/api/jobs", json={"kind": "train", "epochs": 1, "max_steps": 4, "members": 2})
        assert r.status_code == 200, r.text
    events, end = follow(server, r.json()["id"])
    assert end["status"] == "done", end
    steps = [e["step"] for e in events if e["type"] == "step"]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)  # on from member 0's
    assert {e["member"] for e in events if e["type"] == "step"} == {0, 1}
    assert [e["type"] for e in events].count("done") == 1 and events[-1]["type"] == "done"
    with server.client() as c:
        listed = next(k for k in c.get("/api/checkpoints").json() if k["id"] == end["checkpoint_id"])
    assert listed["metrics"]["members"] == 2
    assert listed["metrics"]["steps"] == events[-1]["steps"] == steps[-1]  # both members'
    assert len(listed["metrics"]["member_val_losses"]) == 2


def test_the_training_process_is_not_the_server_and_runs_niced(server):
    with server.client() as c:
        job = c.post("/api/jobs", json={"kind": "train", "epochs": 50}).json()
        job = wait_status(server, job["id"], ("running",))
        assert job["pid"] and job["pid"] != os.getpid()
        assert os.getpriority(os.PRIO_PROCESS, job["pid"]) >= 10
        assert server.status()["jobs"] == [job["id"]]
        cancelled = c.delete(f"/api/jobs/{job['id']}").json()
        assert cancelled["id"] == job["id"]
        done = wait_status(server, job["id"], ("cancelled", "failed", "done"))
        assert done["status"] == "cancelled"
        assert done["id"] not in [k["id"] for k in c.get("/api/checkpoints").json()]
        again = c.delete(f"/api/jobs/{job['id']}")
        assert again.status_code == 409 and "already ended" in again.json()["detail"]


@pytest.mark.parametrize("body,code,words", [
    ({"kind": "paint"}, 422, "unknown job kind"),
    ({"kind": "train", "variant": "bigger"}, 422, "unknown variant"),
    ({"kind": "train", "epochs": 0}, 422, "epochs"),
    ({"kind": "train", "tasks": ["fly"]}, 422, "unknown task"),
    ({"kind": "train", "learning_rate": 3}, 422, "learning_rate"),
    ({"kind": "train", "members": 0}, 422, "members"),
    ({"kind": "train", "members": 2, "nproc": 2}, 422, "members > 1 needs nproc 1"),
    ({"kind": "train", "backbone": "tiny"}, 422, "unknown backbone 'tiny'; expected one of compact, lite"),
    ({"kind": "train", "input_size": [4, 4]}, 422, "input size must be"),
    ({"kind": "train", "tasks": []}, 422, "tasks names no task"),
    ({"kind": "train", "flip_tasks": ["to_hallway", "fly"]}, 422, "flip_tasks: unknown task fly"),
    ({"kind": "train", "steer_weight": 1000}, 422, "steer_weight must be in (0, 100.0], got 1000.0"),
    ({"kind": "train", "steer_weight": 0}, 422, "steer_weight"),
    ({"kind": "train", "ema": 1.0}, 422, "ema"),
    ({"kind": "eval", "checkpoint_id": "nope"}, 404, "no checkpoint 'nope'"),
])
def test_bad_job_requests_get_clear_errors(server, body, code, words):
    with server.client() as c:
        r = c.post("/api/jobs", json=body)
    assert r.status_code == code and words in r.json()["detail"], r.text


def test_deploy_drives_autonomously_and_rolls_back(server, trained):
    _, end = trained
    first = end["checkpoint_id"]
    with server.client() as c:
        c.post("/api/robot/reset", json={"task": "traverse_hallway"})
        r = c.post("/api/deploy/rollback")
        assert r.status_code == 409 and "no previous policy" in r.json()["detail"]
        r = c.post("/api/deploy", json={"checkpoint_id": first})
        assert r.status_code == 200, r.text
        assert r.json()["mode"] == "autonomous" and r.json()["policy"]["checkpoint_id"] == first
        before = server.status()["robot"]["pose"]
        time.sleep(1.5)
        status = server.status()
        assert status["mode"] == "autonomous" and status["policy"]["checkpoint_id"] == first
        after = status["robot"]["pose"]
        assert abs(after[0] - before[0]) + abs(after[1] - before[1]) + abs(after[2] - before[2]) > 1e-3
        assert status["policy"]["inference_ms"] > 0
        c.post("/api/task", json={"task": "to_classroom"})  # task buttons pick the sub-policy
        assert server.status()["mode"] == "autonomous"
        # an uploaded copy deployed on top, then one click back to the first
        blob = (server.state.data.root / c.get("/api/checkpoints").json()[0]["path"]).read_bytes()
        up = c.post("/api/checkpoints?name=copy", content=blob).json()
        c.post("/api/deploy", json={"checkpoint_id": up["id"]})
        policy = server.status()["policy"]
        assert (policy["checkpoint_id"], policy["previous_id"]) == (up["id"], first)
        back = c.post("/api/deploy/rollback").json()
        assert back["policy"]["checkpoint_id"] == first and back["policy"]["previous_id"] == up["id"]
        deployed = [k["id"] for k in c.get("/api/checkpoints").json() if k["deployed"]]
        assert deployed == [first]
        c.post("/api/mode", json={"mode": "manual"})


class _Evil:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_uploads_are_checked_before_they_are_listed(server, tmp_path, monkeypatch):
    import torch

    import trainer.checkpoint

    marker = tmp_path / "code-ran"
    torch_file = tmp_path / "torch.pt"
    torch.save({"w": torch.zeros(3)}, torch_file)
    cases = {
        "pickle": (pickle.dumps(_Evil(marker)), 422, "not a SMIL checkpoint"),
        "torch-save": (torch_file.read_bytes(), 422, "not a SMIL checkpoint"),
        "text": (b"hello, I am a checkpoint", 422, "not a SMIL checkpoint"),
        "empty": (b"", 422, "empty upload"),
    }
    with server.client() as c:
        listed = len(c.get("/api/checkpoints").json())
        for name, (blob, code, words) in cases.items():
            r = c.post(f"/api/checkpoints?name={name}", content=blob)
            assert r.status_code == code and words in r.json()["detail"], (name, r.text)
        monkeypatch.setattr(trainer.checkpoint, "MAX_BYTES", 1000)
        r = c.post("/api/checkpoints?name=big", content=b"x" * 5000)
        assert r.status_code == 413 and "larger than" in r.json()["detail"]
        assert len(c.get("/api/checkpoints").json()) == listed
    assert not marker.exists()  # the pickle's code never ran
    leftovers = [p.name for p in (server.state.data.root / "checkpoints").iterdir()
                 if p.suffix in (".upload",) or "pickle" in p.name or "text" in p.name]
    assert leftovers == []


def test_an_eval_job_reports_the_success_table(server, trained, put_generated_floor_3):
    _, end = trained
    put_generated_floor_3(server.state.data.root)  # the job finds it by its name
    with server.client() as c:
        job = c.post("/api/jobs", json={"kind": "eval", "checkpoint_id": end["checkpoint_id"],
                                        "map": "floor1, generated:3", "trials": 1}).json()
    events, done = follow(server, job["id"])
    assert done["status"] == "done", done
    trials = [e for e in events if e["type"] == "trial"]  # progress: one event per trial
    assert [e["done"] for e in trials] == list(range(1, 9)) and {e["total"] for e in trials} == {8}
    assert {e["floor"] for e in trials} == {"floor1", "generated:3"}
    table = done["result"]["tasks"]  # pooled over the floors
    assert set(table) == set(TASKS)
    floors = done["result"]["floors"]
    for task, row in table.items():  # pooled: one trial per floor, so the mean of the floors
        assert row["trials"] == 2
        assert row["success_rate"] == pytest.approx(sum(floors[f][task]["success_rate"] for f in floors) / 2,
                                                     abs=1e-3)
    assert all(row["ci95"][0] <= row["success_rate"] <= row["ci95"][1] for row in table.values())
    assert done["result"]["map"] == "floor1,generated:3"
    assert list(done["result"]["floors"]) == ["floor1", "generated:3"]


def test_dart_estimate_is_a_job_shown_before_it_is_applied(server, trained):
    _, end = trained
    with server.client() as c:
        before = c.get("/api/dart").json()
        job = c.post("/api/dart/estimate", json={"checkpoint_id": end["checkpoint_id"]}).json()
        _, done = follow(server, job["id"])
        assert done["status"] == "done", done
        est = done["result"]
        assert est["next_iteration"] == 1 and est["alpha"] == before["alpha"]
        assert est["trace_alpha"] == pytest.approx(est["alpha"] / est["horizon"], rel=1e-3)
        assert c.get("/api/dart").json()["history"] == before["history"]  # not applied yet
        applied = c.post("/api/dart/apply", json={"job_id": job["id"]}).json()
        assert applied["iteration"] == 1 and applied["enabled"] is True
        assert applied["sigma"] == est["sigma_alpha"]
        assert [h["iteration"] for h in applied["history"]] == [0, 1]
        again = c.post("/api/dart/apply", json={"job_id": job["id"]})
        assert again.status_code == 409
        c.put("/api/dart", json={"enabled": False})


def test_a_restarted_server_marks_orphaned_jobs_interrupted_and_stops_them(tmp_path):
    import subprocess
    import sys

    from app.jobs import JOB_ENV, JobRunner
    from storage.datadir import DataDir
    from storage.models import Job

    data = DataDir(tmp_path / "data")
    orphan = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                              start_new_session=True, env=os.environ | {JOB_ENV: "train-x"})
    stranger = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                                start_new_session=True)
    try:
        data.catalog.put(Job(id="train-x", kind="train", status="running", pid=orphan.pid))
        data.catalog.put(Job(id="train-y", kind="train", status="running", pid=stranger.pid))
        data.catalog.put(Job(id="eval-z", kind="eval", status="queued"))
        JobRunner(data)  # what a server does when it starts
        assert orphan.wait(timeout=10) != 0  # its own orphan is stopped
        assert stranger.poll() is None  # a process that merely reuses a pid is left alone
        assert {j.id: j.status for j in data.catalog.jobs()} == {
            "train-x": "interrupted", "train-y": "interrupted", "eval-z": "interrupted"}
    finally:
        orphan.kill()
        stranger.kill()


def test_servers_sharing_a_catalog_interrupt_only_their_own_leftovers(tmp_path, catalog_url):
    """Two servers on one catalog (PostgreSQL in a lab, and SQLite): one starting leaves the
    other's running and queued jobs alone and will not cancel them; the owner's restart
    interrupts them."""
    import subprocess
    import sys

    from app.jobs import JOB_ENV, JobError, JobRunner
    from storage.datadir import DataDir
    from storage.models import Job

    lab_a = DataDir(tmp_path / "a", database=catalog_url)
    lab_b = DataDir(tmp_path / "b", database=catalog_url)
    busy = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                            start_new_session=True, env=os.environ | {JOB_ENV: "train-a"})
    try:
        lab_a.catalog.put(Job(id="train-a", kind="train", status="running", pid=busy.pid,
                              server="lab-a:8000"))
        lab_a.catalog.put(Job(id="eval-a", kind="eval", status="queued", server="lab-a:8000"))
        b = JobRunner(lab_b, server="lab-b:8000")  # b starts while a's job runs
        assert busy.poll() is None
        assert {j.id: j.status for j in lab_b.catalog.jobs()} == {"train-a": "running",
                                                                  "eval-a": "queued"}
        with pytest.raises(JobError, match="runs on server lab-a:8000"):
            b.cancel("train-a")
        JobRunner(lab_a, server="lab-a:8000")  # a restarts: its leftovers are its own
        assert busy.wait(timeout=10) != 0
        assert {j.id: j.status for j in lab_b.catalog.jobs()} == {"train-a": "interrupted",
                                                                  "eval-a": "interrupted"}
    finally:
        busy.kill()


@pytest.mark.parametrize(("val_loss", "words"), [(0.5, "cannot deploy broken"),
                                                 (float("nan"), "diverged")])
def test_a_train_and_deploy_that_cannot_deploy_says_so_on_the_job(server, val_loss, words):
    from app.deploy import deploy_after_training
    from storage.models import Checkpoint, Job

    state = server.state
    (state.data.root / "checkpoints" / "broken.safetensors").write_bytes(b"not a checkpoint")
    state.data.catalog.put(Checkpoint(id="broken", path="checkpoints/broken.safetensors",
                                      variant="smil", preset="cpu-quick"))
    job = Job(id=f"train-broken-{val_loss}", kind="train", params={"deploy": True},
                      checkpoint_id="broken", status="done", result={"metrics": {"val_loss": val_loss}})
    driving = (server.status()["policy"] or {}).get("checkpoint_id")
    deploy_after_training(state.data.catalog, state.data.root, state.loop, job)
    assert job.result["deployed"] is False and words in job.result["deploy_error"]
    assert (server.status()["policy"] or {}).get("checkpoint_id") == driving  # unchanged


def _crafted_checkpoint(tmp_path, **config_changes) -> bytes:
    """A real checkpoint of a small model whose header's config says something else."""
    from safetensors import safe_open
    from safetensors.torch import load_file, save_file

    from trainer.checkpoint import save_checkpoint
    from trainer.config import make_config
    from trainer.models import build_model

    good = save_checkpoint(tmp_path / "good.safetensors",
                           build_model(make_config(input_size=(32, 24))), {}, "")
    with safe_open(str(good), framework="pt") as f:
        meta = f.metadata()
    meta["config"] = json.dumps(json.loads(meta["config"]) | config_changes)
    out = tmp_path / "crafted.safetensors"
    save_file(load_file(str(good)), str(out), metadata=meta)
    return out.read_bytes()


def test_an_uploaded_checkpoints_config_cannot_make_the_server_open_or_allocate(server, tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)  # opening it for reading would park the checking thread for ever
    with server.client() as c:
        r = c.post("/api/checkpoints?name=fifo",
                   content=_crafted_checkpoint(tmp_path, backbone="resnet18", pretrained=str(fifo)))
        assert r.status_code == 422 and "do not fit" in r.json()["detail"]  # and it returned
        r = c.post("/api/checkpoints?name=huge", content=_crafted_checkpoint(tmp_path, hidden=10**7))
        assert r.status_code == 422 and "do not fit" in r.json()["detail"]
        r = c.post("/api/checkpoints?name=points",
                   content=_crafted_checkpoint(tmp_path, pretrained=str(fifo)))
        assert r.status_code == 200, r.text  # its own weights: `pretrained` is never read
    names = [p.name for p in (server.state.data.root / "checkpoints").iterdir()]
    assert not [n for n in names if n.startswith(("fifo", "huge")) or n.endswith(".upload")]


def test_an_upload_that_fails_in_any_way_leaves_no_file(server, tmp_path, monkeypatch):
    def broken(*_a, **_k):
        raise RuntimeError("the checker broke")

    monkeypatch.setattr(server.state.jobs, "register_checkpoint", broken)
    with server.client() as c:
        r = c.post("/api/checkpoints?name=failing", content=_crafted_checkpoint(tmp_path))
        assert r.status_code == 422 and "cannot check" in r.json()["detail"]
        assert c.get("/api/health").status_code == 200
    assert not [p for p in (server.state.data.root / "checkpoints").iterdir()
                if p.name.startswith("failing")]


@pytest.mark.parametrize("name", ["/etc/passwd", "../../etc/passwd", "maps/../x", "/dev/zero",
                                  "nowhere"])
def test_an_eval_job_takes_map_names_never_paths(server, trained, name):
    _, end = trained
    with server.client() as c:
        r = c.post("/api/jobs", json={"kind": "eval", "checkpoint_id": end["checkpoint_id"],
                                      "map": name, "trials": 1})
        assert r.status_code == 422, r.text
        assert "root:" not in r.text and len(r.text) < 2000  # nothing of any file comes back
        if name == "nowhere":
            assert "floor1" in r.json()["detail"] and "maps" in r.json()["detail"]


def test_an_eval_job_can_use_a_map_the_user_put_in_the_data_folder(server, trained):
    import shutil

    from sim.mapfile import MAPS_DIR

    _, end = trained
    maps = server.state.data.root / "maps"
    maps.mkdir(exist_ok=True)
    shutil.copy(MAPS_DIR / "floor1.json", maps / "my-floor.json")
    with server.client() as c:
        r = c.post("/api/jobs", json={"kind": "eval", "checkpoint_id": end["checkpoint_id"],
                                      "map": "my-floor", "trials": 1})
        assert r.status_code == 200, r.text
        c.delete(f"/api/jobs/{r.json()['id']}")
    argv = json.loads((server.state.data.root / "jobs" / r.json()["id"] / "argv.json").read_text())
    assert argv[argv.index("--floors") + 1] == str(maps / "my-floor.json")


@pytest.mark.parametrize("spec, says", [("generated:5-2", "A <= B"),
                                        ("generated:0-50", "at most 20"),
                                        ("floor1,/etc/passwd", "pattern"),
                                        ("floor1,,", "pattern")])
def test_an_eval_job_on_several_floors_refuses_a_bad_spec(server, trained, spec, says):
    _, end = trained
    with server.client() as c:
        r = c.post("/api/jobs", json={"kind": "eval", "checkpoint_id": end["checkpoint_id"],
                                      "map": spec, "trials": 1})
    assert r.status_code == 422 and says in r.json()["detail"], r.text


def test_training_selects_by_floor_as_by_task(server):
    with server.client() as c:
        floors = c.get("/api/training/floors").json()
        assert floors == [{"name": "floor3", "episodes": len(server.episodes)}]
        assert c.get("/api/training/selection?maps=floor1").json()["episodes"] == 0
        assert c.get("/api/training/selection?maps=floor3,floor1").json()["episodes"] == len(server.episodes)
        assert c.get("/api/episodes?map=floor1").json() == []
        assert c.post("/api/jobs", json={"kind": "train", "maps": ["../etc"]}).status_code == 422
        job = c.post("/api/jobs", json={"kind": "train", "maps": ["floor3"], "epochs": 1}).json()
        c.delete(f"/api/jobs/{job['id']}")
    argv = json.loads((server.state.data.root / "jobs" / job["id"] / "argv.json").read_text())
    assert argv[argv.index("--maps") + 1] == "floor3"


def test_real_answers_validate_against_the_servers_own_openapi_document(server, trained):
    """/openapi.json describes what the routes answer: the responses of a server that has
    trained, evaluated and estimated (the tests above) validate against it, and each of
    these routes documents a response schema rather than "anything"."""
    import schemathesis
    from schemathesis.core.transport import Response

    with server.client() as c:
        doc = c.get("/openapi.json").json()
        schema = schemathesis.openapi.from_dict(doc)
        episode = c.get("/api/episodes").json()[0]["id"]
        checked = set()
        for path, concrete in [("/api/status", None), ("/api/meta", None), ("/api/jobs", None),
                               ("/api/checkpoints", None), ("/api/dart", None),
                               ("/api/episodes", None),
                               ("/api/episodes/{episode_id}", f"/api/episodes/{episode}"),
                               ("/api/jobs/{job_id}", f"/api/jobs/{trained[1]['id']}")]:
            documented = doc["paths"][path]["get"]["responses"]["200"]["content"]["application/json"]
            assert documented["schema"], f"{path} documents no response schema"
            r = c.get(concrete or path)
            assert r.status_code == 200, (path, r.text)
            schema[path]["GET"].validate_response(Response.from_any(r))
            checked.add(("GET", path))
        for path, concrete in [("/api/health", None), ("/api/estop", None), ("/api/teleop", None),
                               ("/api/training/floors", None),
                               ("/api/training/selection", "/api/training/selection?tasks=to_hallway"),
                               ("/api/episodes/{episode_id}/series",
                                f"/api/episodes/{episode}/series")]:
            r = c.get(concrete or path)
            assert r.status_code == 200, (path, r.text)
            schema[path]["GET"].validate_response(Response.from_any(r))
            checked.add(("GET", path))
        # the control routes, called as the page calls them, the robot left as it was
        mode = c.get("/api/status").json()["mode"]
        for method, path, body in [
                # tasks whose rules cannot end a recording within the test (to_classroom
                # started in a classroom would succeed at once and end it by itself)
                ("POST", "/api/task", {"task": "traverse_hallway"}),
                ("POST", "/api/mode", {"mode": "expert"}),
                ("POST", "/api/robot/reset", {"seed": 3}), ("POST", "/api/recording/start", None),
                ("POST", "/api/task", {"task": "traverse_classroom"}),  # ends one recording, starts one
                ("POST", "/api/recording/stop", None), ("POST", "/api/mode", {"mode": mode}),
                ("PUT", "/api/estop", {"engaged": True}), ("PUT", "/api/estop", {"engaged": False}),
                ("PUT", "/api/teleop", {"max_throttle": 0.5})]:
            r = c.request(method, path, json=body)
            assert r.status_code == 200, (method, path, r.text)
            schema[path][method].validate_response(Response.from_any(r))
            checked.add((method, path))
        # and no JSON route leaves its answer undescribed
        streams = {"/api/jobs/{job_id}/events", "/api/episodes/{episode_id}/frames/{index}.jpg",
                   "/api/episodes/{episode_id}/file", "/api/jobs/{job_id}/log", "/"}
        for path, methods in doc["paths"].items():
            for method, op in methods.items():
                content = op["responses"].get("200", {}).get("content", {})
                if path not in streams and "application/json" in content:
                    assert content["application/json"]["schema"], f"{method} {path}: no schema"
        kinds = {j["kind"] for j in c.get("/api/jobs").json()}
    assert {"train", "eval", "dart_estimate"} <= kinds  # a result of every kind was validated
    assert len(checked) == 21


def test_training_on_two_tasks_drives_only_those(server):
    two = ["traverse_hallway", "to_classroom"]
    with server.client() as c:
        form = c.get("/api/training/selection", params={"tasks": ",".join(two)}).json()
        assert set(form["split"]) == set(two) and form["problems"] == []
        assert all(p["train"] == 30 and p["val"] == 30 for p in form["split"].values())  # 1 + 1 each
        empty = c.get("/api/training/selection", params={"maps": "nowhere"}).json()
        assert empty["split"] == {} and "no training frames" in empty["problems"][0]
        r = c.post("/api/jobs", json={"kind": "train", "maps": ["nowhere"]})
        assert r.status_code == 422 and "nothing to train on" in r.json()["detail"]
        job = c.post("/api/jobs", json={"kind": "train", "tasks": two, "epochs": 1,
                                        "max_steps": 3}).json()
    events, end = follow(server, job["id"])
    assert end["status"] == "done", end
    assert events[0]["tasks"] == two
    with server.client() as c:
        c.post("/api/mode", json={"mode": "manual"})
        c.post("/api/task", json={"task": "to_hallway"})
        r = c.post("/api/deploy", json={"checkpoint_id": end["checkpoint_id"]})
        assert r.status_code == 409 and "not trained on to_hallway" in r.json()["detail"]
        c.post("/api/task", json={"task": "to_classroom"})
        assert c.post("/api/deploy", json={"checkpoint_id": end["checkpoint_id"]}).status_code == 200
        status = c.get("/api/status").json()
        assert status["mode"] == "autonomous" and status["policy"]["tasks"] == two
        r = c.post("/api/task", json={"task": "to_hallway"})
        assert r.status_code == 409 and "not trained on to_hallway" in r.json()["detail"]
        assert c.post("/api/task", json={"task": "traverse_hallway"}).status_code == 200
        c.post("/api/mode", json={"mode": "manual"})
        c.post("/api/task", json={"task": "to_hallway"})
        r = c.post("/api/mode", json={"mode": "autonomous"})
        assert r.status_code == 409 and "not trained on to_hallway" in r.json()["detail"]
