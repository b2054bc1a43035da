"""Pool the evaluation steps of several `smil experiment table2` out folders: per training
its rates, then per task the rate over all of them with its Wilson interval over trials,
its cluster-bootstrap interval over (folder, training) and the failures' kinds, each cell
as the experiment's tables make it (app/experiment.trial_cell).

    PYTHONPATH=. .venv/bin/python docs/results/pool_evals.py OUT [OUT ...]
    PAT='eval-smil-?-ema0.998-floor1.json' ... (which step files; default every eval-*.json)
"""
import glob
import json
import os
import sys
from collections import Counter

from app.experiment import trial_cell
from sim.tasks import TASKS

rows: list[dict] = []  # every trial, its folder and step file the clusters of the interval
for folder in sys.argv[1:]:
    for path in sorted(glob.glob(os.path.join(folder, "steps", os.environ.get("PAT", "eval-*.json")))):
        step = json.load(open(path))
        mine = [{**t, "floor": folder, "train_seed": path} for t in step["trials"]]
        rates = [trial_cell([t for t in mine if t["task"] == task])["rate"] for task in TASKS]
        print(f"{path}: {' / '.join(f'{100 * r:.0f}' for r in rates)} % ({step['seconds']:.0f} s)")
        rows += mine
for task in TASKS:
    trials = [t for t in rows if t["task"] == task]
    cell = trial_cell(trials)
    lo, hi = cell["ci95"]
    spread = cell.get("ci95_floors_seeds")  # none: one training
    spread = f" {{{100 * spread[0]:.0f}, {100 * spread[1]:.0f}}}" if spread else ""
    failures = Counter(t["failure"] for t in trials if not t["success"])
    print(f"{task}: {100 * cell['rate']:.0f} [{100 * lo:.0f}, {100 * hi:.0f}]{spread} "
          f"failures {dict(failures)}")
