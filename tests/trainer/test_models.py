"""The network: SMIL's routing, the baselines as variants, distinct sub-policies."""

import pytest
import torch

from tests.trainer.conftest import tiny_config
from trainer.config import VARIANTS
from trainer.models import build_model
from trainer.train import train


def _grads(variant, task):
    net = build_model(tiny_config(variant, dropout=0.0))
    x = torch.rand(1, 3, 24, 32)
    pred, _ = net(x, torch.tensor([task]))
    pred.sum().backward()
    return {(i, name): p.l1.weight.grad if name == "l1" else getattr(p, name).weight.grad
            for i, p in enumerate(net.policies) for name in ("l1", "l2", "l3")}


def _nonzero(g):
    return g is not None and bool(g.abs().sum() > 0)


def test_smil_sends_gradient_to_layers_1_2_of_all_and_layer_3_of_its_own_task():
    g = _grads("smil", task=2)
    for i in range(4):
        assert _nonzero(g[(i, "l1")]) and _nonzero(g[(i, "l2")])
        assert _nonzero(g[(i, "l3")]) == (i == 2)


def test_multihead_sends_gradient_to_its_own_sub_policy_only():
    g = _grads("multihead", task=1)
    for i in range(4):
        for layer in ("l1", "l2", "l3"):
            assert _nonzero(g[(i, layer)]) == (i == 1)


def test_plain_has_one_head_and_ignores_the_task():
    net = build_model(tiny_config("plain")).eval()
    assert len(net.policies) == 1
    x = torch.rand(3, 3, 24, 32)
    a, _ = net(x, torch.tensor([0, 1, 2]))
    b, _ = net(x, torch.tensor([3, 3, 3]))
    assert torch.equal(a, b)


def test_sub_policies_are_four_distinct_modules():
    net = build_model(tiny_config())
    ids = {id(p.l1.weight) for p in net.policies}
    assert len(ids) == 4
    assert not torch.equal(net.policies[0].l1.weight, net.policies[1].l1.weight)


def test_variants_change_what_the_paper_says():
    assert build_model(tiny_config("no_env")).env_head is None
    assert build_model(tiny_config("no_dropout")).policies[0].drop.p == 0.0
    assert build_model(tiny_config("smil")).policies[0].drop.p == 0.2
    assert tiny_config("no_aug").augment is False and tiny_config("smil").augment is True
    assert tiny_config("plain").balanced_batches is False


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_each_variant_builds_and_trains_a_step(variant, tiny_view, tmp_path):
    result = train(tiny_view, tiny_config(variant), tmp_path / f"{variant}.ckpt", progress=False,
                   max_steps=2)
    assert result.checkpoint.exists() and result.metrics["steps"] == 2
    assert (result.metrics["env_accuracy"] is None) == (variant == "no_env")


def test_resnet18_backbone_gives_512_features():
    net = build_model(tiny_config(backbone="resnet18", pretrained=None, input_size=(64, 48)))
    assert net.backbone(torch.rand(2, 3, 48, 64)).shape == (2, 512)


def test_the_lite_backbone_costs_half_the_multiply_adds_of_compact_at_160x120():
    """What makes it worth choosing on a CPU: the convolutions' multiply-adds, counted."""

    def conv_macs(backbone: str) -> int:
        net = build_model(tiny_config(backbone=backbone, input_size=(160, 120)))
        total = 0

        def count(module, _, out):
            nonlocal total
            k = module.kernel_size[0] * module.kernel_size[1] * module.in_channels
            total += out[0].numel() * k

        for m in net.backbone.modules():
            if isinstance(m, torch.nn.Conv2d):
                m.register_forward_hook(count)
        features = net.backbone(torch.rand(1, 3, 120, 160))
        assert features.shape == (1, 512)
        return total

    compact, lite = conv_macs("compact"), conv_macs("lite")
    assert 0.4 < lite / compact < 0.5, (compact, lite)
    with pytest.raises(ValueError, match="unknown backbone 'tiny'"):
        tiny_config(backbone="tiny")
