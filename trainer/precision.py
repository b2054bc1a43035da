"""Arithmetic precision on a CPU: fp32, or bf16 mixed precision (torch.autocast: the
convolutions and matrix products in bfloat16, the weights, optimizer and losses in fp32).

On a CPU that computes bf16 natively (AVX-512 BF16 or AMX) bf16 runs a cpu-quick training
step about 1.7 times and an evaluation's batched forward about 2 times as fast as fp32
(`smil bench --only trainer.precision`); elsewhere oneDNN emulates it, slower than fp32, so
`auto` picks bf16 only where it is native. The commands a network gives differ from fp32's
by about 1e-3 (the test bounds it under 0.02), and a policy driven in bf16 ends 99 % of its
trials as in fp32; a policy trained in bf16 is another draw of the training
(docs/results.md, session 45), so the default stays fp32, the precision of every published
table. CUDA keeps its own switch (TrainConfig.amp).
"""

from __future__ import annotations

import contextlib
import functools
import typing
from pathlib import Path
from typing import Literal

from errors import UsageError

Precision = Literal["fp32", "bf16"]
PRECISIONS: tuple[str, ...] = typing.get_args(Precision)
CHOICES = ("auto", *PRECISIONS)  # what a flag accepts; `auto` is resolved before it is recorded
NATIVE_FLAGS = ("avx512_bf16", "amx_bf16")  # /proc/cpuinfo flags of a CPU with bf16 arithmetic


@functools.cache
def cpu_has_native_bf16(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """Whether this CPU does bf16 arithmetic in hardware (Linux flags; False where unknown)."""
    try:
        text = cpuinfo.read_text()
    except OSError:
        return False
    flags = next((line.split(":", 1)[1].split() for line in text.splitlines()
                  if line.startswith("flags")), [])
    return any(f in flags for f in NATIVE_FLAGS)


def check_precision(value: str, what: str = "precision") -> None:
    """UsageError unless `value` names a precision that runs (fp32 or bf16)."""
    if value not in PRECISIONS:
        raise UsageError(f"{what} must be one of {', '.join(PRECISIONS)}, got {value!r}")


def resolve(choice: str) -> Precision:
    """A flag's choice as what runs: `auto` is bf16 on a CPU with native bf16, else fp32."""
    if choice not in CHOICES:
        raise UsageError(f"precision must be one of {', '.join(CHOICES)}, got {choice!r}")
    if choice == "auto":
        return "bf16" if cpu_has_native_bf16() else "fp32"
    return typing.cast(Precision, choice)


def cpu_autocast(precision: str, device="cpu"):
    """The context a CPU forward (and its backward) runs in: bf16 autocast, or nothing.
    (torch is imported here: the configs that name a precision stay light to import.)"""
    import torch

    check_precision(precision)
    if torch.device(device).type != "cpu" or precision == "fp32":
        return contextlib.nullcontext()
    return torch.autocast(device_type="cpu", dtype=torch.bfloat16)
