"""`smil repair`: rebuild the catalog from the files, moving a damaged one aside first.
(`smil episodes rebuild` is the same operation.)"""

from __future__ import annotations

import json
import sys

from app.commands.common import add_data_arg


def register(sub) -> None:
    p = sub.add_parser("repair", help="rebuild the catalog from the recordings and checkpoints "
                                      "(a damaged catalog file is moved aside, never deleted)")
    add_data_arg(p)
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.set_defaults(run=run)


def run(args) -> int:
    from app.repair import repair

    report = repair(args.data)
    if args.json:
        print(json.dumps(report.to_json()))
        return 0
    if report.moved_aside:
        print(f"the damaged catalog is now {report.moved_aside}", file=sys.stderr)
    print(f"rebuilt {report.episodes} episodes, {report.dart_iterations} DART iterations and "
          f"{report.checkpoints} checkpoints from the files in {args.data}", file=sys.stderr)
    for line in report.skipped:
        print(f"  skipped {line}", file=sys.stderr)
    return 0
