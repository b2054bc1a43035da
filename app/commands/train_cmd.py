"""`smil train`, `smil eval`, `smil export`: the trainer from the command line."""

from __future__ import annotations

import json
import signal
import sys
import threading
from pathlib import Path

from tqdm import tqdm

from app.commands.common import (
    FLIP_HELP,
    MIRROR_HELP,
    PRECISION_HELP,
    add_data_arg,
    add_precision_arg,
    flip_list,
    image_size,
    int_list,
    positive_int,
    task_list,
    write_traces,
)
from errors import UsageError
from sim.tasks import ENVIRONMENTS, TASKS


def register(sub) -> None:
    from trainer.config import BACKBONES, PRESETS, VARIANTS

    p = sub.add_parser("train", help="train a policy (smil or a baseline) on recorded episodes")
    add_data_arg(p)
    p.add_argument("--variant", choices=list(VARIANTS), default="smil")
    p.add_argument("--preset", choices=list(PRESETS), default="cpu-quick")
    p.add_argument("--epochs", type=positive_int)
    p.add_argument("--batch-size", type=positive_int)
    p.add_argument("--tasks", type=task_list, help="only episodes of these tasks (comma separated)")
    p.add_argument("--dart-iterations", type=int_list,
                   help="only episodes of these DART iterations (e.g. 0,1,2)")
    p.add_argument("--maps", help="only episodes recorded on these maps (names, by commas)")
    p.add_argument("--floors", metavar="SPEC",
                   help="only episodes recorded on these floors: map names, map files, "
                        "generated:A-B (as smil collect --floors)")
    p.add_argument("--pretrained", help="'imagenet' or a ResNet-18 weights file (resnet18 only)")
    p.add_argument("--backbone", choices=BACKBONES,
                   help="the network's convolutions (default: the preset's; lite is compact at "
                        "half the multiply-adds, for larger inputs on a CPU)")
    p.add_argument("--input-size", type=image_size, metavar="WxH",
                   help="the network's input image (default: the preset's, 80x60 for cpu-quick); "
                        "frames are resized to it once, in the training view")
    p.add_argument("--flip-tasks", type=flip_list, metavar="TASKS", help=FLIP_HELP)
    p.add_argument("--no-colour", action="store_true",
                   help="no colour augmentation (channel permutation and gains, on by default)")
    p.add_argument("--steer-balance", type=float, metavar="S",
                   help="draw turning frames more often: 0 as recorded (the paper's), 1 every "
                        "|steering| bin as often (the default; trainer/config.py says why)")
    p.add_argument("--crop-shift-x", type=float, metavar="F",
                   help="shift the training crop sideways by up to F of the width (default "
                        "0.08; 0: up and down only, so the picture keeps the label's heading)")
    p.add_argument("--steer-weight", type=float, metavar="W",
                   help="count the steering's error W times the throttle's in the loss "
                        "(default 1, the paper's MSE; the losses shown stay the plain MSE)")
    p.add_argument("--ema", type=float, metavar="DECAY",
                   help="save the weights' moving average over the steps, DECAY per step "
                        "(e.g. 0.995; default 0: the last step's weights)")
    p.add_argument("--members", type=positive_int, metavar="K",
                   help="train K networks apart (seeds S*K to S*K+K-1) and save them as one "
                        "ensemble that averages their commands (default 1: one network)")
    p.add_argument("--no-corrections", action="store_true",
                   help="leave out the frames where a person took over from a deployed policy "
                        "(in by default: their commands are demonstrations)")
    p.add_argument("--correction-window", type=int, default=0, metavar="FRAMES",
                   help="also train on this many frames before each correction, labelled with "
                        "the correction's first command (where the policy went wrong)")
    p.add_argument("--correction-weight", type=float, metavar="W",
                   help="draw correction frames W times as often as demonstrations (default 1)")
    p.add_argument("--policy-frames", action="store_true",
                   help="also train on the frames a deployed policy drove, its own commands as "
                        "labels (left out by default: that is the policy copying itself)")
    p.add_argument("--device", help="cpu, cuda, cuda:1 (default: cuda if there is one)")
    add_precision_arg(p, help="on a CPU: " + PRECISION_HELP + "; default fp32 (CUDA trains in "
                      "bf16 mixed precision by itself)")
    p.add_argument("--seed", type=int)
    p.add_argument("--max-steps", type=positive_int, help="stop after this many steps (smoke runs)")
    p.add_argument("--events", type=Path, help="also append the JSON events to this file")
    p.add_argument("--out", type=Path, required=True, help="checkpoint file to write")
    p.add_argument("--nproc", type=positive_int, default=1,
                   help="processes on this machine (one per GPU): torchrun and "
                        "DistributedDataParallel, each training its share of every batch")
    p.add_argument("--nnodes", type=positive_int, default=1,
                   help="machines taking part (each runs the same command); needs --rdzv-endpoint")
    p.add_argument("--rdzv-endpoint", metavar="HOST:PORT",
                   help="where the machines meet (torchrun's c10d rendezvous), e.g. node0:29400")
    p.set_defaults(run=train)

    e = sub.add_parser("eval", help="drive a policy in the simulator under the task rules")
    e.add_argument("--checkpoint", type=Path, required=True)
    where = e.add_mutually_exclusive_group(required=True)
    where.add_argument("--map", help="built-in map NAME or a smil-map/1 PATH")
    where.add_argument("--floors", metavar="SPEC",
                       help="several floors: map names, files and generated:A-B (kept in "
                            "DATA/maps/); the table per floor and pooled")
    add_data_arg(e)
    e.add_argument("--trials", type=positive_int, required=True, help="per task (and floor)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--tasks", type=task_list, default=None,
                   help="tasks to drive (default: every task the checkpoint was trained on)")
    e.add_argument("--events", type=Path, help="append a JSON line per finished trial (progress)")
    e.add_argument("--backend", choices=("eager", "torchscript", "onnx"), default="eager")
    e.add_argument("--export", type=Path, help="the exported file for torchscript or onnx")
    e.add_argument("--camera", type=image_size, metavar="WxH",
                   help="the camera the demonstrations were recorded at (smil collect --size; "
                        "default: the one the checkpoint was trained from, else 320x240): "
                        "where it is an exact multiple of the policy's input, twice the input "
                        "is rendered and averaged down, else this size is rendered and "
                        "resized as the training view resized the recordings")
    e.add_argument("--mirror-tasks", type=flip_list, default=(), metavar="TASKS", help=MIRROR_HELP)
    add_precision_arg(e, help="the policy's forward (eager backend): " + PRECISION_HELP +
                      "; default fp32")
    e.add_argument("--materials-of", metavar="MAP[:NAMES]",
                   help="drive each floor in another floor's materials (a built-in map NAME "
                        "or a PATH; :desk,hall_floor for only those): every material name "
                        "both define takes MAP's colour and pattern, walls, doors and "
                        "furniture stay where they are; tells a floor's shape from its looks")
    e.add_argument("--exact-camera", action="store_true",
                   help="render the recorded camera (--camera) and pass every frame through "
                        "its JPEG, as on the robot (slower; the default renders at the "
                        "policy's scale, trainer/evaluate.py)")
    e.add_argument("--safety-driver", choices=("expert",),
                   help="expert: the scripted expert watches and takes over where the policy "
                        "goes wrong (sim/safety_driver.py); adds interventions per minute and "
                        "the mean time and distance between them")
    e.add_argument("--trace", type=Path, metavar="DIR",
                   help="write DIR/trace-FLOOR-TASK.png: the floor from above with every trial's "
                        "path, green reached, red failed (a cross where it ended)")
    e.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    e.set_defaults(run=evaluate)

    x = sub.add_parser("export", help="export a checkpoint to TorchScript or ONNX")
    x.add_argument("--checkpoint", type=Path, required=True)
    x.add_argument("--format", choices=("torchscript", "onnx"), required=True)
    x.add_argument("--out", type=Path, required=True)
    x.set_defaults(run=export)


def _maps(args) -> tuple[str, ...] | None:
    """--maps and --floors together: the map names to select."""
    from sim.floors import floor_names

    names = (_names(args.maps, "maps") or ()) + (floor_names(args.floors) if args.floors else ())
    return tuple(dict.fromkeys(names)) or None


def _names(text: str | None, what: str):
    """A comma-separated list, or None when not given."""
    if text is None:
        return None
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise UsageError(f"no {what} in {text!r}")
    return names


def train(args) -> int:
    from storage.datadir import DataDir
    from storage.training_view import Selection, training_view
    from trainer import distributed
    from trainer.config import make_config
    from trainer.ensemble import train_members
    from trainer.train import Cancelled
    from trainer.train import train as run_training


    cfg = make_config(args.variant, args.preset, epochs=args.epochs, batch_size=args.batch_size,
                      pretrained=args.pretrained, backbone=args.backbone, seed=args.seed,
                      input_size=args.input_size,
                      flip_tasks=args.flip_tasks, steer_balance=args.steer_balance,
                      correction_weight=args.correction_weight, ema=args.ema,
                      crop_shift_x=args.crop_shift_x, steer_weight=args.steer_weight,
                      members=args.members, cpu_precision=args.precision,
                      **({"channel_shuffle": 0.0, "channel_gain": 0.0} if args.no_colour else {}))
    ranks = distributed.from_env()
    if cfg.members > 1 and (ranks is not None or args.nproc > 1 or args.nnodes > 1):
        raise UsageError("--members trains its networks one after another in one process: "
                         "leave out --nproc and --nnodes")
    if ranks is None and (args.nproc > 1 or args.nnodes > 1):  # run again, under torchrun
        if args.nnodes > 1 and not args.rdzv_endpoint:
            raise UsageError("--nnodes needs --rdzv-endpoint HOST:PORT (where the machines meet)")
        distributed.check_batch(cfg.batch_size, distributed.Ranks(0, args.nproc * args.nnodes, 0))
        return distributed.launch(args.argv, args.nproc, args.nnodes, args.rdzv_endpoint)
    if args.correction_window < 0:
        raise UsageError(f"--correction-window must be 0 or more frames, not {args.correction_window}")
    selection = Selection(tasks=args.tasks,
                          dart_iterations=args.dart_iterations,
                          maps=_maps(args), corrections=not args.no_corrections,
                          correction_window=args.correction_window,
                          policy_frames=args.policy_frames)
    data = DataDir(args.data)

    def open_view():
        """The training view split with the config's seed (built and cached on first use)."""
        bar = tqdm(desc="training view", unit="frame", file=sys.stderr, disable=None)

        def progress(done, total):
            bar.total = total
            bar.n = done
            bar.refresh()

        view = training_view(data, selection, cfg.input_size, ENVIRONMENTS, cfg.val_fraction,
                             cfg.seed, progress=progress)
        bar.close()
        print(f"training view {view.key}: {len(view)} frames ({len(view.train_indices)} train, "
              f"{len(view.val_indices)} validation) from {len(view.episode_ids)} episodes"
              f"{'' if view.built else ' (cached)'}", file=sys.stderr)
        return view

    stop = threading.Event()  # SIGTERM (a cancelled job) stops at the next step
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        if cfg.members > 1:
            result = train_members(open_view(), cfg, args.out, device=args.device,
                                   events_path=args.events, stop=stop, max_steps=args.max_steps)
        else:
            if ranks is not None:  # rank 0 builds the cache, then the others read it
                distributed.init(ranks, args.device)
                if not ranks.main:
                    distributed.barrier()
            view = open_view()
            if ranks is not None and ranks.main:
                distributed.barrier()
            result = run_training(view, cfg, args.out, device=args.device, events_path=args.events,
                                  stop=stop, max_steps=args.max_steps, ranks=ranks)
    except Cancelled:
        print("training cancelled: no checkpoint written", file=sys.stderr)
        return 143
    m = result.metrics
    if ranks is not None and not ranks.main:
        return 0
    print(f"wrote {result.checkpoint}: val_loss {m.get('val_loss')}, baseline "
          f"{m.get('baseline_val_loss')}, env_accuracy {m.get('env_accuracy')}, "
          f"{m['images_per_s']:.0f} images/s", file=sys.stderr)
    return 0


def _in_materials_of(text: str, floors, specs):
    """--materials-of MAP[:NAMES]: the floors in MAP's materials, and per floor the names
    that kept their own look. (The first colon ends MAP: a PATH with one cannot be named.)"""
    from sim.appearance import borrowed_materials
    from sim.mapfile import load_map

    source, _, names = text.partition(":")
    donor = load_map(source)
    names = _names(names, "materials") if names else ()
    try:
        borrowed = [borrowed_materials(spec, donor, names) for spec in specs]
    except ValueError as e:
        raise UsageError(f"--materials-of: {e}") from None
    return ([spec for spec, _ in borrowed],
            {f.label: list(kept) for f, (_, kept) in zip(floors, borrowed)})


def evaluate(args) -> int:
    from sim.env import as_world
    from sim.floors import Floor, load_floors, parse_floor_spec
    from sim.trials import summarize
    from trainer.evaluate import evaluate as run_eval
    from trainer.evaluate import (
        evaluate_with_safety_driver,
        policy_view,
        recorded_camera,
        safety_summary,
    )
    from trainer.runtime import PolicyRuntime
    from trainer.train import EventSink

    floors = parse_floor_spec(args.floors) if args.floors else [Floor(source=args.map)]
    specs = load_floors(floors, Path(args.data) / "maps")
    kept_materials = {}  # per floor, the material names that kept their own look
    if args.materials_of:
        specs, kept_materials = _in_materials_of(args.materials_of, floors, specs)
    rt = PolicyRuntime.load(args.checkpoint, args.backend, args.export, args.mirror_tasks,
                            args.precision)
    camera = args.camera or recorded_camera(rt)  # what the demonstrations were recorded at
    trained = rt.ckpt.trained_tasks
    tasks = args.tasks or tuple(t for t in TASKS if t in trained)
    untrained = [t for t in tasks if t not in trained]
    if untrained:
        raise UsageError(f"{args.checkpoint} was not trained on {', '.join(untrained)} "
                         f"(it drives {', '.join(trained)})")
    if args.safety_driver and (args.exact_camera or args.backend != "eager"):
        raise UsageError("--safety-driver evaluates the eager runtime at the policy's scale: "
                         "leave out --exact-camera and --backend")
    results, per_floor, safety, safety_per_floor = [], {}, [], {}
    total = args.trials * len(tasks) * len(floors)
    emit = EventSink(None, args.events)  # a JSON line per trial, when asked (progress)
    with tqdm(total=total, desc="eval", unit="trial", file=sys.stderr, disable=None) as bar:
        emit({"type": "start", "trials": total, "tasks": list(tasks),
              "floors": [f.label for f in floors]})
        finished = [0]  # a count of our own: a disabled bar (no terminal) counts nothing
        for floor, spec in zip(floors, specs):
            def done(r, floor=floor):
                bar.update()
                finished[0] += 1
                emit({"type": "trial", "done": finished[0], "total": total,
                      "floor": floor.label, "task": r.task, "success": r.success,
                      "failure": r.failure_reason})
            if args.safety_driver:
                rs, records = evaluate_with_safety_driver(rt, as_world(spec), args.trials,
                                                          args.seed, tasks, camera, on_done=done)
                safety_per_floor[floor.label] = safety_summary(records)
                safety += records
            else:
                rs = run_eval(rt, as_world(spec), args.trials, args.seed, tasks,
                              camera=camera, on_done=done, exact=args.exact_camera)
            per_floor[floor.label] = summarize(rs)
            results += rs
            if args.trace:
                write_traces(args.trace, f"trace-{floor.label}", spec, rs)
    rendered = policy_view(rt, camera, args.exact_camera).camera
    summary = {"map": ",".join(per_floor), "checkpoint": str(args.checkpoint),
               "seed": args.seed, "camera": list(camera), "rendered": list(rendered),
               "input": [rt.width, rt.height], "mirror_tasks": list(rt.mirror_tasks),
               "tasks": summarize(results), "floors": per_floor}
    if args.materials_of:  # which of each floor's materials kept their own look
        summary["materials_of"] = {"map": args.materials_of, "kept": kept_materials}
    if args.safety_driver:  # the rates above are then those of the policy with its driver
        summary["safety_driver"] = {"driver": args.safety_driver, **safety_summary(safety),
                                    "floors": safety_per_floor}
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"camera {camera[0]}x{camera[1]}: rendered at {rendered[0]}x{rendered[1]} for "
          f"the policy's {rt.width}x{rt.height} input")
    for label, kept in kept_materials.items():
        print(f"{label} in {args.materials_of}'s materials"
              + (f" (its own: {', '.join(kept)})" if kept else ""))
    for name, table in ({**per_floor, "pooled": summary["tasks"]} if len(floors) > 1
                        else {summary["map"]: summary["tasks"]}).items():
        print(name)
        for task, s in table.items():
            lo, hi = s["ci95"]
            print(f"  {task:<20} {s['success_rate']:>6.0%} [{lo:.0%}, {hi:.0%}] of {s['trials']}  "
                  f"{s['mean_duration_s']:6.1f} ± {s['std_duration_s']:.1f} s  {s['failures'] or ''}")
    if args.safety_driver:
        d = summary["safety_driver"]
        print(f"safety driver ({d['driver']}): {d['interventions']} interventions, "
              f"{d['interventions_per_minute']:.2f} a minute, one every {d['mean_time_between_s']:.1f} s "
              f"and {d['mean_distance_between_m']:.1f} m; the policy drove {d['autonomy']:.0%} of the steps "
              "(success rates above are with the driver)")
    return 0


def export(args) -> int:
    from trainer.runtime import export_onnx, export_torchscript

    fn = {"torchscript": export_torchscript, "onnx": export_onnx}[args.format]
    print(f"wrote {fn(args.checkpoint, args.out)}", file=sys.stderr)
    return 0
