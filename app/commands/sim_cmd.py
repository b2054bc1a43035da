"""`smil sim render|expert|demo|generate`: the simulator from the command line."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from PIL import Image
from tqdm import tqdm

from app.commands.common import image_size, positive_int, write_traces
from errors import UsageError
from sim.clutter import KINDS, Arrangement
from sim.env import SimEnv, as_world, start_pose
from sim.expert import make_expert
from sim.mapfile import load_map
from sim.render import Renderer
from sim.tasks import DOOR_RULES, TASKS
from sim.topdown import draw_topdown
from sim.trials import run_expert_trials, summarize


def register(sub) -> None:
    p = sub.add_parser("sim", help="the built-in indoor simulator")
    s = p.add_subparsers(dest="sim_command", required=True, metavar="SUBCOMMAND")

    r = s.add_parser("render", help="render the camera view (or the map) at a task's start")
    _map_task(r)
    r.add_argument("--seed", type=int, default=None, help="jittered start (default: the first start)")
    r.add_argument("--out", type=Path, required=True, help="PNG file to write")
    r.add_argument("--size", type=image_size, default=(320, 240), metavar="WxH")
    r.add_argument("--view", choices=("camera", "topdown"), default="camera")
    _add_arrangement_args(r)
    r.set_defaults(run=render)

    e = s.add_parser("expert", help="run the scripted expert for seeded trials")
    _map_task(e, allow_all=True)
    e.add_argument("--trials", type=positive_int, required=True)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--doors", choices=DOOR_RULES, default="square",
                   help="how the expert takes doors (as smil experiment table2 --doors): square "
                        "(default), square-in or shortest")
    _add_arrangement_args(e)
    e.add_argument("--trace", type=Path, metavar="DIR",
                   help="write DIR/expert-FLOOR-TASK.png: the floor from above with every trial's "
                        "path (as smil eval --trace draws the policy's)")
    e.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    e.set_defaults(run=expert)

    d = s.add_parser("demo", help="drive the expert on every task, write pictures of it")
    d.add_argument("--map", default="floor3")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--out", type=Path, default=Path("data/demo"))
    d.set_defaults(run=demo)

    g = s.add_parser("generate", help="write generated smil-map/1 floors the expert can drive")
    g.add_argument("--seed", type=int, required=True, help="the first floor's seed")
    g.add_argument("--count", type=positive_int, required=True, help="floors: seeds SEED to SEED+COUNT-1")
    g.add_argument("--out", type=Path, required=True, help="folder to write gen-<seed>.json into")
    g.add_argument("--trials", type=positive_int, default=20,
                   help="expert trials per task that a floor must pass at 95 %% (default: 20)")
    g.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    g.set_defaults(run=generate)


def _map_task(p, allow_all: bool = False) -> None:
    p.add_argument("--map", required=True, help="built-in map NAME or a smil-map/1 PATH")
    choices = TASKS + ("all",) if allow_all else TASKS
    p.add_argument("--task", required=True, choices=choices)


def _add_arrangement_args(p) -> None:
    p.add_argument("--clutter", type=int, metavar="SEED",
                   help="the floor with its clutter rearranged as collection's arrangement SEED "
                        "does (sim/clutter.py)")
    p.add_argument("--clutter-kind", choices=tuple(KINDS), default="random",
                   help="with --clutter: the loose obstacles only, the closed doors too, the "
                        "closed doors and the classrooms' furniture too, or the loose obstacles "
                        "and a pillar added to each classroom (as smil collect --clutter)")


def _arranged_world(args):
    """The map of --map, arranged as --clutter SEED --clutter-kind KIND say (if they do)."""
    spec = load_map(args.map)
    return as_world(spec if args.clutter is None else
                    Arrangement.of_kind(args.clutter, args.clutter_kind).apply(spec))


def render(args) -> int:
    world = _arranged_world(args)
    pose = start_pose(world, args.task, args.seed)
    if args.view == "camera":
        img = Image.fromarray(Renderer(world, *args.size).render(pose))
    else:
        img = draw_topdown(world.spec, pose)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    img.save(args.out)
    print(f"wrote {args.out} ({img.width}x{img.height}) at pose "
          f"({pose[0]:.2f}, {pose[1]:.2f}, {pose[2]:.2f})", file=sys.stderr)
    return 0


def expert(args) -> int:
    world = _arranged_world(args)
    tasks = TASKS if args.task == "all" else (args.task,)
    results = []
    with tqdm(total=args.trials * len(tasks), desc="expert trials", unit="trial",
              file=sys.stderr, disable=None) as bar:
        for task in tasks:
            results += run_expert_trials(world, task, args.trials, args.seed,
                                         on_done=lambda _: bar.update(), doors=args.doors)
    summary = {"map": world.spec.name, "seed": args.seed, "doors": args.doors,
               "tasks": summarize(results)}
    if args.trace:
        write_traces(args.trace, f"expert-{world.spec.name}", world.spec, results)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{'task':<20} {'trials':>6} {'success':>8} {'mean s':>7} {'std s':>6}  failures")
        for task, s in summary["tasks"].items():
            print(f"{task:<20} {s['trials']:>6} {s['success_rate']:>8.0%} "
                  f"{s['mean_duration_s']:>7.1f} {s['std_duration_s']:>6.1f}  {s['failures'] or ''}")
    return 0


def demo(args) -> int:
    """What `make run` shows until the server exists... and a quick look at any map."""
    world = as_world(load_map(args.map))
    args.out.mkdir(parents=True, exist_ok=True)
    env = SimEnv(world, render=True)
    for task in TASKS:
        env.reset(task, args.seed)
        ex = make_expert(world, task, args.seed)
        ex.reset(env.pose)
        Image.fromarray(env.renderer.render(env.pose)).save(args.out / f"{task}_start.png")
        while True:
            obs, info = env.step(ex.act(env.pose))
            if info.done:
                break
        Image.fromarray(obs).save(args.out / f"{task}_end.png")
        draw_topdown(world.spec, env.pose, env.trail()).save(args.out / f"{task}_map.png")
        outcome = "success" if info.success else f"failed: {info.failure_reason}"
        print(f"{task:<20} {outcome:<28} {info.t:5.1f} s  -> {args.out}/{task}_*.png")
    return 0


def generate(args) -> int:
    from sim.generate import generate as generate_floor

    if args.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {args.seed}")
    args.out.mkdir(parents=True, exist_ok=True)
    written = []
    for seed in tqdm(range(args.seed, args.seed + args.count), desc="floors", unit="floor",
                     file=sys.stderr, disable=None):
        doc, rates = generate_floor(seed, trials=args.trials)
        path = args.out / f"{doc['name']}.json"
        path.write_text(json.dumps(doc, indent=1) + "\n")
        written.append({"seed": seed, "file": str(path), "description": doc["description"],
                        "expert": rates})
    if args.json:
        print(json.dumps({"floors": written}))
    else:
        for w in written:
            print(f"{w['file']}: {w['description']} expert "
                  + " ".join(f"{t} {r:.0%}" for t, r in w["expert"].items()))
    return 0
