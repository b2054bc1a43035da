"""Drive a `smil experiment table2` run's checkpoints again in another precision and pair
every trial with the run's own (the same starts: the experiment's EVAL_SEED): per
checkpoint and floor the two rates, how many trials ended alike, and the seconds each took.

    PYTHONPATH=. .venv/bin/python docs/results/paired_precision.py OUT DATA bf16 smil-0-ema0.998 [...]

OUT/steps/eval-NAME-FLOOR.json are the run's trials, OUT/checkpoints/NAME.safetensors its
checkpoints, DATA/maps its floors (FLOORS=SPEC: only those); prints one line a floor and
one a checkpoint, and a JSON summary last.
"""
import json
import os
import sys
import time
from pathlib import Path

from app.experiment import EVAL_SEED
from sim.env import as_world
from sim.floors import parse_floor_spec
from trainer.evaluate import evaluate
from trainer.runtime import PolicyRuntime

out, data, precision, names = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3], sys.argv[4:]
plan = json.loads((out / "plan.json").read_text())
floors = parse_floor_spec(os.environ.get("FLOORS") or plan["test_floors"]
                          or "floor1,floor3,generated:1000-1004")
summary = {}
for name in names:
    runtime = PolicyRuntime.load(out / "checkpoints" / f"{name}.safetensors", precision=precision)
    pairs = []
    for floor in floors:
        theirs = json.loads((out / "steps" / f"eval-{name}-{floor.name}.json").read_text())
        world = as_world(floor.load(cache=data / "maps"))
        started = time.perf_counter()
        mine = evaluate(runtime, world, plan["trials"], EVAL_SEED, tuple(plan["tasks"]),
                        camera=tuple(plan["size"]))
        seconds = time.perf_counter() - started
        before = {(t["task"], t["seed"]): t["success"] for t in theirs["trials"]}
        here = [(before[r.task, r.seed], r.success) for r in mine]
        pairs += here
        alike = sum(a == b for a, b in here)
        print(f"{name} {floor.name}: {sum(a for a, _ in here)} -> {sum(b for _, b in here)} of "
              f"{len(here)} reached, {alike} alike; {theirs['seconds']:.0f} -> {seconds:.0f} s",
              flush=True)
    summary[name] = {"trials": len(pairs), "before": sum(a for a, _ in pairs),
                     "after": sum(b for _, b in pairs), "alike": sum(a == b for a, b in pairs)}
    print(f"{name}: {summary[name]}", flush=True)
print(json.dumps(summary))
