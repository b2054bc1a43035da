"""Each training's floor-1 rates and the rates pooled by recipe (the name less its training
seed: smil-random, smil-wide, smil-wide-e8, multihead-wide, ...), with 95 % Wilson
intervals, from this folder's NAME-S.eval.json (50 trials a task each), from the
repository root:
    PYTHONPATH=. .venv/bin/python docs/results/table2-paper-mixed-x3-lite-16/wide/pool.py
"""

import json
from pathlib import Path

from sim.trials import wilson

HERE = Path(__file__).parent

pooled: dict[str, list[dict]] = {}
for path in sorted(HERE.glob("*-[0-9].eval.json")):
    name = path.name.removesuffix(".eval.json")
    tasks = json.loads(path.read_text())["tasks"]
    print(f"{name:20s}", " ".join(f"{100 * t['success_rate']:4.0f}" for t in tasks.values()))
    pooled.setdefault(name.rsplit("-", 1)[0], []).append(tasks)
for recipe, trainings in sorted(pooled.items()):
    cells = []
    for task in trainings[0]:
        k = sum(round(t[task]["success_rate"] * t[task]["trials"]) for t in trainings)
        n = sum(t[task]["trials"] for t in trainings)
        lo, hi = wilson(k, n)
        cells.append(f"{100 * k / n:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]")
    print(f"{recipe} ({len(trainings)} trainings):", " | ".join(cells))
