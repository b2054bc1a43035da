"""The `smil` command line (docs/architecture.md). Each subcommand lives in its own module under
`app.commands`; this file only assembles the parser and turns known errors into exit 2."""

from __future__ import annotations

import argparse
import sys

from app.commands import (
    bench_cmd,
    collect_cmd,
    dagger_cmd,
    dart_cmd,
    episodes_cmd,
    experiment_cmd,
    repair_cmd,
    serve_cmd,
    sim_cmd,
    train_cmd,
    worker_cmd,
)
from app.parent_watch import watch_parent_if_asked
from errors import SmilError
from storage.catalog import CatalogDamaged

COMMANDS = (serve_cmd, sim_cmd, collect_cmd, episodes_cmd, repair_cmd, train_cmd, dart_cmd,
            dagger_cmd, experiment_cmd, bench_cmd, worker_cmd)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smil", description="SMIL Studio")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    watch_parent_if_asked()  # a job's process ends with the server or worker that runs it
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # a command may run itself again
    try:
        return int(args.run(args) or 0)
    except CatalogDamaged as e:
        where = getattr(args, "data", None) or "DIR"
        print(f"smil: error: {e}. Run `smil repair --data {where}`: it moves the damaged file "
              "aside and rebuilds the catalog from the recordings and checkpoints.", file=sys.stderr)
        return 2
    except (SmilError, FileNotFoundError) as e:  # ours, or a path the user gave: one line
        print(f"smil: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("smil: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
