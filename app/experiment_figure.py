"""The paper's Fig. 4 for a Table II run: mean and standard deviation of the trial duration
per task and variant, pooled over the test floors and training seeds."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np


def duration_figure(table: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")  # files only: no display on a server or in CI
    import matplotlib.pyplot as plt

    variants = list(table["variants"])
    tasks = list(next(iter(table["variants"].values())))
    width = 0.8 / max(len(variants), 1)
    x = np.arange(len(tasks))
    fig, ax = plt.subplots(figsize=(2.2 + 1.9 * len(tasks), 4.2), dpi=120)
    for i, v in enumerate(variants):
        cells = [table["variants"][v][t] for t in tasks]
        ax.bar(x + (i - (len(variants) - 1) / 2) * width, [c["mean_duration_s"] for c in cells],
               width, yerr=[c["std_duration_s"] for c in cells], capsize=2, label=v)
    ax.set_xticks(x, [t.replace("_", " ") for t in tasks])
    ax.set_ylabel("duration (s), mean ± std")
    # wrapped: seven test floors are wider than the figure
    ax.set_title(textwrap.fill(f"Trial duration, protocol {table['protocol']} ({table['preset']}), "
                               f"test floors: {', '.join(table['test_floors'])}", 110), fontsize=9)
    ax.legend(fontsize=8, ncols=min(len(variants), 6), loc="upper center",
              bbox_to_anchor=(0.5, -0.1), frameon=False)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
