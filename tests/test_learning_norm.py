"""The fast per-image normalisation equals train-mode BatchNorm at batch 1, image by image (the
reference), in fp32 and bf16, NCHW and channels-last, forward and backward; and the greedy
action of a DenseNet-121 agent is the same with either."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pushgrasp.learning.agent import Agent
from pushgrasp.learning.config import AgentConfig, ModelConfig
from pushgrasp.learning.networks import PerImageBatchNorm2d, per_image_norm_reference
from pushgrasp.learning.synthetic import SyntheticWorkcell

SHAPES = [(5, 7, 9, 11), (3, 64, 10, 10), (2, 256, 4, 4), (1, 16, 20, 20)]


def _inputs(shape, channels_last: bool, dtype=torch.float32, offset: float = 0.0,
            seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    n, c = shape[:2]
    # per-image, per-channel means and spreads that differ, so a statistic shared across images
    # or channels (batch BN, layer norm) is visibly wrong
    mean = offset + 3.0 * torch.randn(n, c, 1, 1, generator=g)
    spread = 0.2 + torch.rand(n, c, 1, 1, generator=g) * 2.0
    x = (mean + spread * torch.randn(shape, generator=g)).to(dtype)
    return x.contiguous(memory_format=torch.channels_last) if channels_last else x


def _bn(c: int, seed: int = 1) -> PerImageBatchNorm2d:
    g = torch.Generator().manual_seed(seed)
    bn = PerImageBatchNorm2d(c)
    with torch.no_grad():
        bn.weight.copy_(0.5 + torch.rand(c, generator=g))
        bn.bias.copy_(torch.randn(c, generator=g))
    return bn


@pytest.mark.parametrize("channels_last", [False, True])
@pytest.mark.parametrize("shape", SHAPES)
def test_fast_norm_equals_reference_in_fp32_forward_and_backward(shape, channels_last):
    bn = _bn(shape[1])
    x = _inputs(shape, channels_last).requires_grad_(True)
    y = bn(x)
    assert y.is_contiguous(memory_format=torch.channels_last) == channels_last
    xr = x.detach().clone().requires_grad_(True)
    wr, br = bn.weight.detach().clone().requires_grad_(True), bn.bias.detach().clone() \
        .requires_grad_(True)
    ref = per_image_norm_reference(xr, wr, br, bn.eps)
    torch.testing.assert_close(y, ref, rtol=0, atol=1e-5)
    with torch.no_grad():  # the inference path (no autograd) gives the very same values
        assert torch.equal(bn(x), y.detach())
    # each image on its own is normalised: zero mean, unit variance before scale and shift
    z = (ref.detach() - bn.bias.detach().view(1, -1, 1, 1)) / bn.weight.detach().view(1, -1, 1, 1)
    torch.testing.assert_close(z.mean((2, 3)), torch.zeros(shape[:2]), rtol=0, atol=1e-4)
    g = torch.randn(shape, generator=torch.Generator().manual_seed(2))
    (y * g).sum().backward()
    (ref * g).sum().backward()
    for got, want in ((x.grad, xr.grad), (bn.weight.grad, wr.grad), (bn.bias.grad, br.grad)):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5 * float(want.abs().max()))


@pytest.mark.parametrize("channels_last", [False, True])
@pytest.mark.parametrize("shape", SHAPES[:3])
def test_fast_norm_in_bf16_is_within_one_bf16_step_of_the_fp32_reference(shape, channels_last):
    """bf16 input whose mean is large against its spread: statistics kept in bf16 would lose
    the spread (x - mean cancels); the fast path must stay within a bf16 rounding of the exact
    fp32 normalisation of the same bf16 values."""
    bn = _bn(shape[1])
    x = _inputs(shape, channels_last, torch.bfloat16, offset=20.0)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = bn(x)
        with torch.no_grad():
            assert torch.equal(bn(x), y)
    assert y.dtype == torch.bfloat16
    ref = per_image_norm_reference(x.float(), bn.weight, bn.bias, bn.eps)  # exact, fp32
    err = (y.float() - ref).abs()
    step = ref.abs().clamp_min(2.0 ** -6) * 2.0 ** -7  # one bf16 step (8 significant bits)
    assert bool((err <= step).all()), f"max error {float(err.max()):.4g} exceeds a bf16 step"


SIZE = 48


@pytest.fixture(scope="module")
def agent() -> Agent:
    """A paper-preset agent (DenseNet-121 trunks at stride 16) on small heightmaps."""
    cfg = ModelConfig(trunk="densenet121", trunk_scale=0.5, trunk_stride=16, num_rotations=6,
                      device="cpu", precision="fp32", channels_last="off")
    return Agent(cfg, AgentConfig(), heightmap_size=SIZE, seed=0)


def _layout(agent: Agent, channels_last: bool) -> Agent:
    """The same weights in channels-last or NCHW (what ``channels_last: on/off`` sets up)."""
    agent.online.set_channels_last(channels_last)
    if not channels_last:
        agent.online.to(memory_format=torch.contiguous_format)
    return agent


def _select(agent: Agent, precision: str):
    agent.amp_dtype = torch.bfloat16 if precision == "bf16" else None
    hm = SyntheticWorkcell(size=SIZE, n_objects=3, seed=3, block_half=4).observe()
    return agent.select(hm.color, hm.height, 0, np.random.default_rng(0), explore=False)


def _reference(monkeypatch) -> None:
    monkeypatch.setattr(PerImageBatchNorm2d, "forward", lambda self, x: per_image_norm_reference(
        x, self.weight, self.bias, self.eps))


@pytest.mark.parametrize("channels_last", [False, True])
def test_densenet_agent_chooses_the_same_action_with_fast_and_reference_norm(
        agent, channels_last, monkeypatch):
    """fp32: maps within 1e-4 of the Q range and the same action. bf16: the fast path is no
    further from the fp32 reference than the reference computed in bf16 is (both only round
    differently), and chooses the reference's bf16 action."""
    agent = _layout(agent, channels_last)
    assert agent.online.push.color_trunk.features.conv0.weight.is_contiguous(
        memory_format=torch.channels_last) == channels_last
    fast32, fast16 = _select(agent, "fp32"), _select(agent, "bf16")
    with monkeypatch.context() as m:
        _reference(m)
        ref32, ref16 = _select(agent, "fp32"), _select(agent, "bf16")
    key = lambda s: (s.action.primitive, s.action.rotation, s.action.row, s.action.col)  # noqa: E731
    assert key(fast32) == key(ref32)
    assert key(fast16) == key(ref16)
    for p in ("push", "grasp"):
        spread = float(np.ptp(ref32.maps[p]))
        # each norm layer agrees within 1e-5 (the tests above); through DenseNet's 120 of them
        # fp32 rounding alone reaches 1.4e-5 of the range with AVX2 kernels (AMD EPYC, family
        # 23) and less with AVX-512 ones, so the whole agent gets 1e-4: a wrong statistic moves
        # the maps by percents of it
        np.testing.assert_allclose(fast32.maps[p], ref32.maps[p], rtol=0, atol=1e-4 * spread)
        err_fast = np.abs(fast16.maps[p] - ref32.maps[p]).max()
        err_ref = np.abs(ref16.maps[p] - ref32.maps[p]).max()
        assert err_fast <= 1.5 * err_ref + 1e-3 * spread, (p, err_fast, err_ref, spread)
        assert err_fast < 0.25 * spread  # and bf16 is close at all (random weights)
