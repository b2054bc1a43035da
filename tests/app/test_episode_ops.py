"""The edit operations are one object each: the API, the command line and the page all
take the same fields, and a whole request is checked before anything changes."""

from __future__ import annotations

import dataclasses
import json
from typing import Literal

import httpx

from app.cli import build_parser
from app.episode_ops import OPERATIONS, Delete, MarkEnvironment, Notes, Relabel, op_name
from storage.datadir import DataDir
from tests.app.conftest import TOKEN
from tests.app.test_cli_episodes import collected  # noqa: F401 - the fixture
from tests.cli import smil_here
from tests.storage.helpers import record

HEADERS = {"Authorization": f"Bearer {TOKEN}"}


def _subcommands(parser, *path):
    for name in path:
        action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
        parser = action.choices[name]
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


def test_every_operation_is_a_subcommand_with_a_flag_per_field():
    commands = _subcommands(build_parser(), "episodes")
    for op in OPERATIONS:
        sub = commands[op_name(op)]
        flags = {s for a in sub._actions for s in a.option_strings}
        fields = {f.name for f in dataclasses.fields(op) if f.name != "op"}
        assert {"--" + f.replace("_", "-") for f in fields} <= flags, op_name(op)


def test_the_openapi_document_names_every_operation(live):
    doc = httpx.get(f"{live.url}/openapi.json", headers=HEADERS).json()
    body = doc["paths"]["/api/episodes/{episode_id}"]["patch"]["requestBody"]
    ref = body["content"]["application/json"]["schema"]["$ref"].rsplit("/", 1)[-1]
    ops = doc["components"]["schemas"][ref]["properties"]["ops"]["items"]
    assert set(ops["discriminator"]["mapping"]) == {op_name(op) for op in OPERATIONS}


def test_a_list_of_operations_is_applied_in_order(live):
    ep = record(live.state.data, n=30, task="traverse_hallway")
    with httpx.Client(base_url=live.url, headers=HEADERS) as c:
        r = c.patch(f"/api/episodes/{ep.id}", json={"ops": [
            {"op": "relabel", "task": "to_classroom", "from_frame": 10},
            {"op": "mark-env", "frame": 5, "before": "classroom", "after": "classroom"},
            {"op": "notes", "text": "a second look"}, {"op": "delete"}]})
        assert r.status_code == 200, r.text
        got = r.json()
        assert got["relabels"] == [[10, "to_classroom", 2]] and got["task"] == "traverse_hallway"
        assert got["env_change"] == {"frame": 5, "before": "classroom", "after": "classroom"}
        assert got["notes"] == "a second look" and got["deleted"] and got["deleted_at"]
        series = c.get(f"/api/episodes/{ep.id}/series").json()
        assert series["task_index"] == [0] * 10 + [2] * 20
        assert set(series["environment"]) == {1}  # classroom throughout
        restored = c.patch(f"/api/episodes/{ep.id}", json={"ops": [{"op": "restore"}]}).json()
        assert not restored["deleted"] and restored["deleted_at"] is None


def test_unknown_operations_and_keys_are_refused_and_change_nothing(live):
    ep = record(live.state.data, n=20, task="to_hallway")
    with httpx.Client(base_url=live.url, headers=HEADERS) as c:
        for ops in ([{"op": "explode"}], [{"op": "notes", "text": "x", "colour": "red"}],
                    [{"op": "relabel", "task": "fly"}], [{"op": "trim", "start": -1}],
                    [{"op": "notes", "text": "kept?"}, {"op": "mark-env"}]):
            r = c.patch(f"/api/episodes/{ep.id}", json={"ops": ops})
            detail = r.json()["detail"]
            assert r.status_code == 422 and ("ops" in detail or "give either" in detail), ops
        after = c.get(f"/api/episodes/{ep.id}").json()
    assert (after["notes"], after["env_change"], after["relabels"]) == ("", None, [])


def test_operations_check_themselves_in_python_too(tmp_path):
    data = DataDir(tmp_path / "data")
    ep = record(data, n=20)
    for op in (Relabel("fly"), MarkEnvironment(), MarkEnvironment(3, clear=True), Notes("x" * 10_001)):
        try:
            data.edit(ep.id, op)
        except ValueError as e:
            assert str(e)
        else:
            raise AssertionError(f"{op} was accepted")
    assert data.edit(ep.id, Delete()).deleted


def test_the_notes_and_clear_subcommands(collected):  # noqa: F811 - the fixture
    d = str(collected)
    eid = json.loads(smil_here("episodes", "list", "--data", d, "--json").stdout)[0]["id"]
    shown = json.loads(smil_here("episodes", "notes", eid, "--text", "wheel slipped", "--data", d,
                            "--json").stdout)
    assert shown["notes"] == "wheel slipped"
    smil_here("episodes", "mark-env", eid, "--frame", "3", "--data", d)
    shown = json.loads(smil_here("episodes", "mark-env", eid, "--clear", "--data", d, "--json").stdout)
    assert shown["env_change"] is None
    p = smil_here("episodes", "mark-env", eid, "--data", d, check=False)
    assert p.returncode == 2 and "give either" in p.stderr


@dataclasses.dataclass(frozen=True)
class Star:
    """a test-only operation: star the episode (in its notes)"""

    stars: int = dataclasses.field(default=1, metadata={"help": "how many"})
    op: Literal["star"] = dataclasses.field(default="star", kw_only=True)

    def apply(self, _ep, edits) -> None:
        edits.notes = "*" * self.stars


def test_a_new_operation_is_one_class_and_one_entry(monkeypatch, tmp_path, capsys):
    """What CONTRIBUTING.md says: the class and its OPERATIONS entry make the subcommand."""
    from app import cli
    from app.commands import episodes_cmd

    data = DataDir(tmp_path / "data")
    ep = record(data, n=5)
    monkeypatch.setattr(episodes_cmd, "OPERATIONS", (*OPERATIONS, Star))
    assert cli.main(["episodes", "star", ep.id, "--stars", "3", "--data", str(data.root),
                     "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["notes"] == "***"
