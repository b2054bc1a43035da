"""`smil collect`: the scripted expert drives headless; every episode is recorded."""

from __future__ import annotations

import sys

from app.commands.common import (
    add_appearance_arg,
    add_clutter_arg,
    add_data_arg,
    image_size,
    noise_pair,
    positive_int,
    task_list,
)
from errors import UsageError
from sim.tasks import STARTS, TASKS

# what `run` needs is imported there: `smil` builds every command's flags at each start


def register(sub) -> None:
    p = sub.add_parser("collect", help="record expert demonstrations in the simulator")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--map", help="built-in map NAME or a smil-map/1 PATH")
    where.add_argument("--floors", metavar="SPEC",
                       help="floors to spread the episodes over: map names, map files and "
                            "generated:A-B (generated floors with seeds A to B, kept in "
                            "DATA/maps/), separated by commas")
    p.add_argument("--episodes", type=positive_int, required=True, help="episodes per task")
    p.add_argument("--tasks", type=task_list, default=TASKS, help="all, or names separated by commas")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--size", type=image_size, default=(320, 240), metavar="WxH")
    p.add_argument("--noise", type=noise_pair, default=(0.0, 0.0), metavar="STEER[,THROTTLE]",
                   help="standard deviations of Gaussian noise added to what the robot "
                        "executes (DART-style); the recorded label stays the expert's")
    p.add_argument("--dart-iteration", type=int, metavar="K",
                   help="collect DART iteration K: with the Σ_α the catalog holds for it "
                        "(K = 0: no noise); every episode records K")
    add_appearance_arg(p)
    add_clutter_arg(p)
    p.add_argument("--starts", choices=STARTS, default="table1",
                   help="table1: the map's starts (as evaluation uses); spread: the goal tasks "
                        "start anywhere in their start region, heading along the expert's way, "
                        "so more of each episode turns into or out of a door (sim/spread_starts.py); "
                        "mixed: half of each (odd seeds spread); passing: half of each, drawn per "
                        "episode, to_classroom's spread starts driving past a side opening (a T's "
                        "branch) where the floor has one")
    add_data_arg(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from app.collection import collect_episodes
    from storage.datadir import DataDir

    data = DataDir(args.data)
    outcomes = collect_episodes(data, _floors(args, data), args.episodes, args.tasks,
                                _settings(args, data), args.seed, args.size, args.appearance,
                                starts=args.starts, clutter=args.clutter)
    total = sum(outcomes.values())
    print(f"recorded {total} episodes in {args.data}: {outcomes}", file=sys.stderr)
    return 0


def _floors(args, data):
    from app.collection import load_spec
    from sim.mapfile import load_map

    if args.map is not None:
        return [load_map(args.map)]
    return load_spec(args.floors, data.root / "maps")


def _settings(args, data):
    """The noise to collect with: --noise's standard deviations, or DART iteration K's Σ_α."""
    from app.collection import noise_settings
    from app.dart_iterations import settings_for

    if args.dart_iteration is None:
        return noise_settings(args.noise)
    if any(args.noise):
        raise UsageError("--noise and --dart-iteration both set the noise: give one of them")
    return settings_for(data, args.dart_iteration)
