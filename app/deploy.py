"""Deploying a checkpoint to the robot: load it in the caller's thread (never the loop's),
then swap it into the control loop's policy slot. Used by `POST /api/deploy` and by a
"train and deploy" job when it ends; both translate `DeployError` into what they show."""

from __future__ import annotations

import logging
import math

from app.control_loop import ControlLoop
from app.policy import PolicySource
from app.status import Deployment
from errors import SmilError
from storage.catalog import Catalog
from storage.models import Job

log = logging.getLogger(__name__)


class DeployError(SmilError, ValueError):
    """A checkpoint that cannot drive (HTTP 422): missing file, damaged, not ours."""


def deploy_checkpoint(catalog: Catalog, data_root, loop: ControlLoop, checkpoint_id: str) -> Deployment:
    from trainer.checkpoint import CheckpointError

    ckpt = catalog.checkpoint(checkpoint_id)  # NotFound: 404
    try:
        source = PolicySource.load(data_root / ckpt.path, ckpt.id)
    except (CheckpointError, FileNotFoundError, OSError) as e:
        raise DeployError(f"cannot deploy {checkpoint_id}: {e}") from None
    loop.deploy(source)
    log.info("deployed %s", checkpoint_id)
    return Deployment(mode=loop.mode, policy=loop.policy.describe())


def deploy_after_training(catalog: Catalog, data_root, loop: ControlLoop, job: Job) -> None:
    """"Train and deploy": deploy the job's checkpoint if training went well, and write
    what happened into the job's result (`deployed`, and `deploy_error` when it did not),
    which the page shows with the job."""
    if job.kind != "train" or not job.params.get("deploy") or not job.checkpoint_id:
        return
    result = dict(job.result or {})
    val = result.get("metrics", {}).get("val_loss")
    if val is not None and not math.isfinite(val):
        error = f"training diverged (val_loss {val}): not deployed"
    else:
        try:
            deploy_checkpoint(catalog, data_root, loop, job.checkpoint_id)
            error = None
        except Exception as e:  # whatever it was, the job says so; the robot keeps its policy
            log.exception("job %s: deploying %s failed", job.id, job.checkpoint_id)
            error = str(e) if isinstance(e, ValueError) else f"deploying failed ({type(e).__name__}: {e})"
    if error:
        log.warning("job %s: %s", job.id, error)
    job.result = result | {"deployed": error is None, "deploy_error": error}
