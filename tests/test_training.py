"""The training objective beside the model (``DiffusionPolicy.compute_loss``) and the training pieces in
``checkpoints.training`` and ``falcon_cli.dataset``."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from checkpoints.policy import DiffusionPolicy, build_net
from checkpoints.training import EMA, arch_of, lr_factor, make_optimizer, model_config
from falcon_cli.dataset import window_indices
from falcon_cli.training_run import SCHEDULER
from wrappers import make_alphas_cumprod

B, T_O, T_P, D_O, D_A = 6, 2, 4, 3, 2
MODELS = {
    "unet": model_config("unet", "8,16", 3, 8, 0, 0, 0, 0.0),
    "transformer": model_config("transformer", "", 0, 0, layers=1, heads=2, emb=16, attn_dropout=0.0),
}


def _policy(arch: str) -> DiffusionPolicy:
    config = {
        "obs_dim": D_O,
        "action_dim": D_A,
        "obs_steps": T_O,
        "horizon": T_P,
        "action_steps": 2,
        "model": MODELS[arch],
        "scheduler": dict(SCHEDULER),
        "normalizer": {
            "obs": {"scale": [1.0] * D_O, "offset": [0.0] * D_O},
            "action": {"scale": [1.0] * D_A, "offset": [0.0] * D_A},
        },
    }
    torch.manual_seed(0)
    return DiffusionPolicy(config, build_net(config))


def _batch() -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    return torch.rand(B, T_O, D_O, generator=g) * 2 - 1, torch.rand(B, T_P, D_A, generator=g) * 2 - 1


def test_the_training_schedule_is_the_one_the_policy_samples_with():
    """The scheduler config ``falcon train`` writes gives the DDPM 100 / squaredcos_cap_v2 schedule it always used."""
    torch.testing.assert_close(
        _policy("unet").alphas_cumprod, make_alphas_cumprod(100, "squaredcos_cap_v2"), rtol=0, atol=0
    )


@pytest.mark.parametrize("arch", ["unet", "transformer"])
@pytest.mark.parametrize("use_generator", [False, True])
def test_compute_loss_is_the_ddpm_epsilon_objective(arch, use_generator):
    policy = _policy(arch)
    obs, x0 = _batch()

    def rng() -> torch.Generator | None:
        if use_generator:
            return torch.Generator().manual_seed(7)
        torch.manual_seed(7)
        return None

    with torch.no_grad():
        loss = policy.compute_loss(obs, x0, generator=rng())
        g = rng()  # by hand: t first, then the noise
        t = torch.randint(0, 100, (B,), generator=g)
        noise = torch.randn(B, T_P, D_A, generator=g)
        a = make_alphas_cumprod(100, "squaredcos_cap_v2")[t][:, None, None]
        xt = a.sqrt() * x0 + (1 - a).sqrt() * noise
        cond = obs.flatten(1) if arch == "unet" else obs  # global FiLM conditioning vs one token per obs step
        expected = ((policy.net(xt, t, cond) - noise) ** 2).mean()
    assert loss.shape == ()
    torch.testing.assert_close(loss, expected, rtol=0, atol=0)


def test_compute_loss_with_a_generator_leaves_the_global_rng_alone():
    policy = _policy("unet")
    obs, x0 = _batch()
    torch.manual_seed(3)
    before = torch.get_rng_state()
    with torch.no_grad():
        policy.compute_loss(obs, x0, generator=torch.Generator().manual_seed(0))
    assert torch.equal(torch.get_rng_state(), before)


@pytest.mark.parametrize("arch", ["unet", "transformer"])
def test_a_few_optimizer_steps_lower_the_loss_on_a_fixed_batch(arch):
    policy = _policy(arch)
    obs, x0 = _batch()

    def loss() -> torch.Tensor:  # the same timesteps and noise each time: a plain regression target
        return policy.compute_loss(obs, x0, generator=torch.Generator().manual_seed(0))

    with torch.no_grad():
        start = loss().item()
    opt = make_optimizer(policy.net, arch_of(policy.config["model"]), lr=3e-3)
    for _ in range(20):
        opt.zero_grad(set_to_none=True)
        loss().backward()
        opt.step()
    with torch.no_grad():
        assert loss().item() < 0.7 * start


def test_lr_schedule_warms_up_then_decays_to_zero():
    factors = [lr_factor(s, 1000, warmup=500) for s in range(1001)]
    assert factors[0] == pytest.approx(1 / 500) and factors[499] == 1.0
    assert all(a < b for a, b in zip(factors[:500], factors[1:500], strict=False))
    assert all(a >= b for a, b in zip(factors[499:], factors[500:], strict=False)) and factors[-1] == 0.0


def test_ema_starts_at_the_weights_and_follows_them():
    net = torch.nn.Linear(2, 2)
    ema = EMA(net)
    assert not ema.model.training and not any(p.requires_grad for p in ema.model.parameters())
    with torch.no_grad():
        net.weight.add_(1.0)
    ema.update(net)  # decay 1 - 2^-0.75 at the first step
    decay = 1 - 2**-0.75
    target = net.weight.detach() - 1.0 * decay
    torch.testing.assert_close(ema.model.weight, target)


def test_windows_are_edge_padded_within_each_episode():
    w = window_indices(np.array([3, 5]), horizon=3, pad_before=1, pad_after=1)
    assert w.tolist() == [[0, 0, 1], [0, 1, 2], [1, 2, 2], [3, 3, 4], [3, 4, 4]]


def test_unknown_arch_is_refused():
    with pytest.raises(ValueError, match="unknown --arch"):
        model_config("mlp", "", 0, 0, 0, 0, 0, 0.0)
