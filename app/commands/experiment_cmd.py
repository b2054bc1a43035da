"""`smil experiment table2`: the paper's Table II in one resumable command (app/experiment.py)."""

from __future__ import annotations

import argparse
import json
from dataclasses import fields
from pathlib import Path

from app.commands.common import (
    APPEARANCE_HELP,
    FLIP_HELP,
    MIRROR_HELP,
    PRECISION_HELP,
    add_clutter_arg,
    add_precision_arg,
    appearance_list,
    flip_list,
    image_size,
    names_from,
    noise_pair,
    non_negative_int,
    positive_int,
    task_list,
    task_weights,
)


def register(sub) -> None:
    from app.experiment import PROTOCOLS, RECIPES
    from sim.tasks import DOOR_RULES, STARTS
    from trainer.config import BACKBONES, PRESETS, VARIANTS

    p = sub.add_parser("experiment", help="the paper's experiments")
    s = p.add_subparsers(dest="experiment", required=True, metavar="EXPERIMENT")
    # a plan's flag not given is left out (the recipe's or the plan's default, app/experiment.Plan)
    t = s.add_parser("table2", help="collect, train every variant, drive on floors never seen, "
                                    "and write table2.json and table2.md (resumable)",
                     argument_default=argparse.SUPPRESS)
    t.add_argument("--recipe", choices=list(RECIPES), default=None,
                   help="the settings of a published table (published: docs/results/"
                        "table2-paper.json's: about 4 h 45 min on 2 cores for smil, multihead and "
                        "plain with three seeds each; one-network: the same with one network a "
                        "training saved as its weights' moving average, a third of the training); "
                        "flags given beside it win")
    t.add_argument("--protocol", choices=list(PROTOCOLS),
                   help="paper: train on floor3, test on floor1; generated: train on generated "
                        "floors, test on floor1, floor3 and generated floors never trained on")
    t.add_argument("--preset", choices=list(PRESETS))
    t.add_argument("--variants", type=names_from(tuple(VARIANTS), "variant"),
                   help="comma-separated (default: all six)")
    t.add_argument("--train-floors", metavar="SPEC", help="instead of the protocol's")
    t.add_argument("--test-floors", metavar="SPEC", help="instead of the protocol's (any map file)")
    t.add_argument("--train-seeds", type=positive_int,
                   help="training runs of smil, multihead and plain (ablations: one)")
    t.add_argument("--trials", type=positive_int, help="per task and test floor")
    t.add_argument("--episodes", type=positive_int,
                   help="demonstrations per task, over all DART iterations")
    t.add_argument("--task-weights", type=task_weights, metavar="TASK=N[,...]",
                   help="these tasks get N times --episodes demonstrations and N times "
                        "--dagger-runs runs (e.g. to_hallway=2; the others 1)")
    t.add_argument("--dart-iterations", type=non_negative_int,
                   help="DART iterations of the collection (0: collect once with --noise)")
    t.add_argument("--alpha", type=float, help="DART's α (tr Σ_α = α / T)")
    t.add_argument("--dart-epochs", type=positive_int,
                   help="epochs of the policy each iteration's Σ̂ is estimated with")
    t.add_argument("--dagger-iterations", type=non_negative_int,
                   help="HG-DAgger iterations after the demonstrations: a smil policy drives "
                        "under the expert's watch and its takeovers are kept")
    t.add_argument("--dagger-runs", type=positive_int,
                   help="policy runs per task in each HG-DAgger iteration")
    t.add_argument("--noise", type=noise_pair, metavar="STEER[,THROTTLE]",
                   help="fixed executed noise, with --dart-iterations 0 only")
    t.add_argument("--appearance", type=appearance_list, metavar="LOOK[,LOOK]",
                   help=APPEARANCE_HELP + "; several, comma-separated (random,wide): the whole "
                   "collection once in each, apart, pooled for the variants' trainings")
    add_clutter_arg(t, default=argparse.SUPPRESS)
    t.add_argument("--starts", choices=STARTS,
                   help="where the demonstrations start (as smil collect): table1, spread the "
                        "goal tasks over their start region near the goal, mixed (half "
                        "each) or passing (half each, to_classroom's spread ones driving past a "
                        "side opening); evaluation and "
                        "HG-DAgger's runs always start at Table I's starts")
    t.add_argument("--epochs", type=positive_int, help="instead of the preset's")
    t.add_argument("--flip-tasks", type=flip_list, metavar="TASKS",
                   help=FLIP_HELP + " (the variants' trainings; the collection's own HG-DAgger "
                   "policies flip what the trainer flips)")
    t.add_argument("--steer-balance", type=float, metavar="S",
                   help="draw turning frames more often in training (as smil train; default: "
                        "the trainer's)")
    t.add_argument("--crop-shift-x", type=float, metavar="F",
                   help="the training crop's sideways shift, a fraction of the width (as smil "
                        "train --crop-shift-x; default: the trainer's, 0.08) of the variants' "
                        "trainings; the collection's own DART and HG-DAgger policies keep the "
                        "trainer's")
    t.add_argument("--steer-weight", type=float, metavar="W",
                   help="the variants' trainings count the steering's error W times the "
                        "throttle's (as smil train --steer-weight; default 1, the paper's MSE)")
    t.add_argument("--ema", type=float, metavar="DECAY",
                   help="every training saves its weights' moving average (as smil train --ema)")
    t.add_argument("--members", type=positive_int, metavar="K",
                   help="every training is an ensemble of K networks trained apart, their "
                        "commands averaged (as smil train --members; default 1)")
    t.add_argument("--input-size", type=image_size, metavar="WxH",
                   help="the networks' input (as smil train --input-size; default: the "
                        "preset's); the collection's own policies keep the preset's")
    t.add_argument("--backbone", choices=BACKBONES,
                   help="the networks' convolutions (as smil train --backbone; default: the "
                        "preset's); the collection's own policies keep the preset's")
    t.add_argument("--mirror-tasks", type=flip_list, metavar="TASKS",
                   help="evaluation: " + MIRROR_HELP + ". The trainings are the same, so a run "
                   "with other mirror tasks in the same --out drives the trained checkpoints "
                   "again and trains nothing")
    add_precision_arg(t, default=argparse.SUPPRESS,
                      help="the variants' trainings and evaluations: " + PRECISION_HELP +
                      "; default fp32, as every published table. Their steps are named apart "
                      "(-bf16), so one --out compares both on one collection, whose own "
                      "policies stay fp32")
    t.add_argument("--tasks", type=task_list, help="tasks to evaluate: all (default), or some")
    t.add_argument("--size", type=image_size, metavar="WxH")
    t.add_argument("--collect-seed", type=non_negative_int, metavar="S",
                   help="another collection of the same recipe (other starts, noise, looks and "
                        "HG-DAgger runs) in a new --data and --out, to see how much a table "
                        "owes its collection (default 0: the published tables' collection)")
    t.add_argument("--doors", choices=DOOR_RULES,
                   help="how the scripted expert takes doors in the collection's demonstrations "
                        "and as HG-DAgger's safety driver: square (default: crossing near the "
                        "opening's middle, heading through it), square-in (square into a "
                        "classroom, the shortest way out) or shortest (cutting the near "
                        "frame's corner, as every collection did before the square rule)")
    t.add_argument("--data", type=Path, required=True, help="the experiment's own data folder")
    t.add_argument("--out", type=Path, required=True, help="where the steps and tables go")
    t.add_argument("--json", action="store_true", default=False, help="print table2.json on stdout")
    t.set_defaults(run=run)


def plan_of(args):
    """The plan's defaults, under the recipe's settings, under the flags given."""
    from app.experiment import RECIPES, Plan

    given = {f.name: getattr(args, f.name) for f in fields(Plan) if hasattr(args, f.name)}
    return Plan(**RECIPES.get(args.recipe, {}) | given)


def run(args) -> int:
    from app.experiment import run_table2

    table = run_table2(plan_of(args), args.data, args.out)
    if args.json:
        print(json.dumps(table))
    else:
        print((args.out / "table2.md").read_text())
    return 0
