"""`smil bench [--json]`: every package's benchmarks, each against its baseline."""

from __future__ import annotations

import json
import sys

from errors import UsageError


def register(sub) -> None:
    p = sub.add_parser("bench", help="run the benchmarks (each reports a ratio to its baseline)")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.add_argument("--only", action="append", default=None, metavar="NAME",
                   help="run only benchmarks whose name starts with NAME (repeatable)")
    p.set_defaults(run=run)


def run(args) -> int:
    from bench import BENCHMARKS, run_benchmarks

    selected = [b for b in BENCHMARKS
                if not args.only or any(b.name.startswith(o) for o in args.only)]
    if not selected:
        names = ", ".join(b.name for b in BENCHMARKS)
        raise UsageError(f"no benchmark matches {args.only} (have: {names})")
    results = run_benchmarks(selected, progress=sys.stderr)
    if args.json:
        print(json.dumps({"results": [r.to_dict() for r in results]}))
    else:
        print(f"{'benchmark':<34} {'value':>12} {'baseline':>12} {'ratio':>7}  target")
        for r in results:
            print(f"{r.name:<34} {r.value:>12.1f} {r.baseline:>12.1f} {r.ratio:>7.2f}  "
                  f"{r.target or ''}  ({r.unit}; baseline: {r.baseline_name})")
    return 0
