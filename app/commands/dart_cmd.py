"""`smil dart`: the automated DART loop in the simulator (Laskey et al. 2017).

Iteration 0 collects with the expert and no noise; after each iteration a policy is
trained on all data so far, Σ̂ is estimated on held-out episodes, shrunk to Σ_α, recorded
in the catalog, and the next iteration collects with n ~ N(0, Σ_α)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from app.commands.collect_cmd import record_expert_episode
from app.commands.common import add_data_arg, int_list, positive_int
from app.dart_noise import MAX_ALPHA, DartNoiser, DartSettings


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
    from sim.env import SimEnv, as_world
    from sim.mapfile import load_map
    from sim.tasks import ENVIRONMENTS, TASK_INDEX, TASKS
    from storage.datadir import DataDir
    from storage.models import DartIteration
    from storage.training_view import Selection, training_view
    from trainer.config import make_config
    from trainer.dart import estimate
    from trainer.runtime import PolicyRuntime
    from trainer.train import train

    if not 0 <= args.alpha <= MAX_ALPHA:
        raise ValueError(f"--alpha must be in [0, {MAX_ALPHA:g}], got {args.alpha}")
    world = as_world(load_map(args.map))
    data = DataDir(args.data)
    done = [it.iteration for it in data.catalog.dart_iterations()]
    if done:  # checked before anything is collected: the loop starts at iteration 0
        raise ValueError(f"{args.data} already holds DART iterations {min(done)} to {max(done)} "
                         "from an earlier run; give `smil dart` a new --data folder, or go on "
                         f"by hand with `smil collect --dart-iteration {max(done)}`")
    env = SimEnv(world)
    cfg = make_config("smil", args.preset, epochs=args.epochs, seed=args.seed)
    sigma = np.zeros((2, 2))
    data.catalog.put(DartIteration(iteration=0, alpha=args.alpha, horizon=0.0,
                                   sigma_hat=sigma.tolist(), sigma_alpha=sigma.tolist()))
    table = []
    for k in range(args.iterations):
        noiser = DartNoiser()
        with tqdm(total=args.episodes_per_iteration * len(TASKS), desc=f"DART {k}: collect",
                  unit="episode", file=sys.stderr, disable=None) as bar:
            for task in TASKS:
                for e in range(args.episodes_per_iteration):
                    seed = args.seed + 100_000 * k + 1000 * TASK_INDEX[task] + e
                    noiser.configure(DartSettings(enabled=k > 0, alpha=args.alpha, iteration=k,
                                                  sigma=tuple(map(tuple, sigma))), seed=seed)
                    record_expert_episode(data, env, task, seed, world.spec.name, noiser)
                    bar.update()
        view = training_view(data, Selection(dart_iterations=tuple(range(k + 1))),
                             cfg.input_size, ENVIRONMENTS, cfg.val_fraction, cfg.seed)
        ckpt_path = Path(args.data) / "checkpoints" / f"dart-{k}.ckpt"
        result = train(view, cfg, ckpt_path)
        est = estimate(PolicyRuntime.load(result.checkpoint), view, args.alpha,
                       per_task=args.per_task)
        sigma = est.sigma_alpha
        held_out = sorted({view.episode_ids[i] for i in set(view.episode_index[view.val_indices])})
        data.catalog.put(DartIteration(iteration=k + 1, alpha=args.alpha, horizon=est.horizon,
                                       sigma_hat=est.sigma_hat.tolist(),
                                       sigma_alpha=est.sigma_alpha.tolist(),
                                       checkpoint_id=str(result.checkpoint), samples=est.samples,
                                       episodes=held_out))
        table.append({"iteration": k, "val_loss": result.metrics.get("val_loss"),
                      "next": k + 1, **est.to_dict()})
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
        raise ValueError(f"--alpha must be in [0, {MAX_ALPHA:g}], got {args.alpha}")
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
