"""docker-compose.yml and the Dockerfile, checked as far as a machine without a Docker engine
can: the compose files against the Compose Specification's schema (Debian's docker-compose
package carries it, and its `docker-compose config` parses them too), every service's command
a real `smil` command line, the volumes and environment variables the ones the code reads,
and the image installed the way `make run` installs."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import jsonschema
import pytest
import yaml

from app.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
SCHEMA = Path("/usr/lib/python3/dist-packages/compose/config/compose_spec.json")
COMPOSE_FILES = ["docker-compose.yml", "docker-compose.gpu.yml"]
ENV = {"SMIL_TOKEN": "a-test-token", "POSTGRES_PASSWORD": "a-test-password"}


def compose() -> dict:
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def smil_args(service: dict):
    command = service["command"]
    assert command[0] == "smil", command
    return build_parser().parse_args(command[1:])


@pytest.mark.parametrize("name", COMPOSE_FILES)
def test_the_compose_files_follow_the_compose_specification(name):
    assert SCHEMA.is_file(), (f"{SCHEMA} is missing: apt-get install docker-compose "
                              "(.ci/run does) for the Compose Specification's schema")
    schema = json.loads(SCHEMA.read_text())
    jsonschema.Draft201909Validator(schema).validate(yaml.safe_load((ROOT / name).read_text()))


def test_docker_compose_parses_them_with_the_env_file_filled_in(tmp_path):
    files = [a for f in COMPOSE_FILES for a in ("-f", str(ROOT / f))]
    env = {k: v for k, v in os.environ.items() if not k.startswith(("SMIL_", "POSTGRES_"))} | ENV
    r = subprocess.run(["docker-compose", *files, "config"], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    merged = yaml.safe_load(r.stdout)
    assert set(merged["services"]) == {"app", "trainer", "db"}
    assert merged["services"]["app"]["environment"]["SMIL_DATABASE_URL"] == \
        "postgresql+psycopg://smil:a-test-password@db:5432/smil"
    # without the secrets it refuses to start, saying which is missing
    r = subprocess.run(["docker-compose", "-f", str(ROOT / "docker-compose.yml"), "config"], cwd=tmp_path,
                       env={k: v for k, v in env.items() if k != "SMIL_TOKEN"}, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode != 0 and "SMIL_TOKEN" in r.stderr


def test_each_service_runs_a_real_smil_command_on_its_own_volume():
    services = compose()["services"]
    app, trainer, db = services["app"], services["trainer"], services["db"]
    serve = smil_args(app)
    assert serve.command == "serve" and serve.host == "0.0.0.0" and serve.jobs == "worker"
    assert f"data:{serve.data}" in app["volumes"]  # the recordings and checkpoints persist
    assert app["ports"] == [f"${{SMIL_PORT:-8000}}:{serve.port}"]
    worker = smil_args(trainer)
    assert worker.command == "worker" and f"worker-data:{worker.data}" in trainer["volumes"]
    assert worker.server == f"http://app:{serve.port}"  # the app service, by its compose name
    assert "db:/var/lib/postgresql/data" in db["volumes"] and db["image"] == "postgres:16"
    assert "pg_isready" in " ".join(db["healthcheck"]["test"])
    assert app["depends_on"]["db"]["condition"] == "service_healthy"


def test_the_environment_it_sets_is_what_the_code_reads():
    read = set()
    for path in ROOT.glob("*/**/*.py"):
        if ".venv" in path.parts or "tests" in path.parts:
            continue
        read |= set(re.findall(r"os\.environ(?:\.get\(|\[)\"([A-Z_]+)\"", path.read_text()))
    services = compose()["services"]
    for name in ("app", "trainer"):
        assert set(services[name]["environment"]) <= read, (name, read)
    assert {"SMIL_TOKEN", "SMIL_DATABASE_URL"} <= read
    example = dict(line.split("=", 1) for line in (ROOT / ".env.example").read_text().splitlines()
                   if line and not line.startswith("#"))
    assert set(example) == set(ENV)  # what the compose file requires, and no more


def test_the_image_installs_as_make_run_does():
    dockerfile = (ROOT / "Dockerfile").read_text()
    makefile = (ROOT / "Makefile").read_text()
    assert re.search(r"^RUN make install\b", dockerfile, re.M)
    assert re.search(r"^install: \$\(STAMP\)$", makefile, re.M)
    assert re.search(r"^run: \$\(STAMP\)$", makefile, re.M)  # the same step before `make run`
    assert re.search(r"^ARG BASE_IMAGE=python:3\.11", dockerfile, re.M)  # CPU unless told
    cmd = json.loads(re.search(r"^CMD (\[.*\])$", dockerfile, re.M).group(1))
    assert cmd[0] == "smil" and build_parser().parse_args(cmd[1:]).command == "serve"
    assert "EXPOSE 8000" in dockerfile
    ignored = (ROOT / ".dockerignore").read_text().split()
    assert {".venv", "data", ".git"} <= set(ignored)  # the image never carries data or a venv
