"""Average trained checkpoints into one ensemble checkpoint, as `smil train --members K`
would have trained it: K networks of one config, their clipped commands averaged
(trainer.models.EnsembleNet). Used to drive three finished trainings as one policy.

    PYTHONPATH=. .venv/bin/python docs/results/table2-paper-mixed-x3-lite-16/wide/compose.py \
        OUT.safetensors A.safetensors B.safetensors C.safetensors
"""

import sys
from dataclasses import replace

from trainer.checkpoint import load_checkpoint, save_checkpoint
from trainer.ensemble import ensemble_metrics
from trainer.models import EnsembleNet


def compose(out: str, paths: list[str]) -> None:
    loaded = [load_checkpoint(p) for p in paths]
    config = loaded[0].config
    for p, c in zip(paths, loaded):
        if replace(c.config, seed=config.seed) != config or c.config.members != 1:
            sys.exit(f"{p}: not a single network of {paths[0]}'s config")
    config = replace(config, members=len(loaded))
    net = EnsembleNet(config)
    for member, c in zip(net.members, loaded):
        member.load_state_dict(c.state_dict)
    # the metrics an ensemble trained by trainer.ensemble records, with the members' own seeds
    metrics = ensemble_metrics([c.metrics for c in loaded], config) | {
        "member_seeds": [c.config.seed for c in loaded], "composed_from": paths}
    save_checkpoint(out, net, metrics, loaded[0].dataset_hash, metrics["tasks"].split(","))
    print(f"{out}: {len(loaded)} members")


if __name__ == "__main__":
    compose(sys.argv[1], sys.argv[2:])
