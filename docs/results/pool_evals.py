"""Pool the evaluation steps of several `smil experiment table2` out folders: per training
its rates, then per task the rate over all of them with its Wilson interval over trials,
its cluster-bootstrap interval over (folder, training) and the failures' kinds.

    PYTHONPATH=. .venv/bin/python docs/results/pool_evals.py OUT [OUT ...]
    PAT='eval-smil-?-ema0.998-floor1.json' ... (which step files; default every eval-*.json)
"""
import glob
import json
import os
import sys
from collections import Counter, defaultdict

from sim.tasks import TASKS
from sim.trials import cluster_interval, wilson

counts: dict[str, dict] = defaultdict(dict)  # task -> {(folder, file): (successes, trials)}
failures: dict[str, Counter] = defaultdict(Counter)
for folder in sys.argv[1:]:
    for path in sorted(glob.glob(os.path.join(folder, "steps", os.environ.get("PAT", "eval-*.json")))):
        step, row = json.load(open(path)), []
        for task in TASKS:
            trials = [t for t in step["trials"] if t["task"] == task]
            wins = sum(t["success"] for t in trials)
            counts[task][(folder, path)] = (wins, len(trials))
            failures[task].update(t["failure"] for t in trials if not t["success"])
            row.append(f"{100 * wins / len(trials):.0f}")
        print(f"{path}: {' / '.join(row)} % ({step['seconds']:.0f} s)")
for task in TASKS:
    wins = sum(w for w, _ in counts[task].values())
    n = sum(k for _, k in counts[task].values())
    (lo, hi), cluster = wilson(wins, n), cluster_interval(counts[task])  # None: one training
    spread = f" {{{100 * cluster[0]:.0f}, {100 * cluster[1]:.0f}}}" if cluster else ""
    print(f"{task}: {100 * wins / n:.0f} [{100 * lo:.0f}, {100 * hi:.0f}]{spread} "
          f"failures {dict(failures[task])}")
