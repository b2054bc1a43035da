"""Rebuilding the catalog from the files, and repairing a damaged one.

The recordings are the source of truth: episodes (with their edits, from the sidecar files)
and the DART iterations they were collected in come from the MCAP files; checkpoints from
their own safetensors headers. Job records live only in the catalog and are not rebuilt
(their folders under `jobs/` stay). A damaged SQLite file is moved aside, never deleted.
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from storage.catalog import CatalogDamaged, database_url, sqlite_path
from storage.datadir import DataDir, Rebuilt
from storage.models import Checkpoint

log = logging.getLogger(__name__)
CHECKPOINT_SUFFIXES = (".safetensors", ".ckpt")


@dataclass
class RepairReport:
    moved_aside: str | None = None  # where the damaged catalog went
    episodes: int = 0
    skipped: list[str] = field(default_factory=list)  # "file: why"
    dart_iterations: int = 0
    checkpoints: int = 0

    def to_json(self) -> dict:
        return dict(self.__dict__)


def rebuild_checkpoints(data: DataDir) -> tuple[int, list[str]]:
    """List every checkpoint file in `checkpoints/` the catalog does not have, from its
    header (no weights are loaded); (added, skipped)."""
    from trainer.checkpoint import read_metadata

    listed = {c.path for c in data.catalog.checkpoints()}
    added, skipped = 0, []
    for path in sorted((data.root / "checkpoints").glob("*")):
        rel = str(path.relative_to(data.root))
        if path.suffix not in CHECKPOINT_SUFFIXES or rel in listed:
            continue
        try:
            meta = read_metadata(path)
            config = _json(meta.get("config"))
            ckpt = Checkpoint(id=path.stem, path=rel, variant=str(config.get("variant", "?")),
                              preset=str(config.get("preset", "?")),
                              metrics=_json(meta.get("metrics")),
                              dataset_hash=meta.get("dataset_hash", ""),
                              size=path.stat().st_size,
                              source="trained" if path.stem.startswith(("train-", "dart-")) else "uploaded",
                              created_at=datetime.fromtimestamp(path.stat().st_mtime, UTC))
        except (ValueError, OSError) as e:
            skipped.append(f"{path.name}: {e}")
            continue
        data.catalog.put(ckpt)
        added += 1
    return added, skipped


def rebuild(data: DataDir, rebuilt: Rebuilt | None = None) -> RepairReport:
    """Episodes, DART iterations and checkpoints from the files (`rebuilt`: the episodes'
    part, when opening the folder just did it)."""
    r = rebuilt or data.rebuild_catalog()
    added, skipped = rebuild_checkpoints(data)
    return RepairReport(None, r.episodes, r.skipped + skipped, r.dart_iterations, added)


def repair(root: Path, database: str | None = None) -> RepairReport:
    """Open the data folder's catalog; if it is damaged, move its file aside and start a
    new one; then rebuild everything the files hold."""
    url = database or database_url(root)
    moved = None
    try:
        data = DataDir(root, database)
    except CatalogDamaged as e:
        path = sqlite_path(url)
        if path is None:
            raise  # a database server's damage is its administrator's to repair
        moved = move_aside(path)
        log.warning("%s; moved it to %s", e, moved)
        data = DataDir(root, database)
    report = rebuild(data, data.rebuilt)
    report.moved_aside = str(moved) if moved else None
    return report


def move_aside(path: Path) -> Path:
    """`smil.db` (and its -wal and -shm files) to `smil.db.damaged-<time>`."""
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%S")
    target = path.with_name(f"{path.name}.damaged-{stamp}")
    for suffix in ("", "-wal", "-shm"):
        src = path.with_name(path.name + suffix)
        if src.exists():
            os.replace(src, target.with_name(target.name + suffix))
    return target


def _json(text: str | None) -> dict:
    try:
        value = json.loads(text or "{}")
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}
