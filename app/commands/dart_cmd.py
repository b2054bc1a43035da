"""`smil dart`: the automated DART loop in the simulator (Laskey et al. 2017).

Iteration 0 collects with the expert and no noise; after each iteration a policy is
trained on all data so far, Σ̂ is estimated on held-out episodes, shrunk to Σ_α, recorded
in the catalog, and the next iteration collects with n ~ N(0, Σ_α)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from app.commands.common import (
    add_appearance_arg,
    add_clutter_arg,
    add_data_arg,
    image_size,
    int_list,
    positive_int,
)
from app.dart_noise import MAX_ALPHA
from errors import UsageError


def register(sub) -> None:
    p = sub.add_parser("dart", help="collect, train, estimate the noise, collect again, K times")
    p.add_argument("--map", required=True)
    p.add_argument("--iterations", type=positive_int, required=True)
    p.add_argument("--episodes-per-iteration", type=positive_int, required=True,
                   help="episodes per task and iteration")
    p.add_argument("--alpha", type=float, default=2.0)
    p.add_argument("--preset", default="cpu-quick")
    p.add_argument("--epochs", type=positive_int)
    p.add_argument("--per-task", action="store_true", help="also estimate Σ per task")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--size", type=image_size, default=(320, 240), metavar="WxH",
                   help="the camera's recorded size (as smil collect)")
    add_appearance_arg(p)
    add_clutter_arg(p, "random: the loose obstacles rearranged for each group of episodes (as smil collect)")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    add_data_arg(p)
    p.set_defaults(run=run)

    e = sub.add_parser("dart-estimate", help="estimate Σ for the next DART iteration from a "
                       "checkpoint and held-out episodes (prints it; applying is separate)")
    e.add_argument("--checkpoint", type=Path, required=True)
    e.add_argument("--alpha", type=float, default=2.0)
    e.add_argument("--dart-iterations", type=int_list,
                   help="episodes of these iterations (default: all)")
    e.add_argument("--per-task", action="store_true")
    e.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    add_data_arg(e)
    e.set_defaults(run=estimate_next)


def run(args) -> int:
    from app.dart_loop import DartPlan, collect_iteration, estimate_iteration
    from sim.mapfile import load_map
    from storage.datadir import DataDir

    plan = DartPlan(iterations=args.iterations, episodes=args.episodes_per_iteration,
                    alpha=args.alpha, preset=args.preset, epochs=args.epochs,
                    per_task=args.per_task, seed=args.seed, size=args.size, appearance=args.appearance,
                    clutter=args.clutter)
    floors = [load_map(args.map)]
    data = DataDir(args.data)
    done = [it.iteration for it in data.catalog.dart_iterations()]
    if done:  # checked before anything is collected: the loop starts at iteration 0
        raise UsageError(f"{args.data} already holds DART iterations {min(done)} to {max(done)} "
                         "from an earlier run; give `smil dart` a new --data folder, or go on "
                         f"by hand with `smil collect --dart-iteration {max(done)}`")
    table = []
    for k in range(plan.iterations):
        collect_iteration(data, floors, plan, k)
        table.append(estimate_iteration(data, plan, k))
    if args.json:
        print(json.dumps({"iterations": table}))
    else:
        print(f"{'k':>2} {'val loss':>9} {'T':>7} {'tr Σ̂':>9} {'tr Σ_α':>9}  Σ̂ | Σ_α (for k+1)")
        for r in table:
            print(f"{r['iteration']:>2} {r['val_loss']:>9.5f} {r['horizon']:>7.1f} "
                  f"{r['trace_hat']:>9.5f} {r['trace_alpha']:>9.5f}  "
                  f"{np.round(r['sigma_hat'], 5).tolist()} | {np.round(r['sigma_alpha'], 6).tolist()}")
    return 0


def estimate_next(args) -> int:
    """Σ̂ and Σ_α for the next iteration. The held-out episodes are the validation split of
    the checkpoint's own config (fraction and seed) over the selected episodes: the ones a
    checkpoint trained on the same selection never saw."""
    from sim.tasks import ENVIRONMENTS
    from storage.datadir import DataDir
    from storage.training_view import Selection, training_view
    from trainer.dart import estimate
    from trainer.runtime import PolicyRuntime

    if not 0 <= args.alpha <= MAX_ALPHA:
        raise UsageError(f"--alpha must be in [0, {MAX_ALPHA:g}], got {args.alpha}")
    data = DataDir(args.data)
    runtime = PolicyRuntime.load(args.checkpoint)
    cfg = runtime.ckpt.config
    view = training_view(data, Selection(dart_iterations=args.dart_iterations), cfg.input_size, ENVIRONMENTS,
                         cfg.val_fraction, cfg.seed)
    est = estimate(runtime, view, args.alpha, per_task=args.per_task)
    held_out = sorted({view.episode_ids[i] for i in set(view.episode_index[view.val_indices])})
    done = [it.iteration for it in data.catalog.dart_iterations()]
    out = {"next_iteration": max(done, default=0) + 1, "checkpoint": str(args.checkpoint),
           "episodes": held_out, **est.to_dict()}
    if args.json:
        print(json.dumps(out))
    else:
        print(f"next iteration {out['next_iteration']}: T {est.horizon:.1f}, tr Σ̂ "
              f"{out['trace_hat']:.5f}, tr Σ_α {out['trace_alpha']:.6f} from {est.samples} "
              f"samples of {est.trajectories} held-out episodes")
        print(f"Σ̂  = {np.round(est.sigma_hat, 6).tolist()}\nΣ_α = {np.round(est.sigma_alpha, 6).tolist()}")
    return 0
