"""The repository's shape, as docs/architecture.md states it: imports go one way, nothing
refers to files outside the repository, and the architecture page lists every command and
route the code has."""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("errors", "sim", "storage", "trainer", "app")
# which of our packages each package may import (itself included); `errors`, the base
# class of our errors, imports nothing and anyone may import it
ALLOWED = {"errors": {"errors"}, "sim": {"sim", "errors"}, "storage": {"storage", "errors"},
           "trainer": {"sim", "storage", "trainer", "errors"}, "app": set(PACKAGES)}


def _our_imports(path: Path) -> set[str]:
    """Top-level names of our packages that a module imports, lazily or not."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found |= {n.split(".")[0] for n in names} & set(PACKAGES)
    return found


@pytest.mark.parametrize("package", PACKAGES)
def test_imports_go_one_way(package):
    wrong = {str(p.relative_to(ROOT)): sorted(_our_imports(p) - ALLOWED[package])
             for p in (ROOT / package).rglob("*.py")}
    assert not {k: v for k, v in wrong.items() if v}, \
        f"{package} may import only {sorted(ALLOWED[package])}"


def _tracked_text_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [ROOT / f for f in out.stdout.split()
            if f.endswith((".py", ".md", ".js", ".html", ".css", ".toml", ".cfg", ".ini"))
            or f in ("Makefile", ".ci/run")]


def test_nothing_refers_outside_the_repository():
    outside = re.compile(r"\.\./shared|DESIGN\.md|METHOD-NOTES")
    hits = [str(f.relative_to(ROOT)) for f in _tracked_text_files()
            if f.name != "test_layers.py" and outside.search(f.read_text(errors="replace"))]
    assert hits == [], "docs/architecture.md is this repository's design document"


def test_every_doc_a_doc_names_exists():
    """`docs/X.md` named anywhere in the repository is a file in it."""
    named = set()
    for f in _tracked_text_files():
        if f.name != "test_layers.py":
            named |= set(re.findall(r"docs/[\w/.-]+\.md", f.read_text(errors="replace")))
    assert named and sorted(n for n in named if not (ROOT / n).exists()) == []


ROUTE = re.compile(r'@(?:app|r)\.(?:get|post|put|patch|delete|websocket)\(\s*"([^"]+)"')


def test_architecture_lists_every_route_and_command():
    page = (ROOT / "docs/architecture.md").read_text()
    sources = [ROOT / "app/server.py", *sorted((ROOT / "app/routes").glob("*.py"))]
    routes = {m for f in sources for m in ROUTE.findall(f.read_text())}
    routes -= {"/", "/openapi.json", "/docs"}  # the page and the API's own description
    assert len(routes) > 20
    missing = sorted(r for r in routes if r not in page and not _listed_as_suffix(r, page))
    assert missing == [], "add these routes to docs/architecture.md"

    from app.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    commands = set(sub.choices)
    assert {"serve", "train", "eval", "experiment"} <= commands
    assert sorted(c for c in commands if f"smil {c}" not in page) == []


def _listed_as_suffix(route: str, page: str) -> bool:
    """`/api/jobs/{job_id}/log` may be listed as `/log` on the line of `/api/jobs/{job_id}`."""
    parent, last = route.rsplit("/", 1)
    return any(parent in line and f"/{last}" in line.replace(parent, "") for line in page.splitlines())


def test_contributing_names_files_that_exist():
    page = (ROOT / "CONTRIBUTING.md").read_text()
    paths = {p for p in re.findall(r"`([\w./-]+\.(?:py|js|html|md))`", page)}
    assert len(paths) > 10
    assert sorted(p for p in paths if not (ROOT / p).exists()) == []


def test_a_new_variant_is_one_entry(monkeypatch):
    """CONTRIBUTING.md's claim: a variant is one VARIANTS entry; the command line and the
    job parameters take it from there."""
    from app.cli import build_parser
    from app.jobs import TrainParams
    from trainer import config

    monkeypatch.setitem(config.VARIANTS, "wide_dropout", {"dropout": 0.5})
    assert config.make_config("wide_dropout").dropout == 0.5
    assert TrainParams(variant="wide_dropout").variant == "wide_dropout"
    args = build_parser().parse_args(["train", "--data", "D", "--variant", "wide_dropout", "--out", "X"])
    assert args.variant == "wide_dropout"
