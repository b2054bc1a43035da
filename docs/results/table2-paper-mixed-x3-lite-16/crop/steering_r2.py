"""R^2 of a checkpoint's steering and throttle on 600 frames a task of a training view
(its frames as stored, before augmentation), from the repository root:
    PYTHONPATH=. .venv/bin/python .../steering_r2.py DATA/cache/KEY CHECKPOINT...
"""

import sys

import numpy as np

from trainer.runtime import PolicyRuntime

view = sys.argv[1]
images = np.load(f"{view}/images.npy", mmap_mode="r")
actions = np.load(f"{view}/actions.npy")
task = np.load(f"{view}/task_index.npy")
rng = np.random.default_rng(0)
for checkpoint in sys.argv[2:]:
    runtime = PolicyRuntime.load(checkpoint)
    for k in range(4):
        idx = np.sort(rng.choice(np.flatnonzero(task == k), 600, replace=False))
        pred = np.concatenate([runtime.act_batch(np.asarray(images[idx[i:i + 200]]), task[idx[i:i + 200]])
                               for i in range(0, 600, 200)])
        y = actions[idx]
        r2 = 1 - ((pred - y) ** 2).mean(0) / y.var(0)
        corr = np.corrcoef(pred[:, 0], y[:, 0])[0, 1]
        print(f"{checkpoint.split('/')[-1]} task {k}: R2 steering {r2[0]:.2f}, throttle {r2[1]:.2f}; "
              f"steering correlation {corr:.2f}")
