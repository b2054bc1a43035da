"""bf16 mixed precision on the CPU: trainings fit as in fp32, policies give fp32's commands
to within a small error, and `auto` picks bf16 only where the CPU computes it natively."""

import numpy as np
import pytest
import torch

from errors import UsageError
from tests.cli import smil_here
from tests.trainer.conftest import tiny_config
from tests.trainer.test_training import _frames
from trainer.checkpoint import load_checkpoint
from trainer.precision import cpu_autocast, cpu_has_native_bf16, resolve
from trainer.runtime import PolicyRuntime
from trainer.train import train


def test_a_tiny_data_set_is_fitted_in_bf16_and_its_products_are_bf16(tiny_view, tmp_path):
    with cpu_autocast("bf16"):  # the products really are bf16 (so the rest is not fp32's)
        assert torch.nn.Linear(4, 2)(torch.ones(1, 4)).dtype == torch.bfloat16
    with cpu_autocast("fp32"):
        assert torch.nn.Linear(4, 2)(torch.ones(1, 4)).dtype == torch.float32
    # the fit of tests/trainer/test_training.py's overfitting test, in bf16
    cfg = tiny_config("no_aug", dropout=0.0, epochs=60, lr=2e-3, lr_step_epochs=100,
                      steer_balance=0.0, cpu_precision="bf16")
    result = train(tiny_view, cfg, tmp_path / "bf16.ckpt", progress=False)
    assert load_checkpoint(result.checkpoint).config.cpu_precision == "bf16"
    assert next(result.model.parameters()).dtype == torch.float32  # the weights stay fp32
    x, task, target, _ = _frames(tiny_view, tiny_view.train_indices)
    with torch.no_grad():
        pred, _ = result.model.eval()(x, task)
    mse, var = float(((pred - target) ** 2).mean()), float(target.var(dim=0).mean())
    assert mse < 0.1 * var, (mse, var)


def test_a_policy_driven_in_bf16_gives_fp32s_commands_to_a_small_error(tiny_view, tmp_path):
    path = tmp_path / "p.ckpt"
    train(tiny_view, tiny_config(), path, progress=False, max_steps=20)
    images = np.ascontiguousarray(tiny_view.images[:64])
    tasks = tiny_view.task_index[:64]
    fp32 = PolicyRuntime.load(path).act_batch(images, tasks)
    bf16 = PolicyRuntime.load(path, precision="bf16").act_batch(images, tasks)
    assert bf16.dtype == np.float32 and bf16.shape == fp32.shape
    gap = np.abs(bf16 - fp32).max()
    assert 0 < gap < 0.02, gap  # bf16's, not fp32's, and close to them
    with pytest.raises(UsageError, match="the exported ones fp32"):
        PolicyRuntime.load(path, backend="torchscript", precision="bf16")


def test_auto_is_bf16_only_on_a_cpu_with_native_bf16(tmp_path):
    flags = "flags\t\t: fpu sse2 avx2 avx512f avx512bw"
    (tmp_path / "plain").write_text(f"processor\t: 0\n{flags}\n")
    (tmp_path / "bf16").write_text(f"processor\t: 0\n{flags} avx512_bf16\n")
    (tmp_path / "amx").write_text(f"processor\t: 0\n{flags} amx_tile amx_bf16\n")
    assert not cpu_has_native_bf16(tmp_path / "plain")
    assert cpu_has_native_bf16(tmp_path / "bf16") and cpu_has_native_bf16(tmp_path / "amx")
    assert not cpu_has_native_bf16(tmp_path / "missing")
    assert resolve("auto") == ("bf16" if cpu_has_native_bf16() else "fp32")
    assert resolve("fp32") == "fp32" and resolve("bf16") == "bf16"
    with pytest.raises(UsageError, match="auto, fp32, bf16"):
        resolve("fp16")
    with pytest.raises(ValueError, match="cpu_precision"):
        tiny_config(cpu_precision="fp16")


def test_the_commands_refuse_an_unknown_precision():
    for command in (("train", "--precision", "fast"), ("eval", "x.ckpt", "--map", "floor1", "--trials", "1",
                                                        "--precision", "fast"),
                    ("experiment", "table2", "--precision", "fast", "--data", "d", "--out", "o")):
        p = smil_here(*command, check=False)
        assert p.returncode == 2 and "precision must be one of auto, fp32, bf16" in p.stderr, p.stderr
