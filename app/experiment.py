"""`smil experiment table2`: the paper's Table II as one resumable run.

Steps, each recorded in `<out>/steps/<name>.json` when it finishes so an interrupted run
goes on from there: collect the demonstrations once on the training floors (the same for
every variant), train every variant with its training seeds, drive every checkpoint on
every test floor, then write `table2.json` and `table2.md`: per variant and task the success
rate over trials and training seeds with a 95 % Wilson interval, pooled over the test floors
and per floor, beside the paper's numbers.

Collection is the paper's: DART iterations (app/dart_loop.py), each one its own step.
Three iterations with α = 50: iteration 0 is noise-free; after it and after iteration 1 a
short `smil` training (`dart_epochs`) estimates Σ̂ on held-out episodes and Σ_α sets the
next iteration's noise. α = 50 rather than the paper's 2 because the paper's shrinkage
makes tr Σ_α = α / T, and with T counted in 20 Hz control steps (about 800 a trajectory)
α = 2 gives a steering deviation of 0.04, too little to take the expert off its path;
α = 50 gives about 0.2, the size that taught recovery on floor 3 (docs/results.md,
"DART against noise-free data"). `--dart-iterations 0` collects once with a fixed
executed noise (`--noise`) instead.

`--dagger-iterations D` adds HG-DAgger iterations after the demonstrations (app/dagger_loop.py):
each trains a `smil` policy on everything collected so far, lets it drive `--dagger-runs`
runs a task on the training floors with the scripted expert as its safety driver, and keeps
the expert's takeovers as corrections (the policy's own frames are never trained on). Every
variant then learns from the same demonstrations and corrections. Off by default, the
paper's collection; on the paper protocol it was the only way of collecting that reached a
goal on the floor never seen (docs/results.md, "The same label budget").

`--appearance random,wide` makes the whole collection (DART and HG-DAgger) once in each
look, each in a data folder of its own inside `--data`, then pools them (`pool`): on the
paper protocol, the two looks together were the first collection whose smil ensemble
drove floor 1 at the paper's rates on every task (docs/results.md, "Both collections at
once"), where either alone left a goal task far below.

`--task-weights TASK=N` gives a task N times the demonstrations (in every DART iteration)
and N times the HG-DAgger runs of the others: more of a task the policy fails at, its
first runs those it would have had anyway (the same seeds).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from errors import UsageError
from sim.tasks import APPEARANCE, DOOR_RULES, TASKS, check_appearance, check_task_names
from sim.trials import cluster_interval, wilson
from trainer.config import (
    BACKBONES,
    MAX_CROP_SHIFT,
    MAX_MEMBERS,
    MAX_STEER_WEIGHT,
    PRESETS,
    TrainConfig,
    check_input_size,
)
from trainer.precision import check_precision

PROTOCOLS = {  # train floors, test floors
    "paper": ("floor3", "floor1"),
    "generated": ("generated:0-39", "floor1,floor3,generated:1000-1004"),
}
HEADLINE = ("smil", "multihead", "plain")  # trained with --train-seeds seeds; ablations once
PAPER = {  # Table II of the paper: traverse hallway, traverse classroom, to classroom, to hallway
    "smil": (0.8, 0.6, 0.7, 0.6), "multihead": (0.5, 0.3, 0.5, 0.4), "plain": (0.5, 0.3, 0.2, 0.0),
    "no_aug": (0.4, 0.3, 0.4, 0.3), "no_dropout": (0.3, 0.3, 0.5, 0.4),
    "no_env": (0.7, 0.5, 0.5, 0.5),
}
# Named plans: the settings behind a published table, so running it again is one command
# (`--recipe NAME`; a flag given beside it wins). Which variants, seeds and floors stay the
# command's own.
# docs/results/table2-paper.json: trained on floor 3, SMIL at or above the paper on floor 1;
# collected before the expert took doors square, so its expert took them the shortest way
_PUBLISHED = {"episodes": 16, "dart_iterations": 2, "dart_epochs": 2, "dagger_iterations": 2,
              "dagger_runs": 6, "epochs": 4, "size": (160, 120), "clutter": "random",
              "starts": "mixed", "members": 3, "steer_weight": 4.0, "flip_tasks": TASKS,
              "appearance": "random,wide", "doors": "shortest"}
RECIPES: dict[str, dict] = {
    "published": _PUBLISHED,
    # docs/results/table2-generated-members1-ema/: the same collection and training with one
    # network a training, saved as its weights' moving average: a third of the ensembles'
    # training (and less of their driving), and smil at the paper's rates on the generated
    # protocol (not on the paper protocol: docs/results/table2-paper-members1-ema/); its
    # tables were collected with doors taken square
    "one-network": _PUBLISHED | {"members": 1, "ema": 0.998, "doors": "square"},
}
# a recipe's fields that are its trainings' (`smil train` flags; the page's training form
# fills them in): the rest say how the experiment collects
TRAINING_FIELDS = ("epochs", "members", "steer_weight", "flip_tasks", "ema")


def training_recipe(name: str) -> dict:
    """RECIPES[name]'s training fields, as JSON."""
    recipe = RECIPES[name]
    return {k: list(v) if isinstance(v, tuple) else v for k in TRAINING_FIELDS
            if (v := recipe.get(k)) is not None}


TASK_SHORT = {"traverse_hallway": "th", "traverse_classroom": "tc", "to_classroom": "toc",
              "to_hallway": "toh"}  # in step names
EVAL_SEED = 100_000  # every checkpoint meets the same starts: the comparison is paired
# collection seed s draws its demonstrations' and HG-DAgger runs' seeds from s * COLLECT_SEED_STRIDE
# on: far apart enough that no two collections (nor the evaluation) share an episode's seed
COLLECT_SEED_STRIDE = 10_000_000
MAX_COLLECT_SEED = 1000
MAX_TASK_WEIGHT = 10


@dataclass(frozen=True)
class Plan:
    protocol: str = "paper"
    preset: str = "cpu-quick"
    variants: tuple[str, ...] = tuple(PAPER)
    train_floors: str | None = None  # a floor SPEC; None: the protocol's
    test_floors: str | None = None
    train_seeds: int = 3
    trials: int = 50
    episodes: int = 16  # per task, over all DART iterations
    # a task's demonstrations and HG-DAgger runs times its weight (tasks not named: 1)
    task_weights: dict[str, int] = field(default_factory=dict)
    dart_iterations: int = 3  # 0: one collection with the fixed executed noise below
    alpha: float = 50.0
    dart_epochs: int = 3  # of the policy each iteration's Σ̂ is estimated with
    dagger_iterations: int = 0  # HG-DAgger iterations after the demonstrations
    dagger_runs: int = 6  # per task and HG-DAgger iteration
    noise: tuple[float, float] = (0.25, 0.05)  # executed-noise standard deviations
    # of the demonstrations: fixed, random or wide (sim/appearance.py); several, comma-separated:
    # the whole collection once in each, apart, then pooled for the variants' trainings
    appearance: str = "random"
    clutter: str = "fixed"  # random: the training floors' loose obstacles rearranged (sim/clutter.py)
    starts: str = "table1"  # of the demos: table1, spread, mixed, passing (sim/spread_starts.py)
    epochs: int | None = None
    flip_tasks: tuple[str, ...] | None = None  # None: the trainer's default
    steer_balance: float = TrainConfig.steer_balance  # turns drawn more often (trainer/sampler.py)
    crop_shift_x: float = TrainConfig.crop_shift_x  # the training crop's sideways shift (trainer/config.py)
    steer_weight: float = TrainConfig.steer_weight  # the steering's share of the loss (trainer/config.py)
    ema: float = TrainConfig.ema  # weights' moving average, decay per step (0: off)
    members: int = TrainConfig.members  # networks averaged per training (trainer/ensemble.py)
    input_size: tuple[int, int] | None = None  # the networks' input (width, height); None: the preset's
    backbone: str | None = None  # the networks' convolutions (trainer/config.BACKBONES); None: the preset's
    tasks: tuple[str, ...] = TASKS  # evaluated (every task is collected and trained)
    # evaluated with the command averaged with the mirror image's (trainer/runtime.py)
    mirror_tasks: tuple[str, ...] = ()
    size: tuple[int, int] = (320, 240)
    # another collection of the same recipe: other starts, noise, looks, clutter and HG-DAgger
    # runs (0: the collection every published table was made from)
    collect_seed: int = 0
    # how the scripted expert (and HG-DAgger's safety driver) takes doors (sim/tasks.DOOR_RULES)
    doors: str = "square"
    # the variants' trainings and evaluations on a CPU: fp32 or bf16 (trainer/precision.py);
    # the collection's own policies train and drive in fp32 whatever it says, so a collection
    # is the same in either
    precision: str = "fp32"

    def __post_init__(self):
        if not self.variants:
            raise UsageError("--variants names no variant")
        if self.doors not in DOOR_RULES:
            raise UsageError(f"--doors must be one of {', '.join(DOOR_RULES)}, got {self.doors}")
        check_precision(self.precision, "--precision")
        if not 0 <= self.collect_seed <= MAX_COLLECT_SEED:
            raise UsageError(f"--collect-seed must be 0 to {MAX_COLLECT_SEED}, got {self.collect_seed}")
        check_task_names(self.mirror_tasks, "--mirror-tasks")
        for name in self.appearances:
            check_appearance(name, "--appearance")
        if len(set(self.appearances)) < len(self.appearances):
            raise UsageError(f"--appearance names a look twice: {self.appearance}")
        if not 0 <= self.ema < 1:
            raise UsageError(f"--ema is a decay per step in [0, 1), got {self.ema}")
        if not 0 <= self.crop_shift_x <= MAX_CROP_SHIFT:
            raise UsageError(f"--crop-shift-x is a fraction of the width in [0, {MAX_CROP_SHIFT}], "
                             f"got {self.crop_shift_x}")
        if not 0 < self.steer_weight <= MAX_STEER_WEIGHT:
            raise UsageError(f"--steer-weight is a weight in (0, {MAX_STEER_WEIGHT}], "
                             f"got {self.steer_weight}")
        if not 1 <= self.members <= MAX_MEMBERS:
            raise UsageError(f"--members must be 1 to {MAX_MEMBERS}, got {self.members}")
        if self.input_size:
            check_input_size(self.input_size)
        if self.backbone is not None and self.backbone not in BACKBONES:
            raise UsageError(f"--backbone must be one of {', '.join(BACKBONES)}, got {self.backbone}")
        bad = {t: w for t, w in self.task_weights.items()
               if t not in TASKS or not isinstance(w, int) or not 1 <= w <= MAX_TASK_WEIGHT}
        if bad:
            raise UsageError(f"--task-weights are whole numbers 1 to {MAX_TASK_WEIGHT} for tasks "
                             f"of {', '.join(TASKS)}, got {', '.join(f'{t}={w}' for t, w in bad.items())}")
        if self.dart_iterations and self.episodes < self.dart_iterations + 1:
            raise UsageError(f"{self.dart_iterations} DART iterations need at least "
                             f"{self.dart_iterations + 1} episodes per task (two in the first, "
                             f"whose held-out episode gives Σ̂), got {self.episodes}")

    @property
    def appearances(self) -> tuple[str, ...]:
        return tuple(self.appearance.split(","))

    @property
    def floors(self) -> tuple[str, str]:
        train, test = PROTOCOLS[self.protocol]
        return self.train_floors or train, self.test_floors or test

    @property
    def training_kind(self) -> str:
        """What the names of this plan's trainings and evaluations end with: other backbones,
        input sizes and ensembles have steps of their own, so one out folder compares them on
        one collection ("-lite-160x120-x3": ensembles of three lite networks at 160 x 120;
        "-ema0.998": the weights' moving average saved; "-bf16": trained and driven in bf16;
        "": the preset's network in fp32). Naming the
        preset's own backbone or input size is no change, so such a run reuses the preset's
        steps instead of training them again."""
        preset = PRESETS[self.preset]
        backbone = f"-{self.backbone}" if self.backbone not in (None, preset["backbone"]) else ""
        sized = self.input_size and tuple(self.input_size) != tuple(preset["input_size"])
        size = f"-{self.input_size[0]}x{self.input_size[1]}" if sized else ""
        ema = f"-ema{self.ema:g}" if self.ema else ""
        bf16 = "-bf16" if self.precision == "bf16" else ""
        return backbone + size + ema + (f"-x{self.members}" if self.members > 1 else "") + bf16

    @property
    def evaluation_kind(self) -> str:
        """What an evaluation's name adds to its training's: the tasks driven with the mirror
        image's second opinion ("-mirror-tc-toc-toh"), so they are steps of their own beside
        the plain ones."""
        if not self.mirror_tasks:
            return ""
        return "-mirror" + "".join(f"-{TASK_SHORT[t]}" for t in TASKS if t in self.mirror_tasks)

    def episodes_of(self, task: str) -> int:
        """The task's demonstrations over all DART iterations."""
        return self.episodes * self.task_weights.get(task, 1)

    def dagger_runs_of(self, task: str) -> int:
        """The task's policy runs in each HG-DAgger iteration."""
        return self.dagger_runs * self.task_weights.get(task, 1)

    def seeds_of(self, variant: str) -> list[int]:
        return list(range(self.train_seeds if variant in HEADLINE else 1))

    @property
    def collection_seed(self) -> int:
        """Where the collection's seeds start (DART iteration k: + 100,000 k; HG-DAgger:
        + DAGGER_SEED); 0 for collection seed 0, as before the seed could be chosen."""
        return self.collect_seed * COLLECT_SEED_STRIDE


@dataclass
class Steps:
    """Finished steps as JSON files; `run(name, fn)` does fn only if `name` is not done.
    Each finished step is a line on the log, so a run in the background can be followed,
    and keeps what it took (`seconds`), so a resumed run still says where the whole run's
    time went (`timing`)."""

    folder: Path
    total: int
    log: object = sys.stderr
    spent: dict[str, float] = field(default_factory=dict)  # step kind -> seconds this run
    seconds: dict[str, float | None] = field(default_factory=dict)  # step -> its time, any run
    resumed: int = 0
    done: int = 0

    def run(self, name: str, fn: Callable[[], dict]) -> dict:
        path = self.folder / f"{name}.json"
        self.done += 1
        if path.is_file():
            self.resumed += 1
            result = json.loads(path.read_text())
            self.seconds[name] = result.get("seconds")  # None: a step from before they were kept
            return result
        t = time.perf_counter()
        print(f"table2: step {self.done}/{self.total} {name} ...", file=self.log, flush=True)
        result = fn()
        took = time.perf_counter() - t
        kind = name.split("-")[0]
        self.spent[kind] = self.spent.get(kind, 0.0) + took
        self.seconds[name] = round(took, 1)
        result = result | {"seconds": round(took, 1)}
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(result))
        tmp.replace(path)  # a step is done only once its whole result is on disk
        print(f"table2: step {self.done}/{self.total} {name} done in {took:.0f} s", file=self.log,
              flush=True)
        return result

    def timing(self) -> dict:
        """The steps met so far, this run's and earlier runs': seconds per kind of step
        (collect, dagger, pool, train, eval) and in all, and how many steps kept no time."""
        kinds: dict[str, float] = {}
        for name, took in self.seconds.items():
            if took is not None:
                kind = name.split("-")[0]
                kinds[kind] = round(kinds.get(kind, 0.0) + took, 1)
        return {"seconds": kinds, "total_s": round(sum(kinds.values()), 1),
                "steps": len(self.seconds),
                "untimed_steps": sum(took is None for took in self.seconds.values())}


def run_table2(plan: Plan, data_dir: Path, out: Path, log=sys.stderr) -> dict:
    from sim.floors import parse_floor_spec

    if len(plan.appearances) > 1 and os.environ.get("SMIL_DATABASE_URL"):
        # each look's collection is a data folder with a catalog of its own, then pooled
        raise UsageError("several --appearance looks need a catalog per collection: run "
                         "without SMIL_DATABASE_URL (the catalogs are SQLite files in --data)")
    _same_plan(plan, out)
    train_spec, test_spec = plan.floors
    test_floors = parse_floor_spec(test_spec)
    # every variant's first training seed first, each driven as soon as it is trained:
    # a run stopped early has whole rows to show
    runs = sorted(((v, s) for v in plan.variants for s in plan.seeds_of(v)),
                  key=lambda r: (r[1], plan.variants.index(r[0])))
    collect = list(_collect_steps(plan, data_dir, train_spec, out, log))
    steps = Steps(out / "steps", len(collect) + len(runs) * (1 + len(test_floors)), log)
    started = time.perf_counter()
    for name, fn in collect:
        steps.run(name, fn)
    collection = [_without_time(json.loads((out / "steps" / f"{n}.json").read_text()))
                  for n, _ in collect]  # each step's time is in the table's `time`
    trials: list[dict] = []
    labels = [f.label for f in test_floors]
    # other sizes' and ensembles' steps are their own: one out folder compares them on one collection
    kind = plan.training_kind
    for i, (variant, seed) in enumerate(runs):
        resumed = steps.resumed
        ckpt = out / "checkpoints" / f"{variant}-{seed}{kind}.safetensors"
        steps.run(f"train-{variant}-{seed}{kind}",
                  lambda v=variant, s=seed, c=ckpt: _train(plan, data_dir, train_spec, v, s, c))
        for floor in test_floors:
            name = f"eval-{variant}-{seed}{kind}{plan.evaluation_kind}-{floor.name}"
            r = steps.run(name, lambda c=ckpt, f=floor, n=name:
                          _evaluate(plan, data_dir, c, f, log, out / "traces", n))
            trials += [t | {"variant": variant, "train_seed": seed, "floor": floor.label}
                       for t in r["trials"]]
        # the table so far after every training newly driven (readable while a long run goes
        # on), and at the end; a resumed run does not redraw it for steps it only read
        if steps.resumed - resumed < 1 + len(test_floors) or i == len(runs) - 1:
            table = table_so_far(plan, train_spec, labels, trials, len(runs))
            table["collection"] = collection
            table["time"] = steps.timing()
            _write_table(table, out)
    spent = ", ".join(f"{k} {v:.0f} s" for k, v in sorted(steps.spent.items())) or "nothing"
    print(f"table2: {steps.resumed} steps were already done; this run spent {spent} "
          f"({time.perf_counter() - started:.0f} s in all); {_time_clause(steps.timing())}; "
          f"tables in {out}", file=log)
    return table


# each training has steps of its own (Plan.training_kind)
SHARED_ACROSS_PLANS = ("variants", "train_seeds", "members", "input_size", "backbone", "ema",
                       "mirror_tasks", "precision")
# Fields a plan file written before they existed lacks, with what such a run did then.
BEFORE_THEY_EXISTED = {"steer_balance": 0.0, "crop_shift_x": 0.08, "steer_weight": 1.0,
                       "dagger_iterations": 0, "dagger_runs": 6, "clutter": "fixed", "ema": 0.0,
                       "starts": "table1", "members": 1, "input_size": None, "backbone": None,
                       "task_weights": {}, "mirror_tasks": [], "collect_seed": 0,
                       "doors": "square", "precision": "fp32"}


def _same_plan(plan: Plan, out: Path) -> None:
    """Finished steps belong to one plan: resuming with another would mix two runs. The
    variants and training seeds may change (more of them, or fewer: their steps stand
    alone); anything that changes the data or the trials may not."""
    path = out / "plan.json"
    mine = json.loads(json.dumps(asdict(plan)))
    if path.is_file():
        theirs = {**BEFORE_THEY_EXISTED, **json.loads(path.read_text())}
        changed = sorted(k for k in mine.keys() | theirs.keys()
                         if k not in SHARED_ACROSS_PLANS and mine.get(k) != theirs.get(k))
        if changed:
            raise UsageError(f"{out} holds a run of another plan (it differs in "
                             f"{', '.join(changed)}); give a new --out, or the same arguments to "
                             "resume it")
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(mine, indent=1) + "\n")


def _collect_steps(plan: Plan, data_dir: Path, spec: str, out: Path, log):
    """(name, fn) of the collection's steps: one per DART iteration, or one fixed-noise one;
    then one per HG-DAgger iteration. With several appearances, that whole collection once
    in each, in a data folder of its own inside `data_dir` (its own DART noise, its own
    HG-DAgger policies; the same seeds, so the same starts seen in other looks), then a
    `pool` step that makes `data_dir` hold them all for the variants' trainings."""
    if len(plan.appearances) == 1:
        yield from _one_collection(plan, data_dir, spec, out, "", log)
        return
    for look in plan.appearances:
        for name, fn in _one_collection(replace(plan, appearance=look), data_dir / look, spec,
                                        out, f"{look}-", log):
            yield name, lambda fn=fn, look=look: fn() | {"appearance": look}
    yield "pool", lambda: _pool(data_dir, [data_dir / look for look in plan.appearances], log)


def _one_collection(plan: Plan, data_dir: Path, spec: str, out: Path, prefix: str, log):
    if plan.dart_iterations == 0:
        yield f"collect-{prefix}".rstrip("-"), lambda: _collect_fixed(plan, data_dir, spec, log)
    else:
        for k, n in enumerate(dart_split(plan)):
            yield f"collect-{prefix}{k}", lambda k=k, n=n: _collect_dart(plan, data_dir, spec, out,
                                                                          k, n, log)
    for k in range(1, plan.dagger_iterations + 1):
        yield f"dagger-{prefix}{k}", lambda k=k: _collect_corrections(plan, data_dir, spec, out,
                                                                       k, prefix, log)


def _pool(data_dir: Path, sources: list[Path], log) -> dict:
    from storage.datadir import DataDir

    pool = DataDir(data_dir)
    rebuilt = pool.pool_from([DataDir(s) for s in sources])
    kept = len(pool.catalog.episodes(deleted=False))
    print(f"table2: pooled {kept} episodes of {', '.join(s.name for s in sources)} "
          f"({rebuilt.episodes - kept} set aside)", file=log)
    return {"pooled": [s.name for s in sources], "episodes": kept,
            "set_aside": rebuilt.episodes - kept, "skipped": rebuilt.skipped}


def dart_split(plan: Plan) -> list[dict[str, int]]:
    """Each DART iteration's demonstrations of each task: a task's `episodes_of` spread as
    evenly as whole episodes allow, the earlier iterations getting the remainder."""
    from app.dart_loop import split_episodes

    split = {t: split_episodes(plan.episodes_of(t), plan.dart_iterations) for t in TASKS}
    return [{t: split[t][k] for t in TASKS} for k in range(plan.dart_iterations)]


def _collect_dart(plan: Plan, data_dir: Path, spec: str, out: Path, k: int,
                  episodes: dict[str, int], log) -> dict:
    """DART iteration k; for all but the last, Σ_α for the next from a short training."""
    from app.collection import load_spec
    from app.dart_loop import DartPlan, collect_iteration, estimate_iteration
    from storage.datadir import DataDir

    data = DataDir(data_dir)
    dart = DartPlan(iterations=plan.dart_iterations, episodes=episodes, alpha=plan.alpha,
                    preset=plan.preset, epochs=plan.dart_epochs, size=plan.size,
                    appearance=plan.appearance, clutter=plan.clutter, starts=plan.starts,
                    seed=plan.collection_seed, doors=plan.doors)
    result = collect_iteration(data, load_spec(spec, data_dir / "maps", log), dart, k, log)
    if k + 1 < plan.dart_iterations:
        est = estimate_iteration(data, dart, k, progress=False)
        result["estimate"] = {key: est[key] for key in ("val_loss", "horizon", "trace_hat",
                                                        "trace_alpha", "sigma_alpha")}
        print(f"table2: DART {k}: T {est['horizon']:.0f} steps, tr Σ̂ {est['trace_hat']:.4f}, "
              f"tr Σ_α {est['trace_alpha']:.4f} for iteration {k + 1}", file=log)
    return result


def _collect_fixed(plan: Plan, data_dir: Path, spec: str, log) -> dict:
    from app.collection import collect_episodes, load_spec, noise_settings, set_aside
    from storage.datadir import DataDir

    data = DataDir(data_dir)  # a collection cut short starts again on a clean slate of its own
    set_aside(data, [e.id for e in data.catalog.episodes(deleted=None)], "table2", log)
    counts = collect_episodes(data, load_spec(spec, data_dir / "maps", log),
                              {t: plan.episodes_of(t) for t in TASKS}, TASKS,
                              noise_settings(plan.noise), seed=plan.collection_seed, size=plan.size,
                              appearance=plan.appearance, log=log, clutter=plan.clutter,
                              starts=plan.starts, doors=plan.doors)
    return {"episodes": sum(counts.values()), "outcomes": counts}


DAGGER_SEED = 1_000_000  # iteration k's starts: DaggerPlan.seed_of(k) from here (none of DART's)


def _collect_corrections(plan: Plan, data_dir: Path, spec: str, out: Path, k: int, prefix: str,
                         log) -> dict:
    """HG-DAgger iteration k: a smil policy trained on everything so far drives under the
    expert's watch. Episodes a cut-short attempt at k left are set aside first."""
    from app.checkpoints import checkpoint_path, new_id, register_checkpoint
    from app.collection import load_spec, set_aside
    from app.dagger_loop import DaggerPlan, drive_under_watch, iteration_row
    from storage.datadir import DataDir

    data = DataDir(data_dir)
    kept = {e for j in range(1, k)
            for e in json.loads((out / "steps" / f"dagger-{prefix}{j}.json").read_text())["episode_ids"]}
    set_aside(data, [e.id for e in data.catalog.episodes() if e.mode == "autonomous" and e.id not in kept],
              f"DAgger {k}", log)
    checkpoint_id = new_id(f"table2-dagger{k}")
    path = checkpoint_path(data, checkpoint_id)
    path.parent.mkdir(parents=True, exist_ok=True)
    # one network of the preset's in fp32, flipping what the trainer flips, whatever --members,
    # --input-size, --backbone, --ema, --flip-tasks and --precision say: the collection, and so every
    # variant's and ensemble's demonstrations, stay those of the plan without them
    metrics = _train(replace(plan, input_size=None, members=1, backbone=None, flip_tasks=None,
                             ema=0.0, precision="fp32"),
                     data_dir, spec, "smil", plan.collect_seed, path)["metrics"]
    register_checkpoint(data, path, "trained", checkpoint_id)
    dagger = DaggerPlan(iterations=plan.dagger_iterations + 1,
                        episodes={t: plan.dagger_runs_of(t) for t in TASKS},
                        preset=plan.preset, size=plan.size, appearance=plan.appearance,
                        clutter=plan.clutter, seed=plan.collection_seed + DAGGER_SEED,
                        doors=plan.doors)
    episodes = drive_under_watch(data, load_spec(spec, data_dir / "maps", log), dagger, k,
                                 checkpoint_id, dagger.seed_of(k), log)
    row = iteration_row(k, checkpoint_id, None, episodes)
    row.id = next((r.id for r in data.catalog.dagger_iterations() if r.iteration == k), None)
    row = data.catalog.put(row)  # the page's DART panel shows the iterations (an attempt's replaced)
    summary = {key: getattr(row, key) for key in ("iteration", "checkpoint_id", "episodes", "frames",
                                                  "interventions", "interventions_per_minute",
                                                  "autonomy", "success_rate")}
    print(f"table2: DAgger {k}: {row.interventions} interventions "
          f"({row.interventions_per_minute or 0:.1f} a minute), autonomy {row.autonomy or 0:.0%}",
          file=log)
    return summary | {"val_loss": metrics.get("val_loss"), "episode_ids": [e.id for e in episodes]}


def _train(plan: Plan, data_dir: Path, spec: str, variant: str, seed: int, ckpt: Path) -> dict:
    from sim.floors import floor_names
    from sim.tasks import ENVIRONMENTS
    from storage.datadir import DataDir
    from storage.training_view import Selection, training_view
    from trainer.config import make_config
    from trainer.ensemble import train_members

    cfg = make_config(variant, plan.preset, epochs=plan.epochs, seed=seed, flip_tasks=plan.flip_tasks,
                      steer_balance=plan.steer_balance, crop_shift_x=plan.crop_shift_x,
                      steer_weight=plan.steer_weight,
                      ema=plan.ema, members=plan.members,
                      input_size=plan.input_size, backbone=plan.backbone,
                      cpu_precision=plan.precision)
    data = DataDir(data_dir)
    selection = Selection(maps=floor_names(spec))
    view = training_view(data, selection, cfg.input_size, ENVIRONMENTS, cfg.val_fraction, seed)
    result = train_members(view, cfg, ckpt)
    return {"checkpoint": str(result.checkpoint), "metrics": result.metrics}


def _evaluate(plan: Plan, data_dir: Path, ckpt: Path, floor, log, traces: Path, name: str) -> dict:
    """The checkpoint driven on one test floor; traces/NAME-TASK.png shows every trial's path."""
    from tqdm import tqdm

    from sim.env import as_world
    from sim.topdown import save_traces
    from trainer.evaluate import evaluate
    from trainer.runtime import PolicyRuntime

    world = as_world(floor.load(cache=data_dir / "maps"))
    with tqdm(total=plan.trials * len(plan.tasks), desc=f"drive {floor.name}", unit="trial",
              file=log, disable=None) as bar:
        results = evaluate(PolicyRuntime.load(ckpt, mirror_tasks=plan.mirror_tasks,
                                               precision=plan.precision), world,
                           plan.trials, EVAL_SEED, plan.tasks,
                           camera=plan.size, on_done=lambda _r: bar.update())
    save_traces(world.spec, results, traces, name)
    return {"trials": [{"task": r.task, "seed": r.seed, "success": r.success,
                        "duration_s": round(r.duration_s, 3), "failure": r.failure_reason}
                       for r in results]}


def _write_table(table: dict, out: Path) -> None:
    from app.experiment_figure import duration_figure

    out.mkdir(parents=True, exist_ok=True)
    for path, text in ((out / "table2.json", json.dumps(table, indent=1) + "\n"),
                       (out / "table2.md", table_markdown(table))):
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(path)  # a reader never sees half a table
    duration_figure(table, out / "fig4-durations.png")


def table_so_far(plan: Plan, train_spec: str, test_floors: list[str], trials: list[dict],
                 planned: int) -> dict:
    """The table of the trainings driven so far (every one of the plan's, at the end of a
    run): the variants with trials, each with the seeds it was driven with."""
    driven = {(t["variant"], t["train_seed"]) for t in trials}
    with_trials = {v for v, _ in driven}
    shown = replace(plan, variants=tuple(v for v in plan.variants if v in with_trials))
    table = summarize_table(shown, train_spec, test_floors, trials)
    table["trainings_driven"] = [len(driven), planned]
    return table


def trial_cell(rows: list[dict]) -> dict:
    """One cell of a table from its trials (`success`, `duration_s`, and `floor` and
    `train_seed`, the clusters of the interval over floors and seeds): rate, Wilson interval,
    durations."""
    n, k = len(rows), sum(r["success"] for r in rows)
    d = [r["duration_s"] for r in rows]
    mean = sum(d) / n if n else 0.0
    std = math.sqrt(sum((x - mean) ** 2 for x in d) / n) if n else 0.0
    out = {"rate": round(k / n, 4) if n else 0.0, "ci95": list(wilson(k, n)), "trials": n,
           "mean_duration_s": round(mean, 2), "std_duration_s": round(std, 2)}
    counts: dict[tuple, list[int]] = {}
    for r in rows:
        c = counts.setdefault((r["floor"], r["train_seed"]), [0, 0])
        c[0] += bool(r["success"])
        c[1] += 1
    clustered = cluster_interval({key: tuple(c) for key, c in counts.items()})
    if clustered is not None:  # trials are not independent across a floor or a run
        out["ci95_floors_seeds"] = list(clustered)
    return out


def summarize_table(plan: Plan, train_spec: str, test_floors: list[str], trials: list[dict]) -> dict:
    """The table2.json of docs/architecture.md: `variants` pools the test floors; `per_floor` keeps them."""
    variants = {v: {t: trial_cell([r for r in trials if r["variant"] == v and r["task"] == t])
                    for t in plan.tasks} for v in plan.variants}
    per_floor = {f: {v: {t: trial_cell([r for r in trials if r["variant"] == v and r["task"] == t
                                  and r["floor"] == f]) for t in plan.tasks}
                     for v in plan.variants} for f in test_floors}

    def seeds(v: str) -> list[int]:  # driven, or (a table of no trials yet) planned
        return sorted({r["train_seed"] for r in trials if r["variant"] == v}) or plan.seeds_of(v)

    per_seed = {v: {str(s): {t: trial_cell([r for r in trials if r["variant"] == v and r["task"] == t
                                      and r["train_seed"] == s])["rate"] for t in plan.tasks}
                     for s in seeds(v)} for v in plan.variants}
    return {"protocol": plan.protocol, "preset": plan.preset, "trials_per_floor": plan.trials,
            "train_seeds": plan.train_seeds, "train_floors": [train_spec], "test_floors": test_floors,
            "variants": variants, "per_floor": per_floor, "per_train_seed": per_seed,
            "paper": {v: dict(zip(TASKS, PAPER[v])) for v in plan.variants if v in PAPER},
            "goal": goal_check(variants), "plan": asdict(plan)}


def goal_check(variants: dict[str, dict[str, dict]]) -> dict[str, dict[str, bool]]:
    """The issue's goal per task, read from the pooled cells: smil at or above the paper's
    SMIL (by its rate, and by the lower end of its Wilson interval), and smil above multihead
    above plain (by rate, and with the intervals apart), the order only where all three ran."""
    goal: dict[str, dict[str, bool]] = {}
    for task in next(iter(variants.values()), {}):
        entry: dict[str, bool] = {}
        if "smil" in variants:
            paper, cell = PAPER["smil"][TASKS.index(task)], variants["smil"][task]
            entry["smil_at_paper"] = cell["rate"] >= paper
            entry["smil_at_paper_lower_end"] = cell["ci95"][0] >= paper
        if all(v in variants for v in HEADLINE):
            cells = [variants[v][task] for v in HEADLINE]
            pairs = list(zip(cells, cells[1:]))
            entry["ordered"] = all(a["rate"] > b["rate"] for a, b in pairs)
            entry["ordered_apart"] = all(a["ci95"][0] > b["ci95"][1] for a, b in pairs)
        if entry:
            goal[task] = entry
    return goal


# each look of the demonstrations, said once for the sentence of one look and of several
LOOKS_SAID = {"fixed": "the training floors' own looks",
              "random": "a look with a third of the training floors' materials recoloured",
              "wide": "a look with every material of the training floors recoloured and repatterned",
              "any": "a look with every material of the training floors recoloured (from the "
                     "whole colour range) and repatterned"}
assert set(LOOKS_SAID) == set(APPEARANCE)  # a new look is named in the sentence too

# where the goal tasks' demonstrations started, where not at the Table I starts (sim/spread_starts.py)
STARTS_CLAUSES = {
    "spread": "the goal tasks' demonstrations started anywhere in their start region near the goal",
    "mixed": "half the goal tasks' demonstrations started at the Table I starts, half anywhere in "
             "their start region near the goal (by the seed's parity)",
    "passing": "half the goal tasks' demonstrations started at the Table I starts, half (drawn "
               "per demonstration) in their start region near the goal, to_classroom's driving "
               "past a side opening on the floors that have one",
}


# how the expert took doors, where not square in and out (sim/expert.py)
DOORS_CLAUSES = {"shortest": "the expert taking doors the shortest way (no square-door rule)",
                 "square-in": "the expert taking doors square into a classroom and the shortest "
                              "way out"}


def _plan_clauses(plan: dict) -> list[str]:
    """What the table's sentence says of a plan that is not the preset's."""
    clauses = []
    if plan.get("dart_iterations", Plan.dart_iterations) == 0:
        steer, throttle = plan.get("noise", Plan.noise)
        clauses.append(f"every demonstration driven with a fixed executed noise (σ {steer:g} in "
                       f"steering, {throttle:g} in throttle) instead of DART iterations")
    looks = plan.get("appearance", "random").split(",")
    if len(looks) > 1:
        said = "; ".join(f"{look}: {LOOKS_SAID[look]}" for look in looks)
        clauses.append(f"the whole collection made once in each look of {', '.join(looks)} "
                       f"({said}) and pooled")
    elif looks != ["random"]:  # the default's is not said
        clauses.append(f"each demonstration seen in {LOOKS_SAID[looks[0]]}")
    if (starts := plan.get("starts", Plan.starts)) in STARTS_CLAUSES:
        clauses.append(STARTS_CLAUSES[starts])
    if (members := plan.get("members", 1)) > 1:
        clauses.append(f"each training an ensemble of {members} networks trained apart, their "
                       "commands averaged")
    if epochs := plan.get("epochs"):  # None: the preset's
        clauses.append(f"{epochs} epochs a training")
    if ema := plan.get("ema"):
        clauses.append(f"each network saved as its weights' moving average (decay {ema:g} a step)")
    if size := plan.get("input_size"):
        clauses.append(f"the networks' input {size[0]} × {size[1]}")
    if backbone := plan.get("backbone"):
        clauses.append(f"the {backbone} backbone")
    if (shift := plan.get("crop_shift_x", TrainConfig.crop_shift_x)) != TrainConfig.crop_shift_x:
        clauses.append(f"the training crop shifted sideways by up to {100 * shift:.0f} %" if shift
                       else "the training crop not shifted sideways")
    if (weight := plan.get("steer_weight", TrainConfig.steer_weight)) != TrainConfig.steer_weight:
        clauses.append(f"the steering's error counted {weight:g} times the throttle's in the loss")
    if (flip := plan.get("flip_tasks")) is not None:  # None: the trainer's default
        flip = tuple(flip)
        clauses.append("every task's training images mirrored" if flip == TASKS else
                       f"the training images of {', '.join(flip)} mirrored" if flip else
                       "no training image mirrored")
    if collect_seed := plan.get("collect_seed"):
        clauses.append(f"collection seed {collect_seed} (another collection of the same recipe)")
    if (doors := plan.get("doors", Plan.doors)) in DOORS_CLAUSES:
        clauses.append(DOORS_CLAUSES[doors])
    if weights := plan.get("task_weights"):
        clauses.append("demonstrations and HG-DAgger runs weighted "
                       + ", ".join(f"{t} × {w}" for t, w in weights.items()))
    if mirror := plan.get("mirror_tasks"):
        clauses.append(f"driven with the command of {_spoken_list(list(mirror))} averaged with "
                       "the mirror image's")
    if plan.get("precision", "fp32") == "bf16":
        clauses.append("the variants trained and driven in bf16 mixed precision")
    return clauses


def _spoken_list(names: list[str]) -> str:
    return " and ".join(filter(None, [", ".join(names[:-1]), names[-1]]))


def _seeds_clause(table: dict) -> str:
    """How many training seeds each variant in the table had, read from its per-seed rows
    (so the rule of Plan.seeds_of lives in one place): variants with as many are named together."""
    by_count: dict[int, list[str]] = {}
    for v in table["variants"]:
        by_count.setdefault(len(table["per_train_seed"][v]), []).append(v)
    return "; ".join(f"{n} for {_spoken_list(names)}" for n, names in by_count.items())


def _goal_lines(table: dict) -> list[str]:
    """One line a task saying how table['goal'] was met (empty for a table written before it)."""
    cells, lines = table["variants"], []
    for task, goal in table.get("goal", {}).items():
        said = []
        if "smil_at_paper" in goal:
            rate, low = cells["smil"][task]["rate"], cells["smil"][task]["ci95"][0]
            paper = table["paper"]["smil"][task]
            said.append(f"smil {100 * rate:.0f} % against the paper's {100 * paper:.0f} %: "
                        + ("at or above it, the interval's lower end too" if goal["smil_at_paper_lower_end"]
                           else f"at or above it, the interval's lower end ({100 * low:.0f} %) not"
                           if goal["smil_at_paper"] else "below it"))
        if "ordered" in goal:
            said.append(" / ".join(f"{v} {100 * cells[v][task]['rate']:.0f}" for v in HEADLINE)
                        + " %: " + ("in that order, the intervals apart" if goal["ordered_apart"]
                                    else "in that order, the intervals overlapping" if goal["ordered"]
                                    else "not in that order"))
        lines.append(f"- {task}: " + "; ".join(said))
    return lines


def _floor_rows(table: dict, tasks: list[str]) -> list[str]:
    rows = [f"| {floor} | {v} | " + " | ".join(f"{100 * cells[t]['rate']:.0f}" for t in tasks) + " |"
            for floor, by_variant in table.get("per_floor", {}).items()
            for v, cells in by_variant.items()]
    return ["| floor | variant | " + " | ".join(tasks) + " |", "|---|---|" + "---|" * len(tasks),
            *rows] if rows else []


def _without_time(step: dict) -> dict:
    return {k: v for k, v in step.items() if k != "seconds"}


def _time_clause(timing: dict) -> str:
    """Where the whole run's time went, over every run that made its steps."""
    kinds = ", ".join(f"{k} {_minutes(v)}" for k, v in timing["seconds"].items())
    untimed = timing["untimed_steps"]
    return (f"the whole run's steps took {_minutes(timing['total_s'])} ({kinds or 'nothing timed'}"
            + (f"; {untimed} of {timing['steps']} steps from before step times were kept"
               if untimed else "") + ")")


def _minutes(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    h, m = divmod(round(seconds / 60), 60)
    return f"{h} h {m} min" if h else f"{m} min"


def table_markdown(table: dict) -> str:
    driven, planned = table.get("trainings_driven", (0, 0))
    tasks = list(next(iter(table["variants"].values())))
    head = "| variant | " + " | ".join(tasks) + " |\n|---|" + "---|" * len(tasks) + "\n"
    rows = []
    for v, cells in table["variants"].items():
        paper = table["paper"].get(v, {})
        rows.append(f"| {v} | " + " | ".join(
            f"{100 * c['rate']:.0f} % [{100 * c['ci95'][0]:.0f}, {100 * c['ci95'][1]:.0f}]"
            + (f" {{{100 * c['ci95_floors_seeds'][0]:.0f}, {100 * c['ci95_floors_seeds'][1]:.0f}}}"
               if "ci95_floors_seeds" in c else "")
            + (f" (paper {100 * paper[t]:.0f} %)" if t in paper else "")
            for t, c in cells.items()) + " |")
    seeds = [f"- {v}: " + "; ".join(f"seed {s} " + " / ".join(f"{100 * r:.0f}" for r in rates.values())
                                   + " %" for s, rates in by_seed.items())
             for v, by_seed in table.get("per_train_seed", {}).items() if len(by_seed) > 1]
    corrections = [f"- DAgger {c['iteration']}" + (f" ({c['appearance']})" if "appearance" in c else "")
                   + f": {c['episodes']} runs, {c['interventions']} interventions "
                   f"({c['interventions_per_minute'] or 0:.1f} a minute), autonomy {c['autonomy'] or 0:.0%}"
                   for c in table.get("collection", []) if "interventions" in c]
    notes = "".join(f"\n{title}\n\n" + "\n".join(lines) + "\n" for title, lines in (
        ("Against the paper, pooled over the test floors:", _goal_lines(table)),
        (f"Per test floor (% of the trials, {table['trials_per_floor']} a training seed):",
         _floor_rows(table, tasks)),
        ("Per training seed (pooled over the test floors):", seeds),
        ("HG-DAgger iterations of the collection (the expert as safety driver on the training "
         "floors):", corrections)) if lines)
    return (f"# Table II, protocol {table['protocol']} ({table['preset']})\n\n"
            f"Trained on {', '.join(table['train_floors'])}; tested on "
            f"{', '.join(table['test_floors'])}; {table['trials_per_floor']} trials per task and "
            f"floor, training seeds: {_seeds_clause(table)}"
            + "".join(f", {clause}" for clause in _plan_clauses(table.get("plan", {}))) + ".\n"
            "Success rate over trials and training seeds [95 % Wilson interval over trials] "
            "{95 % interval over floors and training seeds, a cluster bootstrap: the one to "
            "quote when trials on a floor end alike}.\n\n"
            + (f"So far {driven} of {planned} trainings trained and driven: the run goes on, "
               "or was stopped (the same command resumes it).\n\n" if driven < planned else "")
            + head + "\n".join(rows) + "\n" + notes
            + (f"\nTime: {_time_clause(table['time'])}.\n" if "time" in table else ""))
