"""Each training's floor-1 rates and the rates pooled by steering weight, with 95 % Wilson
intervals, from this folder's smil-S-wW.eval.json (seeds 0 and 1 at weight 1 are session 21's
../crop/eval-smil-{0,1}-x0.08.json, the same trainings), from the repository root:
    PYTHONPATH=. .venv/bin/python docs/results/table2-paper-mixed-x3-lite-16/steer-weight/pool.py
"""

import json
import sys
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent))
from pooled import pooled_cells  # noqa: E402

runs = {f.stem.removesuffix(".eval"): f for f in sorted(HERE.glob("smil-*-w*.eval.json"))}
runs |= {f"smil-{s}-w1": HERE.parent / "crop" / f"eval-smil-{s}-x0.08.json" for s in (0, 1)}
pooled: dict[str, list[dict]] = {}
for name, path in sorted(runs.items()):
    tasks = json.loads(path.read_text())["tasks"]
    print(f"{name:12s}", " ".join(f"{100 * t['success_rate']:4.0f}" for t in tasks.values()))
    pooled.setdefault(name.split("-w")[1], []).append(tasks)
for weight, trainings in sorted(pooled.items(), key=lambda kv: float(kv[0])):
    print(f"weight {weight} ({len(trainings)} trainings):", " | ".join(pooled_cells(trainings)))
