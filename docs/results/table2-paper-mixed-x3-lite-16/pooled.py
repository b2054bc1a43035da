"""The pooled cells the results scripts in this folder's subfolders print: each task's
successes over several trainings' `smil eval --json` tasks, as "R % [LO, HI]" with the 95 %
Wilson interval. (The subfolders' names have hyphens, so they are not packages; their
scripts put this folder on sys.path.)"""

from sim.trials import wilson


def pooled_cells(trainings: list[dict]) -> list[str]:
    """One cell per task of the first training, pooling every training's trials."""
    cells = []
    for task in trainings[0]:
        k = sum(round(t[task]["success_rate"] * t[task]["trials"]) for t in trainings)
        n = sum(t[task]["trials"] for t in trainings)
        lo, hi = wilson(k, n)
        cells.append(f"{100 * k / n:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]")
    return cells
