"""Checkpoints in the data folder: how they are named and listed. The job runner, uploads
and `smil dart` all list theirs through here, so every catalogued checkpoint has an id of
the same shape (`KIND-YYYYMMDD-HHMMSS-xxxxxx`, or the name an upload was given), a file at
`checkpoints/<id>.safetensors`, and was checked before it was listed."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime
from pathlib import Path

from storage.datadir import DataDir
from storage.models import Checkpoint


def new_id(kind: str) -> str:
    """A new id for a job or what it makes: `train-20261214-203000-1a2b3c`."""
    return f"{kind}-{datetime.now(UTC):%Y%m%d-%H%M%S}-{uuid.uuid4().hex[:6]}"


def checkpoint_path(data: DataDir, checkpoint_id: str) -> Path:
    return data.root / "checkpoints" / f"{checkpoint_id}.safetensors"


def register_checkpoint(data: DataDir, path: Path, source: str, checkpoint_id: str) -> Checkpoint:
    """Check a checkpoint file (format, metadata, weights that fit: no code runs) and list
    it. Raises trainer.checkpoint.CheckpointError for anything else."""
    from trainer.checkpoint import load_checkpoint

    ckpt = load_checkpoint(path)
    row = Checkpoint(id=checkpoint_id, path=str(Path(path).relative_to(data.root)),
                     variant=ckpt.config.variant, preset=ckpt.config.preset,
                     metrics=ckpt.metrics, dataset_hash=ckpt.dataset_hash,
                     size=Path(path).stat().st_size, source=source)
    return data.catalog.put(row)
