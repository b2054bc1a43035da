"""Training views: selected episodes' frames decoded and resized once into a memory-mapped
uint8 cache with their labels, split into train and validation by episode.

The cache is keyed by the selection and the episodes' content (file, trim, relabels,
environment mark), so it is rebuilt only when one of those changes. The split is not in the
cache: it is drawn from the seed when the view is opened, so trainings of other seeds (an
experiment's, an ensemble's members) decode the frames once between them. The cache is
written under a temporary name of its builder's own and renamed when complete: a crash
mid-build never leaves a half cache, and two builders at once never mix their files.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from errors import SmilError
from storage.datadir import DataDir
from storage.edits import Edits
from storage.images import decode_resize, jpeg_size
from storage.models import Episode

CACHE_VERSION = 4  # 3: the split is drawn on opening, not stored; 4: the cameras recorded
AUTONOMY_FIELDS = ("corrections", "correction_window", "policy_frames")


class SelectionError(SmilError, ValueError):
    """A selection of episodes that gives nothing to train or estimate on."""


@dataclass(frozen=True)
class Selection:
    """Which episodes go into a training set. None means any."""

    tasks: tuple[str, ...] | None = None
    dart_iterations: tuple[int, ...] | None = None
    modes: tuple[str, ...] | None = None
    maps: tuple[str, ...] | None = None
    episode_ids: tuple[str, ...] | None = None
    # Autonomous episodes (storage/models.Episode.policy_spans): the person's corrections
    # are demonstrations; the policy's own commands are not, unless asked for.
    corrections: bool = True  # frames where the person overrode the policy
    correction_window: int = 0  # and this many frames before each, labelled as its first
    policy_frames: bool = False  # frames the policy drove, its own command as the label

    def wants_task(self, task: str) -> bool:
        """Frames of `task` go into the set (an episode relabelled part-way may hold frames
        of a task that is not selected: those are left out)."""
        return self.tasks is None or task in self.tasks

    def matches(self, ep: Episode) -> bool:
        return (not ep.deleted
                and (self.tasks is None or ep.task in self.tasks)
                and (self.dart_iterations is None or ep.dart_iteration in self.dart_iterations)
                and (self.modes is None or ep.mode in self.modes)
                and (self.maps is None or ep.map in self.maps)
                and (self.episode_ids is None or ep.id in self.episode_ids))


@dataclass
class TrainingView:
    path: Path
    key: str  # the cache's: the frames and labels, whatever the split
    images: np.ndarray  # (N, H, W, 3) uint8, memory-mapped
    actions: np.ndarray  # (N, 2) float32: label steering, throttle
    executed: np.ndarray  # (N, 2) float32
    task_index: np.ndarray  # (N,) int64
    environment_index: np.ndarray  # (N,) int64, into `environments`
    episode_index: np.ndarray  # (N,) int64, into `episode_ids`
    frame_index: np.ndarray  # (N,) int64: the recorded frame number
    is_val: np.ndarray  # (N,) bool: the split of the seed the view was opened with
    correction: np.ndarray  # (N,) bool: the person's correction (or the window before one)
    episode_ids: list[str]
    environments: list[str]
    built: bool  # False when it was loaded from the cache
    # the (width, height) the frames were recorded at, each size once: what evaluation
    # should render for a network trained on them (trainer/evaluate.py)
    cameras: list[tuple[int, int]] = field(default_factory=list)
    episode_tasks: list[str] = field(default_factory=list)  # the catalog's, by episode_ids
    # whose corrections the view holds: the checkpoints that drove and the `smil dagger`
    # iterations of the episodes with corrections in it
    corrected: dict[str, list] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def train_indices(self) -> np.ndarray:
        return np.flatnonzero(~self.is_val)

    @property
    def val_indices(self) -> np.ndarray:
        return np.flatnonzero(self.is_val)

    def split(self, val_fraction: float, seed: int) -> TrainingView:
        """The same frames split into train and validation by `seed` (split_by_episode):
        another seed's view without opening the cache again."""
        val = split_by_episode(self.episode_ids, val_fraction, seed, self.episode_tasks)
        return replace(self, is_val=np.isin(self.episode_index,
                                            [i for i, e in enumerate(self.episode_ids) if e in val]))


ARRAYS = ("actions", "executed", "task_index", "environment_index", "episode_index",
          "frame_index", "correction")


def training_view(data: DataDir, selection: Selection, size: tuple[int, int],
                  environments: Sequence[str], val_fraction: float = 0.2, seed: int = 0,
                  progress: Callable[[int, int], None] | None = None) -> TrainingView:
    """The cached view for the selection at `size` (width, height), building it if needed,
    split into train and validation by `seed` (split_by_episode)."""
    episodes = selected_episodes(data, selection)
    if not episodes:
        raise SelectionError(f"no episodes match {selection}")
    path = data.cache_dir / _key(episodes, selection, size, list(environments))
    built = not (path / "meta.json").exists()
    if built:
        _build(data, episodes, selection, path, size, list(environments), progress)
    task_of = {e.id: e.task for e in episodes}
    view = _load(path, built)
    view.episode_tasks = [task_of[i] for i in view.episode_ids]
    return view.split(val_fraction, seed)


def selected_episodes(data: DataDir, selection: Selection) -> list[Episode]:
    return sorted((e for e in data.catalog.episodes(deleted=False) if selection.matches(e)),
                  key=lambda e: e.id)


def selection_summary(data: DataDir, selection: Selection, val_fraction: float = 0.15,
                      seed: int = 0) -> dict:
    """What a training set of this selection holds, without building it: episodes and used
    frames (trims applied; frames relabelled to a task not selected are left out, as
    training leaves them out), in all and per task, and per task in the training and the
    validation split (the split training makes), and how many of them are a person's
    corrections. `problems`: what a person should know before training, in plain words."""
    episodes = selected_episodes(data, selection)
    val = split_by_episode([e.id for e in episodes], val_fraction, seed, [e.task for e in episodes])
    split: dict[str, dict[str, int]] = {}
    corrections = 0
    for ep in episodes:
        plan = frame_plan(ep, selection)  # once an episode: its counts and its corrections
        corrections += int((plan.used & plan.correction).sum())
        for task, n in _task_counts(ep, selection, plan).items():
            if selection.wants_task(task):
                part = split.setdefault(task, {"train": 0, "val": 0})
                part["val" if ep.id in val else "train"] += n
    by_task = {t: p["train"] + p["val"] for t, p in split.items()}
    problems = []
    if not sum(p["train"] for p in split.values()):
        problems.append("no training frames: record episodes or select other ones")
    for task in selection.tasks or ():
        if task not in split:
            problems.append(f"no frames of {task}: the policy will not drive it")
    for task, part in split.items():
        if part["train"] and not part["val"]:
            problems.append(f"{task}: no validation frames (one episode); its validation loss "
                            "is not measured")
    return {"episodes": len(episodes), "frames": sum(by_task.values()), "frames_by_task": by_task,
            "split": split, "corrections": corrections, "problems": problems}


def _task_counts(ep: Episode, selection: Selection, plan: FramePlan | None = None) -> dict[str, int]:
    """Used frames per task (trim, relabels and the selection's autonomy rules applied)."""
    edits = Edits.of_row(ep)
    counts: dict[str, int] = {}
    for a, b in _ranges((plan or frame_plan(ep, selection)).used):
        for task, n in edits.task_counts(ep.task, a, b).items():
            counts[task] = counts.get(task, 0) + n
    return counts


@dataclass(frozen=True)
class FramePlan:
    """Per recorded frame of an episode: whether training uses it, whose label it takes
    (its own, or for the window before a correction the correction's first frame's), and
    whether it counts as a correction."""

    used: np.ndarray  # (frames,) bool
    label_from: np.ndarray  # (frames,) int64
    correction: np.ndarray  # (frames,) bool


def frame_plan(ep: Episode, selection: Selection) -> FramePlan:
    n = ep.frames
    start, end = ep.used_range
    used = np.zeros(n, bool)
    used[start:end] = True
    label_from = np.arange(n)
    correction = np.zeros(n, bool)
    policy = np.zeros(n, bool)
    for a, b in ep.policy_spans:
        policy[a:b] = True
    if not selection.policy_frames:
        used &= ~policy
    for a, b in ep.intervention_spans:
        if not selection.corrections:
            used[a:b] = False
            continue
        correction[a:b] = True
        w = np.arange(max(start, a - selection.correction_window), a)
        w = w[policy[w]]  # only frames the policy drove: a correction before keeps its own
        used[w], label_from[w], correction[w] = True, a, True
    trimmed = np.ones(n, bool)
    trimmed[start:end] = False
    used[trimmed], correction[trimmed] = False, False
    return FramePlan(used, label_from, correction)


def _ranges(mask: np.ndarray) -> list[tuple[int, int]]:
    """The [start, end) runs of True in a boolean array."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.view(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def _key(episodes, selection, size, environments) -> str:
    # the autonomy fields (and an episode's spans) enter the key only when they are not the
    # defaults, so the views of demonstrations made before them stay valid
    defaults = asdict(Selection())
    chosen = {k: v for k, v in asdict(selection).items()
              if k not in AUTONOMY_FIELDS or v != defaults[k]}
    content = {"v": CACHE_VERSION, "selection": chosen, "size": list(size),
               # since frames of tasks not selected are left out (a key of its own, so the
               # views of selections of every task stay valid)
               **({"only_selected_tasks": True} if selection.tasks is not None else {}),
               "environments": environments,
               "episodes": [[e.id, e.file_size, e.frames, e.trim_start, e.trim_end, e.relabels,
                             e.env_change] + ([e.policy_spans, e.intervention_spans]
                                              if e.policy_spans or e.intervention_spans else [])
                            for e in episodes]}
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:20]


def split_by_episode(ids: list[str], val_fraction: float, seed: int,
                     groups: list[str] | None = None) -> set[str]:
    """Validation episodes, chosen within each group (the task) in a seeded hash order:
    about val_fraction of each group, at least one where a group has two or more, never
    all of a group, so every task keeps training episodes."""
    if val_fraction <= 0:
        return set()
    groups = groups or [""] * len(ids)
    out: set[str] = set()
    for g in dict.fromkeys(groups):
        members = [i for i, gi in zip(ids, groups) if gi == g]
        if len(members) < 2:
            continue
        ranked = sorted(members, key=lambda i: hashlib.sha256(f"{seed}:{i}".encode()).hexdigest())
        out |= set(ranked[:min(len(members) - 1, max(1, round(val_fraction * len(members))))])
    return out


def _build(data, episodes, selection, path, size, environments, progress) -> None:
    w, h = size
    n = sum(k for e in episodes for t, k in _task_counts(e, selection).items()
            if selection.wants_task(t))
    tmp = path.with_name(f"{path.name}.building-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)  # a crashed build of this process id
    tmp.mkdir(parents=True)
    images = np.lib.format.open_memmap(tmp / "images.npy", mode="w+", dtype=np.uint8,
                                       shape=(n, h, w, 3))
    arrays = {"actions": np.zeros((n, 2), np.float32), "executed": np.zeros((n, 2), np.float32),
              **{k: np.zeros(n, np.int64) for k in ("task_index", "environment_index",
                                                    "episode_index", "frame_index")},
              "correction": np.zeros(n, bool)}
    env_index = {name: i for i, name in enumerate(environments)}
    corrected: dict[str, set] = {"checkpoints": set(), "dagger_iterations": set()}
    cameras: set[tuple[int, int]] = set()
    k = 0
    for ei, ep in enumerate(episodes):
        plan = frame_plan(ep, selection)
        with data.open_episode(ep.id) as view:
            # a window before a correction takes the label of the correction's first frame
            if (plan.used & plan.correction).any():
                extra = view.reader.meta.extra
                if "checkpoint" in extra:
                    corrected["checkpoints"].add(extra["checkpoint"])
                if "dagger_iteration" in extra:
                    corrected["dagger_iterations"].add(int(extra["dagger_iteration"]))
            lent = plan.used & (plan.label_from != np.arange(ep.frames))
            borrowed = {int(i): view.frame(int(i)).label for i in np.unique(plan.label_from[lent])}
            for f in view.frames():
                if not (plan.used[f.index] and selection.wants_task(f.task)):
                    continue
                label = borrowed.get(int(plan.label_from[f.index]), f.label)
                if k == 0 or arrays["episode_index"][k - 1] != ei:  # an episode's first frame
                    cameras.add(jpeg_size(f.jpeg))
                images[k] = decode_resize(f.jpeg, w, h)
                arrays["actions"][k] = (label.steering, label.throttle)
                arrays["executed"][k] = (f.executed.steering, f.executed.throttle)
                arrays["task_index"][k] = f.task_index
                arrays["environment_index"][k] = env_index.get(f.environment, -1)
                arrays["episode_index"][k] = ei
                arrays["frame_index"][k] = f.index
                arrays["correction"][k] = plan.correction[f.index]
                k += 1
                if progress and k % 256 == 0:
                    progress(k, n)
    if k != n:
        raise ValueError(f"expected {n} frames from the catalog, read {k}")
    images.flush()
    del images
    for name, arr in arrays.items():
        np.save(tmp / f"{name}.npy", arr)
    (tmp / "meta.json").write_text(json.dumps({"key": path.name, "frames": n, "size": [w, h],
                                               "episode_ids": [e.id for e in episodes],
                                               "environments": environments,
                                               "cameras": sorted(cameras),
                                               "corrected": {k: sorted(v) for k, v in corrected.items()}}))
    try:
        tmp.rename(path)
    except OSError:  # another builder finished the same cache first: keep theirs
        if not (path / "meta.json").exists():
            raise
        shutil.rmtree(tmp, ignore_errors=True)
    if progress:
        progress(n, n)


def _load(path: Path, built: bool) -> TrainingView:
    meta = json.loads((path / "meta.json").read_text())
    arrays = {name: np.load(path / f"{name}.npy") for name in ARRAYS}
    return TrainingView(path=path, key=meta["key"],
                        images=np.load(path / "images.npy", mmap_mode="r"),
                        is_val=np.zeros(meta["frames"], bool),  # the opener draws the split
                        episode_ids=meta["episode_ids"], environments=meta["environments"],
                        built=built, corrected=meta.get("corrected", {}),
                        cameras=[tuple(c) for c in meta["cameras"]], **arrays)
