"""How well does a training config fit the steering? R^2 per task on train and val frames.

The script behind fit.jsonl (session 21), run from the repository root:
    PYTHONPATH=. .venv/bin/python docs/results/table2-paper-mixed-x3-lite-16/crop/fit.py \\
        DATA/cache/KEY NAME '{"epochs": 2, "crop_shift": 0.0, "crop_shift_x": 0.0}'
KEY: the 80 x 60 training view of the collection's DART demonstrations. Its "noshift" line
was run when one setting shifted the crop both ways: today that is both fields at 0.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from sim.tasks import TASKS
from storage.training_view import _load
from trainer.augment import to_input
from trainer.batches import model_layout
from trainer.config import make_config
from trainer.train import train

path, name, given = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(given).items()}
view = _load(path, False)
first_task = {}
for e, t in zip(view.episode_index, view.task_index):
    first_task.setdefault(int(e), int(t))
view.episode_tasks = [TASKS[first_task[i]] for i in range(len(view.episode_ids))]
view = view.split(0.15, 0)
cfg = make_config(overrides.pop("variant", "smil"), "cpu-quick", **overrides)
started = time.time()
result = train(view, cfg, None, progress=False)
net = result.model.eval()


def r2(idx: np.ndarray) -> dict:
    out = {}
    with torch.no_grad():
        for k in range(4):
            of_task = idx[view.task_index[idx] == k]
            chosen = np.sort(np.random.default_rng(0).choice(of_task, min(1500, len(of_task)), replace=False))
            preds = []
            for s in range(0, len(chosen), 500):
                b = chosen[s:s + 500]
                x = model_layout(to_input(torch.from_numpy(np.asarray(view.images[b]))), cfg)
                preds.append(net(x, torch.from_numpy(view.task_index[b]))[0].float().numpy())
            p, y = np.concatenate(preds), view.actions[chosen]
            out[TASKS[k]] = [round(float(v), 2) for v in 1 - ((p - y) ** 2).mean(0) / y.var(0)]
    return out


m = result.metrics
print(json.dumps({"name": name, "overrides": given, "s": round(time.time() - started),
                  "train_loss": round(m["train_loss"], 4), "val_loss": round(m["val_loss"], 4),
                  "baseline": round(m["baseline_val_loss"], 4),
                  "r2_train": r2(view.train_indices), "r2_val": r2(view.val_indices)}), flush=True)
