"""TransformerForDiffusion (DP-T): causal masking, the checkpoint round trip, training and Falcon with T_a = 1."""

from __future__ import annotations

import pytest
import torch
from cli_helpers import run_ok

from checkpoints import load_policy
from checkpoints.policy import DiffusionPolicy, save_policy
from checkpoints.training import model_config
from checkpoints.transformer import TransformerForDiffusion
from wrappers import FalconActionChunkWrapper, FalconConfig

T_P, T_O, D_A, D_O = 5, 3, 2, 16


def _net() -> TransformerForDiffusion:
    torch.manual_seed(0)
    return TransformerForDiffusion(D_A, D_A, T_P, T_O, D_O, n_layer=2, n_head=4, n_emb=32).eval()


@torch.inference_mode()
def test_action_token_sees_only_earlier_actions_and_observations():
    net = _net()
    x, obs, t = torch.randn(1, T_P, D_A), torch.randn(1, T_O, D_O), torch.tensor([7])
    base = net(x, t, obs)
    for j in range(T_P):  # changing action token j changes outputs at j.. only
        x2 = x.clone()
        x2[0, j] += 1.0
        diff = (net(x2, t, obs) - base).abs().amax(-1)[0]
        assert torch.all(diff[:j] == 0) and diff[j] > 0
    for k in range(T_O):  # action token i sees observation steps 0..i
        o2 = obs.clone()
        o2[0, k] += 1.0
        diff = (net(x, t, o2) - base).abs().amax(-1)[0]
        assert torch.all(diff[:k] == 0) and torch.all(diff[k:] > 0)
    assert (net(x, torch.tensor([60]), obs) - base).abs().amax() > 0  # the diffusion step conditions every token


def _config() -> dict:
    return {
        "env": "blockpush",
        "obs_type": "state",
        "obs_dim": D_O,
        "action_dim": D_A,
        "obs_steps": T_O,
        "horizon": T_P,
        "action_steps": 1,
        "action_start": T_O - 1,
        "model": model_config("transformer", "", 0, 0, layers=2, heads=4, emb=32, attn_dropout=0.3),
        "scheduler": {"num_train_timesteps": 100, "beta_schedule": "squaredcos_cap_v2", "clip_sample": True},
        "normalizer": {
            "obs": {"scale": [1.0] * D_O, "offset": [0.0] * D_O},
            "action": {"scale": [10.0] * D_A, "offset": [0.0] * D_A},
        },
    }


@torch.inference_mode()
def test_checkpoint_round_trip_keeps_the_transformer(tmp_path):
    config, net = _config(), _net()
    save_policy(tmp_path / "ckpt", config, net)
    policy = load_policy(tmp_path / "ckpt")
    assert isinstance(policy.net, TransformerForDiffusion) and not policy.net.training
    obs, x, t = torch.randn(3, T_O, D_O), torch.randn(3, T_P, D_A), torch.tensor([5, 50, 99])
    torch.testing.assert_close(policy.predict_noise(obs, x, t), net(x, t, obs), rtol=0, atol=0)


def test_falcon_runs_with_one_executed_action_per_decision():
    """T_a = 1 (Diffusion Policy's BlockPush setting): the reference is the previous chunk's last T_p - 1 actions."""
    policy = DiffusionPolicy(_config(), _net())
    agent = FalconActionChunkWrapper(policy, solver="ddim", num_inference_steps=10, falcon=FalconConfig(), seed=0)
    agent.reset()
    obs = torch.zeros(D_O).numpy()
    for _ in range(6):
        assert agent.act(obs).shape == (D_A,)
    stats = agent.decision_stats
    assert len(stats) == 6  # one decision per env step
    assert stats[0]["nfe_denoise"] == 10 and stats[0]["nfe_score"] == 0  # the first denoises from scratch
    for s in stats[1:]:  # later ones score the whole buffer in one batched call, unless they explore
        assert s["nfe_score"] == (0 if s["explored"] else 1)
    assert any(s["nfe_score"] == 1 for s in stats)


@pytest.mark.slow
def test_train_cli_transformer(tmp_path):
    data = tmp_path / "bp.zarr"
    run_ok(["collect", "blockpush", "--episodes", "2", "--out", str(data), "--workers", "1"])
    out = tmp_path / "ckpt"
    run_ok(
        ["train", "blockpush", "--data", str(data), "--out", str(out), "--arch", "transformer", "--layers", "1"]
        + ["--emb", "32", "--obs-steps", "3", "--horizon", "5", "--action-steps", "1", "--steps", "30"]
        + ["--batch-size", "16", "--threads", "1"]
    )
    policy = load_policy(out)
    assert policy.config["model"]["type"] == "TransformerForDiffusion"
    assert (policy.obs_steps, policy.horizon, policy.action_steps, policy.action_start) == (3, 5, 1, 2)
    assert policy.config["training"]["steps"] == 30
