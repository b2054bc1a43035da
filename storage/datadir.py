"""A data folder: `episodes/` (MCAP files), `smil.db` (the catalog), `cache/` (training
views). Opening one salvages every unfinished recording first, so no manual step exists.
"""

from __future__ import annotations

import filecmp
import logging
import secrets
import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from errors import SmilError
from storage.catalog import Catalog, NotFound, database_url
from storage.edits import Change, Edits, load_edits, save_edits, sidecar_path
from storage.mcap_file import EpisodeFile
from storage.models import DartIteration, Episode, utcnow
from storage.reader import EpisodeFileError, EpisodeReader, Frame
from storage.recorder import PART_SUFFIX, Recorder, RecordingResult
from storage.recovery import RecoveryError, claimed, salvage
from storage.schema import MAX_DART_ITERATION, EpisodeEnd, EpisodeMeta

log = logging.getLogger(__name__)
LOW_SPACE_BYTES = 200 * 1024 * 1024  # about 10 minutes of 320x240 recording


class EditError(SmilError, ValueError):
    """An edit that does not fit the episode (a trim past its end, an unknown frame)."""


@dataclass(frozen=True)
class EpisodeView:
    """An episode as training and review see it: the catalog row and its file."""

    episode: Episode
    reader: EpisodeReader
    edits: Edits

    def frames(self) -> Iterator[Frame]:
        """The frames inside the trim, with relabels and the environment mark applied."""
        start, end = self.edits.used_range(len(self.reader))
        for f in self.reader.frames(start, end):
            yield self.edits.apply(f)

    def frame(self, i: int) -> Frame:
        """Recorded frame i (trimmed or not), with the edits applied."""
        return self.edits.apply(self.reader.frame(i))

    def close(self) -> None:
        self.reader.close()

    def __enter__(self) -> EpisodeView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class Rebuilt:
    episodes: int
    skipped: list[str]  # "file: why"
    dart_iterations: int  # added from the episodes' /dart/noise records


def _autonomy(end: EpisodeEnd) -> float | None:
    """The share of the episode's frames the policy drove; None without autonomous frames."""
    if not (end.policy_spans or end.intervention_spans) or not end.frames:
        return None
    return round(sum(b - a for a, b in end.policy_spans) / end.frames, 4)


def _check_storable(row: Episode) -> None:
    """Values a file may hold but no catalog column can (a file from a buggy build)."""
    if not 0 <= row.dart_iteration <= MAX_DART_ITERATION:
        raise ValueError(f"dart_iteration {row.dart_iteration} is outside [0, {MAX_DART_ITERATION}]")
    if not 0 <= row.task_index < 2**31 or not 0 <= row.frames < 2**31:
        raise ValueError("task index or frame count out of range")


class DataDir:
    def __init__(self, root: Path | str, database: str | None = None):
        self.root = Path(root)
        self.episodes_dir = self.root / "episodes"
        self.cache_dir = self.root / "cache"
        self.episodes_dir.mkdir(parents=True, exist_ok=True)
        self._space: tuple[float, dict] | None = None  # (when, storage()) cached
        self.catalog = Catalog(database or database_url(self.root))
        self.rebuilt: Rebuilt | None = None
        if self.catalog.created and any(self.episodes_dir.glob("*.mcap")):
            # the catalog file is gone but the recordings are not: nothing is lost
            self.rebuilt = self.rebuild_catalog()
            log.warning("no catalog in %s: rebuilt %d episodes from their files (%d skipped)",
                        self.root, self.rebuilt.episodes, len(self.rebuilt.skipped))
        self.recovered = self.recover() + self.adopt_orphans()
        space = self.storage()
        if space["low"]:
            log.warning("only %s bytes free in %s: recordings will stop when it is full",
                        space["free_bytes"], self.episodes_dir)

    # -- recording -----------------------------------------------------------------------
    def storage(self) -> dict:
        """Free space where episodes are written; `low` below LOW_SPACE_BYTES. Read at most
        once a second: every status message (ten a second per client) asks."""
        now = time.monotonic()
        if self._space is None or now - self._space[0] >= 1.0:
            try:
                free = shutil.disk_usage(self.episodes_dir).free
                space = {"free_bytes": free, "low": free < LOW_SPACE_BYTES}
            except OSError:
                space = {"free_bytes": None, "low": True}
            self._space = (now, space)
        return self._space[1]

    def new_episode_id(self, task: str) -> str:
        return f"{datetime.now(UTC):%Y%m%dT%H%M%S}-{task}-{secrets.token_hex(3)}"

    def start_recording(self, meta: EpisodeMeta, period_s: float = 0.05, **kw) -> Recorder:
        return Recorder(self.episodes_dir, meta, period_s=period_s, **kw)

    def finish_recording(self, recorder: Recorder, outcome: str | None = None) -> Episode:
        """Close the file and catalogue it; the episode is readable when this returns."""
        return self._catalogue(recorder.finish(outcome))

    def _catalogue(self, r: RecordingResult) -> Episode:
        return self.catalog.put_episode(self._row(r.meta, r.end, r.path, r.file_size))

    def _row(self, meta: EpisodeMeta, end: EpisodeEnd, path: Path, size: int,
             edits: Edits | None = None) -> Episode:
        start = datetime.fromtimestamp(meta.start_time_ns / 1e9, UTC) if meta.start_time_ns \
            else utcnow()
        row = Episode(id=meta.id, task=meta.task, task_index=meta.task_index, mode=meta.mode,
                      robot=meta.robot, map=meta.map, dart_iteration=meta.dart_iteration,
                      start_time=start, duration_s=end.duration_s, frames=end.frames,
                      dropped=end.dropped, recovered=end.recovered, outcome=end.outcome,
                      interventions=len(end.intervention_spans),
                      intervention_spans=[list(s) for s in end.intervention_spans],
                      policy_spans=[list(s) for s in end.policy_spans], autonomy=_autonomy(end),
                      file=str(path.relative_to(self.root)), file_size=size)
        return (edits or Edits()).onto_row(row)

    def recover(self) -> list[Episode]:
        """Salvage every leftover `.part` file and catalogue it as recovered; a recording
        that is being written (its recorder holds the file's lock) is not a leftover."""
        out = []
        for part in sorted(self.episodes_dir.glob(f"*{PART_SUFFIX}")):
            with claimed(part) as ours:
                if not ours:
                    continue
                try:
                    r = salvage(part)
                except (RecoveryError, OSError) as e:  # OSError: a full disk; the file stays
                    log.warning("could not recover %s (kept for the next start): %s", part, e)
                    continue
            log.warning("recovered %s: %d frames", r.path.name, r.end.frames)
            out.append(self.catalog.put_episode(self._row(r.meta, r.end, r.path, r.file_size)))
        return out

    def _read_row(self, path: Path, noise_unless=None):
        """The catalog row a finished file makes (edits from its sidecar), checked to be
        storable, and its first frame's DART noise unless its iteration is in
        `noise_unless` (None: never read)."""
        with EpisodeReader(path) as r:
            end = r.end or EpisodeEnd(len(r), 0, 0.0, None)
            row = self._row(r.meta, end, path, path.stat().st_size, load_edits(path))
            _check_storable(row)
            wanted = noise_unless is not None and row.dart_iteration not in noise_unless
            dart = r.frame(0).dart if wanted and len(r) else None
        return row, dart

    def adopt_orphans(self) -> list[Episode]:
        """Catalogue finished files the catalog does not list: a process killed between
        renaming a finished recording and cataloguing it leaves one."""
        listed = {Path(e.file).name for e in self.catalog.episodes(deleted=None)}
        out = []
        for path in sorted(self.episodes_dir.glob("*.mcap")):
            if path.name in listed:
                continue
            try:
                row, _ = self._read_row(path)
            except (EpisodeFileError, ValueError, OSError) as e:
                log.warning("%s is not in the catalog and cannot be read: %s", path.name, e)
                continue
            log.warning("catalogued %s: finished, but not in the catalog", path.name)
            out.append(self.catalog.put_episode(row))
        return out

    # -- reading ---------------------------------------------------------------------------
    def path_of(self, episode: Episode) -> Path:
        return self.root / episode.file

    def open_episode(self, episode_id: str) -> EpisodeView:
        ep = self.catalog.episode(episode_id)
        return EpisodeView(ep, EpisodeReader(self.path_of(ep)), Edits.of_row(ep))

    # -- edits: all non-destructive ----------------------------------------------------------
    def edit(self, episode_id: str, *changes: Change) -> Episode:
        """Apply the changes (`app.episode_ops`: Trim, Relabel, ...) together: all are
        checked before anything is saved, so one that does not fit changes nothing."""
        ep = self.catalog.episode(episode_id)
        edits = Edits.of_row(ep)
        for change in changes:
            change.apply(ep, edits)
        if edits.deleted != ep.deleted:
            edits.deleted_at = utcnow().isoformat() if edits.deleted else None
        save_edits(self.path_of(ep), edits)
        return self.catalog.put_episode(edits.onto_row(ep))

    # -- whole-folder operations -----------------------------------------------------------
    def rebuild_catalog(self) -> Rebuilt:
        """Replace the catalog's episodes with what the files say (edits from the sidecars),
        and add the DART iterations the episodes were recorded in that the catalog lacks.
        Every file is read before anything changes; a file that cannot be read or holds
        what the catalog cannot store is skipped and named, never a reason to stop."""
        rows, skipped, noise = [], [], {}
        for path in sorted(self.episodes_dir.glob("*.mcap")):
            try:
                row, dart = self._read_row(path, noise_unless=noise.keys())
                noise.setdefault(row.dart_iteration, dart)
            except (EpisodeFileError, ValueError, OSError) as e:
                log.warning("rebuild: skipped %s: %s", path.name, e)
                skipped.append(f"{path.name}: {e}")
                continue
            rows.append(row)
        self.catalog.replace_episodes(rows)
        known = {it.iteration for it in self.catalog.dart_iterations()}
        added = 0
        for k in sorted(set(noise) - known):
            d = noise[k]
            sigma = [list(r) for r in d.sigma] if d is not None else [[0.0, 0.0], [0.0, 0.0]]
            # what the files keep is Σ_α as collected; Σ̂, T and the samples are not in them
            self.catalog.put(DartIteration(
                iteration=k, alpha=d.alpha if d is not None else 0.0, horizon=0.0,
                sigma_hat=sigma, sigma_alpha=sigma, samples=0,
                episodes=[r.id for r in rows if r.dart_iteration == k]))
            added += 1
        return Rebuilt(len(rows), skipped, added)

    def pool_from(self, sources: list[DataDir]) -> Rebuilt:
        """Make this folder's episodes those of `sources` and rebuild the catalog from them.
        The recordings are hard-linked (copied where no link can be made: another file
        system), their edits copied, so an episode set aside there is set aside here. A file
        already here from an earlier pooling is kept, so pooling again finishes the job; one
        of the same name that differs is an error, never a silent pick."""
        for source in sources:
            for path in sorted(source.episodes_dir.glob("*.mcap")):
                dest = self.episodes_dir / path.name
                if dest.exists():
                    if not _same_recording(dest, path):
                        raise SmilError(f"{path.name} of {source.root} differs from the one in "
                                        f"{self.root}: two recordings of one name")
                else:
                    try:
                        dest.hardlink_to(path)
                    except OSError:
                        shutil.copy2(path, dest)
                edits = sidecar_path(path)
                if edits.exists():
                    shutil.copy2(edits, sidecar_path(dest))
                else:  # restored there since an earlier pooling
                    sidecar_path(dest).unlink(missing_ok=True)
        return self.rebuild_catalog()

    def export(self, episode_id: str, out: Path) -> Path:
        """A new MCAP file holding the used frames with the edits applied."""
        with self.open_episode(episode_id) as view:
            meta = view.reader.meta
            frames = list(view.frames())
            ep = view.episode
            new_meta = EpisodeMeta(meta.id, ep.task, ep.task_index, meta.mode, meta.robot,
                                   meta.map, meta.dart_iteration, meta.start_time_ns,
                                   {**meta.extra, "exported_from": meta.id,
                                    "trim": f"{view.edits.used_range(len(view.reader))}"})
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        with open(out, "wb") as f:
            w = EpisodeFile(f, new_meta)
            for fr in frames:
                w.write(fr)
            w.finish(EpisodeEnd(len(frames), 0, w.duration_s(), ep.outcome))
        return out


def _same_recording(a: Path, b: Path) -> bool:
    """One file (a hard link from an earlier pooling) or two of the same bytes."""
    return a.samefile(b) or filecmp.cmp(a, b, shallow=False)


__all__ = ["DataDir", "EditError", "EpisodeView", "NotFound", "Rebuilt"]
