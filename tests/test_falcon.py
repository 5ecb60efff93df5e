"""Falcon's sampler and agent against closed-form policies: Tweedie, parity, NFE, distributions, bookkeeping."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from analytic import GaussianChunkPolicy, smooth_stream
from tiny_policy import TinyPolicy

from wrappers import FalconActionChunkWrapper, FalconConfig, FalconInputError, LatentBuffer, sample_chunk, tweedie


# (a) ---------------------------------------------------------------- Tweedie
@pytest.mark.parametrize("offsets", [(0.0,), (0.4, -0.4)])
def test_tweedie_equals_posterior_mean(offsets):
    policy = GaussianChunkPolicy(mode_offsets=offsets)
    g = torch.Generator().manual_seed(0)
    obs = torch.tensor([[[0.1, 0.01], [0.11, 0.01]]] * 4, dtype=torch.float64)
    x = torch.randn(4, 16, 2, generator=g, dtype=torch.float64)
    ts = torch.tensor([3, 20, 55, 99])
    est = tweedie(x, policy.predict_noise(obs, x, ts), policy.alphas_cumprod[ts], None)
    assert torch.allclose(est, policy.posterior_mean(obs, x, ts), atol=1e-9)


# (b) ---------------------------------------------------------------- parity
def _run(agent, stream):
    return np.stack([agent.act(o) for o in stream])


@pytest.mark.parametrize("solver,steps", [("ddpm", 100), ("ddpm", 20), ("ddim", 16), ("dpmsolver++", 16)])
def test_falcon_off_and_delta_one_equal_plain(solver, steps):
    policy = TinyPolicy()
    stream = np.random.default_rng(0).normal(size=(40, 3)).cumsum(0)
    plain = FalconActionChunkWrapper(policy, solver, steps, seed=3)
    explore = FalconActionChunkWrapper(policy, solver, steps, falcon=FalconConfig(delta=1.0, epsilon=1e9), seed=3)
    a, b = _run(plain, stream), _run(explore, stream)
    assert np.array_equal(a, b)
    assert [d["nfe"] for d in plain.decision_stats] == [d["nfe"] for d in explore.decision_stats]
    assert all(d["nfe"] == plain.solver.num_steps for d in plain.decision_stats)


def test_wrapper_first_decision_equals_sample_chunk():
    policy = TinyPolicy()
    agent = FalconActionChunkWrapper(policy, "ddpm", 30, seed=11)
    obs = np.array([1.0, -2.0, 0.5])
    actions = np.stack([agent.act(obs) for _ in range(8)])
    hist = policy.normalize_obs(torch.tensor(obs, dtype=torch.float32)).expand(2, 3)[None]
    latents = sample_chunk(policy, hist, "ddpm", 30, generator=torch.Generator().manual_seed(11))
    expect = policy.unnormalize_action(latents[0, 1:9]).numpy()
    assert np.allclose(actions, expect, atol=1e-6)


# (c) ---------------------------------------------------------------- NFE and distributions
N_ENVS, DECISIONS = 256, 12


def _chunks(policy, falcon, seed):
    """Executed actions of every decision for N_ENVS envs on the same smooth stream: [D, N, T_a, D_a]."""
    agent = FalconActionChunkWrapper(policy, "ddpm", 100, falcon=falcon, seed=seed)
    stream = smooth_stream(DECISIONS * policy.action_steps)
    acts = np.stack([agent.act(np.tile(o, (N_ENVS, 1))) for o in stream])  # [T, N, D_a]
    acts = acts.reshape(DECISIONS, policy.action_steps, N_ENVS, -1).transpose(0, 2, 1, 3)
    return acts, np.mean([d["nfe"] for d in agent.decision_stats]), agent


FALCON = FalconConfig(epsilon=0.05, delta=0.1, k_min=10, buffer_size=50, kappa=1.0)


def test_falcon_cuts_nfe_and_keeps_gaussian_distribution():
    """DDPM-100 with Falcon on a slowly moving stream: >= 2x fewer NFE, same chunk mean and covariance.

    The literal scheme restarts from latents one chunk behind, so on faster streams its chunks lag
    the target by a fraction of v * T_a per decision (test_shift_... measures that); at v = 5e-4
    the lag is far below what 256 envs can resolve.
    """
    policy = GaussianChunkPolicy()
    plain, nfe_plain, _ = _chunks(policy, None, seed=0)
    fal, nfe_fal, agent = _chunks(policy, FALCON, seed=10_000)
    assert nfe_plain == 100
    assert nfe_plain / nfe_fal >= 2.0, f"NFE plain {nfe_plain} vs Falcon {nfe_fal:.1f}"
    reused = [d for d in agent.decision_stats if d["source_step"] is not None]
    assert len(reused) > 0.6 * len(agent.decision_stats)
    worst = {"z": 0.0, "trace": 1.0, "cov": 0.0}
    for d in range(1, DECISIONS):
        p, f = plain[d].reshape(N_ENVS, -1), fal[d].reshape(N_ENVS, -1)
        z = (f.mean(0) - p.mean(0)) / np.sqrt(f.var(0) / N_ENVS + p.var(0) / N_ENVS)
        assert np.abs(z).max() < 4.5, f"decision {d}: mean differs, max |z| = {np.abs(z).max():.2f}"
        cp, cf = np.cov(p.T), np.cov(f.T)
        assert 0.8 < np.trace(cf) / np.trace(cp) < 1.25, f"decision {d}: total variance ratio"
        assert np.linalg.norm(cf - cp) / np.linalg.norm(cp) < 0.3, f"decision {d}: covariance differs"
        worst["z"] = max(worst["z"], float(np.abs(z).max()))
        worst["trace"] = max(worst["trace"], np.trace(cf) / np.trace(cp), np.trace(cp) / np.trace(cf), key=abs)
        worst["cov"] = max(worst["cov"], float(np.linalg.norm(cf - cp) / np.linalg.norm(cp)))
    print(
        f"\n[gaussian] NFE plain {nfe_plain:.1f} Falcon {nfe_fal:.1f} ({nfe_plain / nfe_fal:.2f}x); "
        f"max |z| of means {worst['z']:.2f}; worst trace ratio {worst['trace']:.3f}; "
        f"max rel. cov. difference {worst['cov']:.3f}; reused {len(reused)}/{len(agent.decision_stats)}"
    )


def test_falcon_keeps_mode_frequencies_of_mixture():
    policy = GaussianChunkPolicy(sd_offset=0.05, mode_offsets=(0.4, -0.4))
    plain, nfe_plain, _ = _chunks(policy, None, seed=1)
    fal, nfe_fal, _ = _chunks(policy, FALCON, seed=20_000)
    assert nfe_plain / nfe_fal >= 2.0, f"NFE plain {nfe_plain} vs Falcon {nfe_fal:.1f}"
    mean = np.array(smooth_stream(DECISIONS * policy.action_steps))[:, 0].reshape(DECISIONS, -1)
    shares = []
    for d in range(DECISIONS):
        mode_p = (plain[d].mean(axis=(1, 2)) > mean[d].mean()).mean()
        mode_f = (fal[d].mean(axis=(1, 2)) > mean[d].mean()).mean()
        pooled = (mode_p + mode_f) / 2
        z = (mode_f - mode_p) / np.sqrt(2 * pooled * (1 - pooled) / N_ENVS)
        assert abs(z) < 4.0, f"decision {d}: mode share plain {mode_p:.2f} vs Falcon {mode_f:.2f}"
        assert 0.38 < mode_f < 0.62
        shares.append((mode_p, mode_f, z))
    print(
        f"\n[mixture] NFE plain {nfe_plain:.1f} Falcon {nfe_fal:.1f} ({nfe_plain / nfe_fal:.2f}x); mode+ share "
        f"plain {np.mean([s[0] for s in shares]):.3f} Falcon {np.mean([s[1] for s in shares]):.3f}; "
        f"max |z| {max(abs(s[2]) for s in shares):.2f}"
    )


def test_shift_realigns_reused_latents_on_faster_stream():
    """On a faster stream the literal scheme reuses latents one chunk behind and lags (replays old
    actions); shift=True time-aligns them first: less lag, and more latents pass the threshold."""
    policy = GaussianChunkPolicy(sd_offset=0.1, sd_iid=0.01)
    stream = smooth_stream(10 * policy.action_steps, v=0.01)
    lag, nfe = {}, {}
    for shift in (False, True):
        cfg = FalconConfig(epsilon=0.05, delta=0.1, k_min=10, shift=shift)
        agent = FalconActionChunkWrapper(policy, "ddpm", 100, falcon=cfg, seed=0)
        acts = np.stack([agent.act(np.tile(o, (64, 1))) for o in stream])[:, :, 0]
        bias = (acts - np.array(stream)[:, :1]).reshape(10, -1).mean(1)  # signed error per decision
        lag[shift] = np.abs(bias[1:]).mean()
        nfe[shift] = np.mean([d["nfe"] for d in agent.decision_stats])
    assert lag[True] < 0.75 * lag[False], lag
    assert nfe[True] < nfe[False], nfe


# (d) ---------------------------------------------------------------- eviction
def test_eviction_oldest_decision_then_highest_noise():
    buf = LatentBuffer(capacity=4, horizon=2, latent_dim=1)

    def chain(grids, step):
        g = torch.tensor(grids)
        buf.insert(g.float()[:, None, None].expand(-1, 2, 1) + 100 * step, g, g * 10, torch.zeros(len(g), 1), step)

    chain([3, 2, 1], step=0)
    chain([5, 4], step=8)
    entries = sorted(zip(buf.step.tolist(), buf.grid_index.tolist(), strict=True))
    assert entries == [(0, 1), (0, 2), (8, 4), (8, 5)]  # step 0's noisiest (grid 3) went first
    chain([9, 8, 7], step=16)
    assert sorted(zip(buf.step.tolist(), buf.grid_index.tolist(), strict=True)) == [(8, 4), (16, 7), (16, 8), (16, 9)]
    assert torch.equal(buf.latents[:, 0, 0], buf.grid_index.float() + 100 * buf.step)  # rows stay together


def test_bulk_insert_equals_one_by_one_insertion():
    rng = np.random.default_rng(0)
    cap = 7
    buf = LatentBuffer(cap, 1, 1)
    ref: list[tuple[int, int]] = []
    for step in range(0, 200, 8):
        start = int(rng.integers(1, 15))
        grids = list(range(start, 0, -1))  # solver order: noisiest first
        for g in grids:  # the rule applied literally, one latent at a time
            if len(ref) == cap:
                ref.remove(min(ref, key=lambda e: (e[0], -e[1])))
            ref.append((step, g))
        g = torch.tensor(grids)
        buf.insert(torch.zeros(len(g), 1, 1), g, g, torch.zeros(len(g), 1), step)
        assert sorted(zip(buf.step.tolist(), buf.grid_index.tolist(), strict=True)) == sorted(ref)


# (e) ---------------------------------------------------------------- bookkeeping
def test_executed_slice_reference_alignment_and_reset():
    policy = GaussianChunkPolicy(sd_offset=1e-4, sd_iid=1e-4)
    stream = smooth_stream(40, v=0.01)
    agent = FalconActionChunkWrapper(policy, "ddim", 16, falcon=FalconConfig(delta=0.0, k_min=0), seed=0)
    acts = np.stack([agent.act(o) for o in stream])
    # position s = T_o - 1 of the chunk covers the decision's own env step: actions track the stream
    assert np.abs(acts[:, 0] - np.array(stream)[:, 0]).max() < 2e-3
    # the reference P[T_a:] lines up with the new chunk's [:T_p - T_a]: near-zero distance, not v * T_a
    later = agent.decision_stats[1:]
    assert all(d["min_distance"] < 2e-3 for d in later), [d["min_distance"] for d in later]
    env = agent._envs[0]
    assert env.reference.shape == (policy.horizon - policy.action_steps, policy.action_dim)
    assert len(env.buffer) > 0
    agent.reset()
    env = agent._envs[0]
    assert env.reference is None and len(env.buffer) == 0 and env.t == 0
    agent.act([0.5, 0.0])
    assert torch.equal(agent._hist[0, 0], agent._hist[0, 1])  # history padded with the first obs
    last = agent.decision_stats[-1]
    assert last["step"] == 0 and last["nfe"] == 16 and last["source_step"] is None


def test_action_steps_override_decides_every_t_a_steps_and_keeps_alignment():
    policy = GaussianChunkPolicy(sd_offset=1e-4, sd_iid=1e-4)
    stream = smooth_stream(40, v=0.01)
    agent = FalconActionChunkWrapper(
        policy, "ddim", 16, falcon=FalconConfig(delta=0.0, k_min=0), seed=0, action_steps=3
    )
    acts = np.stack([agent.act(o) for o in stream])
    assert [d["step"] for d in agent.decision_stats] == list(range(0, 40, 3))
    assert np.abs(acts[:, 0] - np.array(stream)[:, 0]).max() < 2e-3
    assert all(d["min_distance"] < 2e-3 for d in agent.decision_stats[1:])  # the longer tail still lines up
    assert agent._envs[0].reference.shape == (policy.horizon - 3, policy.action_dim)
    assert policy.action_steps != 3  # the policy itself is untouched
    with pytest.raises(FalconInputError, match="executed slice"):
        FalconActionChunkWrapper(policy, "ddim", 16, action_steps=policy.horizon)


def test_decision_stats_fields():
    policy = GaussianChunkPolicy()
    agent = FalconActionChunkWrapper(policy, "ddpm", 100, falcon=FALCON, seed=0)
    for o in smooth_stream(32):
        agent.act(o)
    keys = {
        "nfe",
        "nfe_denoise",
        "nfe_score",
        "score_batch",
        "start_index",
        "start_timestep",
        "source_step",
        "explored",
        "empty_candidates",
        "latency_ms",
    }
    for d in agent.decision_stats:
        assert keys <= d.keys()
        assert d["nfe"] == d["nfe_denoise"] + d["nfe_score"]
        assert d["start_timestep"] == int(agent.solver.timestep_at(torch.tensor([d["start_index"]]))[0])
        if d["source_step"] is not None:
            assert d["source_step"] < d["step"] and d["nfe_score"] == 1 and d["start_index"] < 100
    assert [d["step"] for d in agent.decision_stats] == [0, 8, 16, 24]


# (f) ---------------------------------------------------------------- batch of envs
def test_batch_equals_independent_agents():
    policy = TinyPolicy()
    cfg = FalconConfig(epsilon=50.0, delta=0.3, k_min=2, buffer_size=20, shift=True)
    rng = np.random.default_rng(1)
    stream = rng.normal(size=(30, 3, 3)).cumsum(0)
    batch = FalconActionChunkWrapper(policy, "ddpm", 20, falcon=cfg, seed=5, autoreset_mode="same_step")
    singles = [FalconActionChunkWrapper(policy, "ddpm", 20, falcon=cfg, seed=5 + i) for i in range(3)]
    for t, obs in enumerate(stream):
        if t == 17:  # reset env 1 alone, as a vector env does on termination
            batch.reset(seed=[99], env_ids=[1])
            singles[1].reset(seed=99)
        out = batch.act(obs)
        for i, s in enumerate(singles):
            assert np.allclose(out[i], s.act(obs[i]), atol=1e-5), (t, i)
    by_env = {
        i: [(d["nfe"], d["start_index"], d["explored"]) for d in batch.decision_stats if d["env"] == i]
        for i in range(3)
    }
    for i, s in enumerate(singles):
        assert by_env[i] == [(d["nfe"], d["start_index"], d["explored"]) for d in s.decision_stats]
    assert any(d["source_step"] is not None for d in batch.decision_stats)


def test_wider_latent_executes_action_dims_only():
    """An inpainting-style policy whose latent carries extra dims after the actions."""
    policy = TinyPolicy(latent_dim=5)
    agent = FalconActionChunkWrapper(policy, "ddim", 8, falcon=FalconConfig(epsilon=50.0, delta=0.0), seed=0)
    acts = np.stack([agent.act(np.ones(3) * t) for t in range(24)])
    assert acts.shape == (24, 2)
    assert agent._envs[0].buffer.latents.shape[1:] == (16, 5)
    assert agent._envs[0].reference.shape == (8, 2)
    assert any(d["source_step"] is not None for d in agent.decision_stats)


def test_one_network_call_per_solver_step_for_the_batch():
    policy = GaussianChunkPolicy()
    agent = FalconActionChunkWrapper(policy, "ddim", 16, seed=0)
    agent.act(np.zeros((5, 2)))
    assert policy.predict_calls == 16 and policy.predict_rows == 80


# ---------------------------------------------------------------- errors
def test_bad_inputs_raise_clear_errors():
    policy = TinyPolicy()
    agent = FalconActionChunkWrapper(policy, "ddim", 4, seed=0)
    with pytest.raises(FalconInputError, match=r"expected obs of shape \(3,\) or \(N, 3\).*got \(5,\)"):
        agent.act(np.zeros(5))
    with pytest.raises(FalconInputError, match="non-finite"):
        agent.act(np.array([0.0, np.nan, 1.0]))
    with pytest.raises(FalconInputError, match="numeric"):
        agent.act(["a", "b", "c"])
    agent.act(np.zeros((2, 3)))
    with pytest.raises(FalconInputError, match="batch of 2"):
        agent.act(np.zeros((3, 3)))

    class NaNPolicy(TinyPolicy):
        def predict_noise(self, obs, latents, timesteps):
            return torch.full_like(latents, float("nan"))

    with pytest.raises(FloatingPointError, match="non-finite"):
        FalconActionChunkWrapper(NaNPolicy(), "ddim", 4).act(np.zeros(3))

    class WrongShape(TinyPolicy):
        def predict_noise(self, obs, latents, timesteps):
            return latents[:, :, :1]

    with pytest.raises(FalconInputError, match=r"shape \(1, 16, 2\), got \(1, 16, 1\)"):
        FalconActionChunkWrapper(WrongShape(), "ddim", 4).act(np.zeros(3))
    with pytest.raises(FalconInputError, match="lacks protocol"):
        FalconActionChunkWrapper(object())
    with pytest.raises(ValueError, match="dist"):
        FalconConfig(dist="cosine")


def test_seeded_runs_reproduce():
    policy = GaussianChunkPolicy()
    runs = []
    for _ in range(2):
        agent = FalconActionChunkWrapper(policy, "ddpm", 100, falcon=FALCON, seed=42)
        runs.append(np.stack([agent.act(o) for o in smooth_stream(48)]))
    assert np.array_equal(runs[0], runs[1])


def test_score_stride_scores_every_sth_noise_level():
    policy = GaussianChunkPolicy()
    batches = {}
    for stride in (1, 4):
        cfg = FalconConfig(epsilon=0.05, delta=0.0, k_min=10, buffer_size=50, score_stride=stride)
        agent = FalconActionChunkWrapper(policy, "ddpm", 100, falcon=cfg, seed=0)
        for o in smooth_stream(40):
            agent.act(o)
        batches[stride] = [d["score_batch"] for d in agent.decision_stats[1:]]
        assert all(d["nfe"] == d["nfe_denoise"] + d["nfe_score"] for d in agent.decision_stats)
    for full, strided in zip(batches[1], batches[4], strict=True):
        assert strided == -(-full // 4)  # ceil(full / 4) of the eligible latents
    with pytest.raises(ValueError, match="score_stride"):
        FalconConfig(score_stride=0)


def _scored(cfg: FalconConfig, steps: int = 40) -> FalconActionChunkWrapper:
    agent = FalconActionChunkWrapper(GaussianChunkPolicy(), "ddpm", 100, falcon=cfg, seed=0)
    for o in smooth_stream(steps):
        agent.act(o)
    return agent


def test_max_scored_caps_the_scoring_call_at_the_least_noisy_latents_above_k_min():
    full = _scored(FalconConfig(epsilon=0.05, delta=0.0, k_min=10))
    capped = _scored(FalconConfig(epsilon=0.05, delta=0.0, k_min=10, max_scored=3))
    assert all(d["score_batch"] <= 3 for d in capped.decision_stats)
    assert (
        max(d["score_batch"] for d in capped.decision_stats) == 3 < max(d["score_batch"] for d in full.decision_stats)
    )
    # every start it picked is among the 3 least noisy eligible levels: timestep 10, 11, 12 on DDPM's unit grid
    starts = [d["start_timestep"] for d in capped.decision_stats if d["source_step"] is not None]
    assert starts and all(10 <= t <= 12 for t in starts)
    with pytest.raises(ValueError, match="max_scored"):
        FalconConfig(max_scored=-1)


def test_recent_only_scores_only_the_previous_decisions_chain():
    agent = _scored(FalconConfig(epsilon=0.05, delta=0.0, k_min=10, recent_only=True))
    stats = agent.decision_stats
    steps = [d["step"] for d in stats]
    for prev, d in zip(steps, stats[1:], strict=False):
        if d["source_step"] is not None:
            assert d["source_step"] == prev  # never an older decision's latent
    full = _scored(FalconConfig(epsilon=0.05, delta=0.0, k_min=10))
    assert sum(d["score_batch"] for d in stats) < sum(d["score_batch"] for d in full.decision_stats)
    with pytest.raises(ValueError, match="recent_only must be True or False"):
        FalconConfig(recent_only=1)


def test_the_later_options_stay_out_of_records_at_their_defaults():
    """Records and resumable run keys made before ``max_scored`` and ``recent_only`` keep their identity."""
    assert "max_scored" not in FalconConfig().to_dict() and "recent_only" not in FalconConfig().to_dict()
    assert FalconConfig(**FalconConfig(recent_only=True).to_dict()).recent_only is True  # round trip
