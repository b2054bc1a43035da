"""`smil dagger`: the automated HG-DAgger loop in the simulator (app/dagger_loop.py).

Iteration 0 records the expert's demonstrations and trains on them; each later iteration
deploys the latest policy with the scripted expert as its safety driver, records its
corrections and trains again on everything; interventions per minute should fall."""

from __future__ import annotations

import json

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


def register(sub) -> None:
    p = sub.add_parser("dagger", help="demonstrate, deploy with the expert as safety driver, "
                                      "train on its corrections, K times")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--map", help="built-in map NAME or a smil-map/1 PATH")
    where.add_argument("--floors", metavar="SPEC",
                       help="floors to spread the episodes over (as smil collect --floors)")
    p.add_argument("--iterations", type=positive_int, required=True,
                   help="K: iteration 0 is the expert's demonstrations, 1..K-1 the policy's runs")
    p.add_argument("--episodes-per-iteration", type=positive_int, required=True,
                   help="episodes per task and iteration")
    p.add_argument("--tasks", type=task_list, help="all (the default), or names by commas")
    p.add_argument("--preset", default="cpu-quick")
    p.add_argument("--epochs", type=positive_int)
    p.add_argument("--max-steps", type=positive_int, help="per training (smoke runs)")
    p.add_argument("--noise", type=noise_pair, default=(0.0, 0.0), metavar="STEER[,THROTTLE]",
                   help="executed noise of iteration 0's demonstrations (as smil collect)")
    p.add_argument("--correction-weight", type=float, default=1.0, metavar="W",
                   help="draw correction frames W times as often as demonstrations")
    add_appearance_arg(p)
    add_clutter_arg(p, "random: demonstrations and the policy's runs among rearranged clutter "
                       "(as smil collect)")
    p.add_argument("--size", type=image_size, default=(320, 240), metavar="WxH",
                   help="the recorded camera (as smil collect)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    add_data_arg(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from app.collection import load_spec
    from app.dagger_loop import DaggerPlan, run_iteration
    from sim.mapfile import load_map
    from storage.datadir import DataDir

    data = DataDir(args.data)
    done = [it.iteration for it in data.catalog.dagger_iterations()]
    if done or data.catalog.episodes(deleted=None):
        raise UsageError(f"{args.data} already holds episodes"
                         f"{f' and DAgger iterations up to {max(done)}' if done else ''}: give "
                         "`smil dagger` a new --data folder (it trains on everything in it)")
    floors = [load_map(args.map)] if args.map else load_spec(args.floors, data.root / "maps")
    plan = DaggerPlan(iterations=args.iterations, episodes=args.episodes_per_iteration,
                      preset=args.preset, epochs=args.epochs, seed=args.seed,
                      appearance=args.appearance, clutter=args.clutter, noise=args.noise,
                      max_steps=args.max_steps,
                      size=args.size, **({"tasks": args.tasks} if args.tasks else {}),
                      correction_weight=args.correction_weight)
    rows, previous = [], None
    for k in range(plan.iterations):
        row = run_iteration(data, floors, plan, k, previous)
        previous = row.trained_checkpoint_id
        rows.append(row.model_dump(mode="json", exclude={"id"}))
    if args.json:
        print(json.dumps({"iterations": rows, "checkpoint": previous}))
        return 0
    print(f"{'k':>2} {'episodes':>8} {'interventions':>13} {'per min':>8} {'autonomy':>8} "
          f"{'success':>8}  trained")
    for r in rows:
        ipm = "–" if r["interventions_per_minute"] is None else f"{r['interventions_per_minute']:.2f}"
        auto = "–" if r["autonomy"] is None else f"{r['autonomy']:.0%}"
        print(f"{r['iteration']:>2} {r['episodes']:>8} {r['interventions']:>13} {ipm:>8} {auto:>8} "
              f"{r['success_rate']:>8.0%}  {r['trained_checkpoint_id']}")
    return 0
