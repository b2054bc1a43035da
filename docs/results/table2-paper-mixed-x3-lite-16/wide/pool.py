"""Each training's floor-1 rates and the rates pooled by recipe (the name less its training
seed: smil-random, smil-wide, smil-wide-e8, multihead-wide, ...), with 95 % Wilson
intervals, from this folder's NAME-S.eval.json (50 trials a task each), from the
repository root:
    PYTHONPATH=. .venv/bin/python docs/results/table2-paper-mixed-x3-lite-16/wide/pool.py
"""

import json
import sys
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent))
from pooled import pooled_cells  # noqa: E402

pooled: dict[str, list[dict]] = {}
for path in sorted(HERE.glob("*-[0-9].eval.json")):
    name = path.name.removesuffix(".eval.json")
    tasks = json.loads(path.read_text())["tasks"]
    print(f"{name:20s}", " ".join(f"{100 * t['success_rate']:4.0f}" for t in tasks.values()))
    pooled.setdefault(name.rsplit("-", 1)[0], []).append(tasks)
for recipe, trainings in sorted(pooled.items()):
    print(f"{recipe} ({len(trainings)} trainings):", " | ".join(pooled_cells(trainings)))
