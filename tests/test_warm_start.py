"""Warm-start baselines (fixed start index, no scoring): NFE, what they start from, and errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tiny_policy import TinyPolicy

from wrappers import FalconActionChunkWrapper, FalconConfig, FalconInputError, WarmStartConfig
from wrappers.warm_start import noised, shifted_chunk


class ZeroNoisePolicy(TinyPolicy):
    """Predicts zero noise: a deterministic DDIM chain then maps x_t to x_t / sqrt(abar_t) exactly."""

    def predict_noise(self, obs, latents, timesteps):
        return torch.zeros_like(latents)


def _run(agent: FalconActionChunkWrapper, decisions: int, obs_dim: int = 3) -> list[np.ndarray]:
    chunks = []
    for k in range(decisions * agent.spec.action_steps):
        a = agent.act(np.full(obs_dim, 0.1 * k, dtype=np.float32))
        if k % agent.spec.action_steps == 0:
            chunks.append(a)
    return chunks


def test_shifted_chunk_holds_the_last_position():
    clean = torch.arange(8.0).reshape(4, 2)
    assert torch.equal(shifted_chunk(clean, 1), torch.tensor([[2.0, 3], [4, 5], [6, 7], [6, 7]]))
    assert torch.equal(shifted_chunk(clean, 0), clean)
    z = torch.ones(4, 2)
    assert torch.allclose(noised(clean, 0.25, z), 0.5 * clean + np.sqrt(0.75) * z)


@pytest.mark.parametrize("source", ["chunk", "chain"])
def test_warm_start_runs_the_fixed_number_of_steps_after_the_first_decision(source):
    agent = FalconActionChunkWrapper(TinyPolicy(), "ddpm", 100, warm_start=WarmStartConfig(30, source), seed=0)
    _run(agent, 4)
    assert [d["nfe"] for d in agent.decision_stats] == [100, 30, 30, 30]
    assert [d["source_step"] for d in agent.decision_stats] == [None, 0, 8, 16]
    assert all(d["nfe_score"] == 0 for d in agent.decision_stats)


def test_chunk_warm_start_starts_from_the_shifted_previous_chunk():
    policy = ZeroNoisePolicy(clip_sample=False)
    agent = FalconActionChunkWrapper(policy, "ddim", 16, warm_start=WarmStartConfig(1, "chunk"), seed=0)
    clean = []
    orig = agent._decide

    def spy(rows):  # keep each decision's full clean chunk (normalized), as the agent stores it
        orig(rows)
        clean.append(agent._envs[0].warm.clone())

    agent._decide = spy
    _run(agent, 3)
    ab = float(policy.alphas_cumprod[agent.solver.timestep_at(torch.tensor(1))])
    for prev, new in zip(clean, clean[1:], strict=False):
        # zero-noise DDIM returns x_t / sqrt(abar): the shifted chunk plus sqrt((1 - abar) / abar) z
        resid = (new - shifted_chunk(prev, 8)) / np.sqrt((1 - ab) / ab)
        assert abs(float(resid.std()) - 1.0) < 0.3 and abs(float(resid.mean())) < 0.3


def test_chain_warm_start_reuses_the_previous_chain_exactly():
    agent = FalconActionChunkWrapper(ZeroNoisePolicy(), "ddim", 16, warm_start=WarmStartConfig(8, "chain"), seed=0)
    chunks = _run(agent, 3)
    # zero noise: restarting from the previous chain's latent at index 8 gives the previous chunk again
    assert np.array_equal(chunks[0], chunks[1]) and np.array_equal(chunks[1], chunks[2])
    plain = _run(FalconActionChunkWrapper(ZeroNoisePolicy(), "ddim", 16, seed=0), 2)
    assert not np.array_equal(plain[0], plain[1])  # without reuse each decision starts from new noise


def test_warm_start_is_refused_with_falcon_or_too_many_steps():
    with pytest.raises(FalconInputError, match="without falcon"):
        FalconActionChunkWrapper(TinyPolicy(), "ddim", 16, falcon=FalconConfig(), warm_start=WarmStartConfig(4))
    with pytest.raises(FalconInputError, match="exceeds"):
        FalconActionChunkWrapper(TinyPolicy(), "ddim", 16, warm_start=WarmStartConfig(20))
    with pytest.raises(ValueError, match="source"):
        WarmStartConfig(4, "tail")
