"""`smil episodes list|show|rebuild|export`, and one subcommand per edit operation
(`trim`, `relabel`, `mark-env`, `delete`, `restore`, `notes`), made from `app.episode_ops`."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from app.commands import repair_cmd
from app.commands.common import add_data_arg
from app.dataclass_flags import add_flags, from_flags
from app.episode_ops import OPERATIONS, op_name
from sim.tasks import TASKS
from storage.catalog import NotFound
from storage.datadir import DataDir, EditError
from storage.models import Episode
from storage.reader import EpisodeFileError

COLUMNS = ("id", "task", "mode", "dart_iteration", "frames", "duration_s", "outcome")


def register(sub) -> None:
    p = sub.add_parser("episodes", help="list and edit recorded episodes (non-destructively)")
    s = p.add_subparsers(dest="episodes_command", required=True, metavar="SUBCOMMAND")

    def cmd(name, fn, help_text, with_id=True):
        c = s.add_parser(name, help=help_text)
        if with_id:
            c.add_argument("id", help="episode id")
        add_data_arg(c)
        c.add_argument("--json", action="store_true", help="print one JSON document on stdout")
        c.set_defaults(run=_guard(fn))
        return c

    c = cmd("list", list_, "episodes, filtered", with_id=False)
    c.add_argument("--task", choices=TASKS)
    c.add_argument("--mode")
    c.add_argument("--dart-iteration", type=int)
    c.add_argument("--deleted", action="store_true", help="show deleted episodes instead")
    cmd("show", show, "one episode")
    for op in OPERATIONS:
        add_flags(cmd(op_name(op), _edit(op), op.__doc__), op, skip=("op",))
    c = s.add_parser("rebuild", help="rebuild the catalog from the files (as `smil repair`)")
    add_data_arg(c)
    c.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    c.set_defaults(run=repair_cmd.run)
    c = cmd("export", export, "write the used frames, edits applied, to a new MCAP file")
    c.add_argument("--out", type=Path, required=True)


def _guard(fn):
    """Open the data folder (salvaging unfinished files), run, print the result."""
    def run(args) -> int:
        data = DataDir(args.data)
        try:
            result = fn(data, args)
        except (NotFound, EditError, EpisodeFileError) as e:
            print(f"smil: error: {e}", file=sys.stderr)
            return 2
        _print(result, args.json)
        return 0
    return run


def _edit(op: type):
    def run(data: DataDir, a) -> Episode:
        return data.edit(a.id, from_flags(op, a, skip=("op",)))
    return run


def _print(result, as_json: bool) -> None:
    if isinstance(result, Episode):
        result = result.to_json()
    if as_json:
        print(json.dumps(result))
    elif isinstance(result, list):
        widths = {c: max([len(c)] + [len(str(e[c])) for e in result]) for c in COLUMNS}
        print("  ".join(f"{c:<{widths[c]}}" for c in COLUMNS))
        for e in result:
            flag = " (deleted)" if e["deleted"] else " (recovered)" if e["recovered"] else ""
            print("  ".join(f"{str(e[c]):<{widths[c]}}" for c in COLUMNS) + flag)
    elif isinstance(result, dict):
        for k, v in result.items():
            print(f"{k:>16}: {v}")
    else:
        print(result)


def list_(data: DataDir, a) -> list[dict]:
    eps = data.catalog.episodes(task=a.task, mode=a.mode, dart_iteration=a.dart_iteration,
                                deleted=a.deleted)
    return [e.to_json() for e in eps]


def show(data: DataDir, a) -> Episode:
    return data.catalog.episode(a.id)


def export(data: DataDir, a) -> dict:
    return {"file": str(data.export(a.id, a.out))}
