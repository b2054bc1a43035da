"""The automated HG-DAgger loop in the simulator (Kelly et al. 2019), the shape of
`smil dart`: iteration 0 records the expert's demonstrations and trains a policy on them;
each later iteration deploys the latest policy with the scripted expert as its safety
driver (sim/safety_driver.py), records what happened (the expert's takeovers are the
corrections), and trains again on the demonstrations plus every correction so far. Each
iteration's interventions per minute and autonomy go into the catalog (`DaggerIteration`),
where the page's DART panel shows them.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from tqdm import tqdm

from app.checkpoints import checkpoint_path, new_id, register_checkpoint
from app.collection import PerTask, collect_episodes, noise_settings, spread_runs
from app.dagger_recording import record_corrections
from sim.safety_driver import SafetySettings
from sim.tasks import TASKS
from storage.datadir import DataDir
from storage.models import DaggerIteration, Episode


@dataclass(frozen=True)
class DaggerPlan:
    iterations: int  # k = 0 (the expert's demonstrations) .. iterations - 1
    episodes: PerTask  # per task and iteration (or a count for each task)
    tasks: tuple[str, ...] = TASKS
    preset: str = "cpu-quick"
    epochs: int | None = None
    seed: int = 0
    size: tuple[int, int] = (320, 240)
    appearance: str = "fixed"
    noise: tuple[float, float] = (0.0, 0.0)  # executed noise of the demonstrations
    max_steps: int | None = None  # per training (smoke runs)
    correction_weight: float = 1.0
    safety: SafetySettings = SafetySettings()
    clutter: str = "fixed"  # random: the policy drives among rearranged clutter (sim/clutter.py)
    doors: str = "square"  # how the expert (and safety driver) takes doors (sim/tasks.DOOR_RULES)

    def seed_of(self, k: int) -> int:
        """Iteration k's first seed: its runs' starts (none of another iteration's)."""
        return self.seed + 100_000 * k


def run_iteration(data: DataDir, floors: list, plan: DaggerPlan, k: int,
                  previous: str | None, log=sys.stderr) -> DaggerIteration:
    """Iteration k: record (the expert alone for k = 0, else the policy `previous` under
    the expert's watch), train on everything so far, record the iteration."""
    seed = plan.seed_of(k)
    if k == 0:
        collect_episodes(data, floors, plan.episodes, plan.tasks, noise_settings(plan.noise), seed=seed,
                         size=plan.size, appearance=plan.appearance, log=log,
                         desc="DAgger 0: demonstrations", clutter=plan.clutter, doors=plan.doors)
        episodes = [e for e in data.catalog.episodes() if e.mode == "expert"]
    else:
        episodes = drive_under_watch(data, floors, plan, k, previous, seed, log)
    trained = _train(data, plan, k)
    return data.catalog.put(iteration_row(k, previous, trained, episodes))


def drive_under_watch(data: DataDir, floors: list, plan: DaggerPlan, k: int, checkpoint_id: str,
                      seed: int, log=sys.stderr) -> list[Episode]:
    """Iteration k's runs: `plan.episodes` of each task, spread over the floors, the policy
    `checkpoint_id` driving and the expert taking over where it goes wrong; the recorded
    (catalogued) episodes."""
    from trainer.runtime import PolicyRuntime

    runtime = PolicyRuntime.load(checkpoint_path(data, checkpoint_id))
    # iteration k goes on at the floors where iteration k - 1's runs stopped
    runs = spread_runs(len(floors), plan.episodes, plan.tasks, seed, plan.clutter, rounds_before=k - 1,
                       doors=plan.doors)
    out: list[Episode] = []
    with tqdm(total=sum(map(len, runs)), desc=f"DAgger {k}: policy drives", unit="episode",
              file=log, disable=None) as bar:
        for spec, floor_runs in zip(floors, runs):
            out += record_corrections(data, spec, floor_runs, runtime, k, checkpoint_id,
                                      plan.size, plan.appearance, plan.safety,
                                      on_done=lambda _e: bar.update())
    return out


def _train(data: DataDir, plan: DaggerPlan, k: int) -> str:
    """A policy on the demonstrations and the corrections of iterations 1..k (the policy's
    own frames never: storage/training_view.Selection's default)."""
    from sim.tasks import ENVIRONMENTS
    from storage.training_view import Selection, training_view
    from trainer.config import make_config
    from trainer.train import train

    cfg = make_config("smil", plan.preset, epochs=plan.epochs, seed=plan.seed,
                      correction_weight=plan.correction_weight)
    view = training_view(data, Selection(), cfg.input_size, ENVIRONMENTS, cfg.val_fraction, cfg.seed)
    checkpoint_id = new_id(f"dagger{k}")
    path = checkpoint_path(data, checkpoint_id)
    result = train(view, cfg, path, progress=False, max_steps=plan.max_steps)
    register_checkpoint(data, result.checkpoint, "trained", checkpoint_id)
    return checkpoint_id


def iteration_row(k: int, drove: str | None, trained: str, episodes: list[Episode]) -> DaggerIteration:
    frames = sum(e.frames for e in episodes)
    minutes = sum(e.duration_s for e in episodes) / 60
    interventions = sum(e.interventions for e in episodes)
    autonomous = [e for e in episodes if e.autonomy is not None]
    return DaggerIteration(
        iteration=k, checkpoint_id=drove, trained_checkpoint_id=trained, episodes=len(episodes),
        frames=frames, interventions=interventions, minutes=round(minutes, 3),
        interventions_per_minute=round(interventions / minutes, 3) if autonomous and minutes else None,
        autonomy=round(sum(e.autonomy * e.frames for e in autonomous) / frames, 4) if autonomous else None,
        success_rate=round(sum(e.outcome == "success" for e in episodes) / len(episodes), 4)
        if episodes else None)
