"""Decision records: one schema on every path, a bounded window with running totals, the factored start selection."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import torch
from analytic import GaussianChunkPolicy, smooth_stream
from tiny_policy import TinyPolicy

from falcon_cli.runner import DECISION_KEYS  # what the CLI reads from every decision_stats entry
from wrappers import FalconActionChunkWrapper, FalconConfig, FalconInputError, WarmStartConfig
from wrappers.decision import FIELDS, DecisionRecord, DecisionTotals

CLI_KEYS = set(DECISION_KEYS)
TIMING = ("latency_ms", "falcon_ms", "score_net_ms")
ARMS = {
    "plain": {},
    "falcon": {"falcon": FalconConfig(epsilon=50.0, delta=0.3, k_min=2, buffer_size=20)},
    "falcon-uniform": {"falcon": FalconConfig(epsilon=50.0, delta=0.2, k_min=2, buffer_size=20, kappa=1e3)},
    "falcon-kmin": {"falcon": FalconConfig(epsilon=50.0, delta=0.0, k_min=50, buffer_size=5)},
    "warm-chunk": {"warm_start": WarmStartConfig(6, "chunk")},
    "warm-chain": {"warm_start": WarmStartConfig(6, "chain")},
}


def _run(steps: int, n_envs: int = 1, **kw) -> FalconActionChunkWrapper:
    agent = FalconActionChunkWrapper(TinyPolicy(), "ddpm", 20, seed=5, autoreset_mode="same_step", **kw)
    stream = np.random.default_rng(0).normal(size=(steps, n_envs, 3)).cumsum(0).astype(np.float32)
    for t, obs in enumerate(stream):
        if n_envs > 1 and t == 17:
            agent.reset(seed=[99], env_ids=[1])
        agent.act(obs[0] if n_envs == 1 else obs)
    return agent


def _untimed(stats: list[dict]) -> list[dict]:
    return [{k: v for k, v in d.items() if k not in TIMING} for d in stats]


# ---------------------------------------------------------------- one schema
@pytest.mark.parametrize("arm", list(ARMS))
def test_record_schema_is_the_same_on_every_path(arm):
    agent = _run(40, 3, **ARMS[arm])
    records, stats = agent.decision_records, agent.decision_stats
    assert len(records) == len(stats) == 16
    assert all(type(r) is DecisionRecord for r in records)
    assert all(tuple(d) == FIELDS for d in stats)  # the same keys, in the same order, on every decision
    assert CLI_KEYS <= set(FIELDS)
    assert stats == [r.to_dict() for r in records]
    for d in stats:
        assert d["nfe"] == d["nfe_denoise"] + d["nfe_score"] and d["start_index"] == d["nfe_denoise"]
        assert d["batch_envs"] in (1, 2, 3) and d["falcon_ms"] >= 0 and d["score_net_ms"] >= 0
        assert isinstance(d["explored"], bool) and isinstance(d["empty_candidates"], bool)
        if d["nfe_score"] == 0:  # no scoring call for this env: the Falcon-only fields keep their defaults
            assert (d["score_batch"], d["score_call_batch"], d["candidates"], d["min_distance"]) == (0, 0, 0, None)
        else:
            assert d["score_call_batch"] >= d["score_batch"] > 0 and d["min_distance"] is not None
    if arm in ("plain", "warm-chunk", "warm-chain"):
        assert not any(d["explored"] or d["empty_candidates"] or d["nfe_score"] for d in stats)
    if arm == "plain":
        assert all(d["source_step"] is None and d["nfe"] == 20 for d in stats)
    if arm.startswith("warm"):
        assert [d["nfe"] for d in stats if d["env"] == 0] == [20, 6, 6, 6, 6]
    if arm == "falcon":
        assert any(d["explored"] for d in stats) and any(d["source_step"] is not None for d in stats)
        assert any(d["score_call_batch"] > d["score_batch"] for d in stats)  # envs scored together
    if arm == "falcon-kmin":  # nothing in the buffer at k_min: no scoring call, a fresh chain
        later = [d for d in stats if d["decision"] > 0]
        assert later and all(d["empty_candidates"] and d["nfe_score"] == 0 and d["nfe"] == 20 for d in later)


def test_record_defaults_and_to_dict():
    r = DecisionRecord(env=2, step=16, decision=2)
    assert r.to_dict() == {
        "env": 2,
        "step": 16,
        "decision": 2,
        "nfe": 0,
        "nfe_denoise": 0,
        "nfe_score": 0,
        "score_batch": 0,
        "score_call_batch": 0,
        "batch_envs": 1,
        "start_index": 0,
        "start_timestep": 0,
        "source_step": None,
        "explored": False,
        "empty_candidates": False,
        "candidates": 0,
        "min_distance": None,
        "latency_ms": 0.0,
        "falcon_ms": 0.0,
        "score_net_ms": 0.0,
    }
    with pytest.raises(AttributeError):
        r.nfe_scoring = 1  # slots: a misspelt field is an error, not a new key
    assert math.isnan(DecisionTotals().mean_nfe)


# ---------------------------------------------------------------- bounded window, running totals
@pytest.mark.parametrize("arm", ["plain", "falcon", "warm-chain"])
def test_window_is_bounded_and_totals_count_every_decision(arm):
    small = _run(320, stats_window=5, **ARMS[arm])
    full = _run(320, stats_window=None, **ARMS[arm])
    everything = full.decision_stats
    assert len(everything) == 40 and full.decision_totals.decisions == 40
    assert len(small.decision_stats) == len(small.decision_records) == 5
    assert _untimed(small.decision_stats) == _untimed(everything[-5:])  # the window is the last 5
    tot = small.decision_totals
    assert tot.decisions == 40
    assert tot.mean_nfe == sum(d["nfe"] for d in everything) / 40 == full.decision_totals.mean_nfe
    assert tot.nfe_denoise == sum(d["nfe_denoise"] for d in everything)
    assert tot.nfe_score == sum(d["nfe_score"] for d in everything)
    assert tot.reused == sum(d["source_step"] is not None for d in everything)
    assert tot.explored == sum(d["explored"] for d in everything)
    assert tot.latency_ms >= sum(r.latency_ms for r in small.decision_records) > 0
    assert tot.reused == {"plain": 0, "warm-chain": 39}.get(arm, tot.reused) and (arm == "plain") == (tot.reused == 0)


def test_window_counts_env_decisions_of_a_batch_and_survives_resets():
    agent = _run(40, 3, stats_window=4, **ARMS["falcon"])
    assert agent.decision_totals.decisions == 16 and len(agent.decision_stats) == 4
    # the last four env decisions, in order: env 1 (reset at t=17) at t=25 and 33 (its steps 8, 16), envs 0, 2 at 32
    assert [(d["env"], d["step"]) for d in agent.decision_stats] == [(1, 8), (0, 32), (2, 32), (1, 16)]
    agent.reset()
    assert agent.decision_totals.decisions == 16 and len(agent.decision_stats) == 4


def test_default_window_and_clearing():
    agent = _run(16)
    assert agent.stats_window == 1000 and agent._records.maxlen == 1000
    stats = agent.decision_stats
    stats.append({"nfe": -1})  # a returned list is a copy: changing it leaves the agent's records alone
    assert len(agent.decision_stats) == 2
    agent.clear_decision_stats()
    assert agent.decision_stats == [] and agent.decision_totals.decisions == 0
    agent.act(np.zeros(3, dtype=np.float32))
    assert len(agent.decision_stats) == 1 and agent.decision_totals.decisions == 1
    agent.clear_decision_stats()
    assert agent.decision_records == [] and agent.decision_totals == DecisionTotals()


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "10", [5]])
def test_stats_window_must_be_a_positive_int_or_none(bad):
    with pytest.raises(
        FalconInputError, match=rf"stats_window must be a positive int or None.*got {re.escape(repr(bad))}$"
    ):
        FalconActionChunkWrapper(TinyPolicy(), "ddim", 4, stats_window=bad)


def test_stats_window_accepts_numpy_ints_and_none():
    assert FalconActionChunkWrapper(TinyPolicy(), "ddim", 4, stats_window=np.int64(3)).stats_window == 3
    assert FalconActionChunkWrapper(TinyPolicy(), "ddim", 4, stats_window=None)._records.maxlen is None


# ---------------------------------------------------------------- the factored start selection
# (env, start_index, source_step) of a 3-env run, recorded with the agent before the selection was factored out;
# epsilon=50: every scored latent is a candidate, so the starts depend on the seeded draws only
GOLDEN = {
    "shift": [
        (0, 20, None), (1, 20, None), (2, 20, None), (0, 20, None), (1, 20, None), (2, 20, None), (0, 2, 8),
        (1, 2, 8), (2, 2, 8), (1, 20, None), (0, 2, 16), (2, 2, 8), (1, 2, 0), (0, 20, None), (2, 2, 24),
        (1, 2, 8),
    ],
    "stride": [
        (0, 20, None), (1, 20, None), (2, 20, None), (0, 3, 0), (1, 3, 0), (2, 3, 0), (0, 3, 8), (1, 3, 8),
        (2, 3, 8), (1, 20, None), (0, 3, 16), (2, 3, 16), (1, 3, 0), (0, 3, 8), (2, 20, None), (1, 20, None),
    ],
}  # fmt: skip
GOLDEN_CFG = {
    "shift": FalconConfig(epsilon=50.0, delta=0.3, k_min=2, buffer_size=20, shift=True),
    "stride": FalconConfig(epsilon=50.0, delta=0.2, k_min=6, buffer_size=12, score_stride=2, kappa=3.0),
}


@pytest.mark.parametrize("name", list(GOLDEN))
def test_selection_gives_the_same_starts_as_before(name):
    agent = FalconActionChunkWrapper(
        TinyPolicy(), "ddpm", 20, falcon=GOLDEN_CFG[name], seed=5, autoreset_mode="same_step"
    )
    stream = np.random.default_rng(3).normal(size=(40, 3, 3)).cumsum(0)
    for t, obs in enumerate(stream):
        if t == 17:
            agent.reset(seed=[99], env_ids=[1])
        agent.act(obs)
    assert [(d["env"], d["start_index"], d["source_step"]) for d in agent.decision_stats] == GOLDEN[name]


def _spy_starts(agent):
    """Record what every ``_select_starts`` call returned, with the env state it selected from."""
    calls = []
    orig = agent._select_starts

    def spy(envs, obs, records):
        before = [
            (e.warm, None if e.buffer is None else (e.buffer.latents, e.buffer.grid_index, e.buffer.step)) for e in envs
        ]
        x, start, net = orig(envs, obs, records)
        calls.append((x.clone(), start.clone(), records, before))
        return x, start, net

    agent._select_starts = spy
    return calls


@pytest.mark.parametrize("arm", ["plain", "falcon", "falcon-uniform", "warm-chunk", "warm-chain"])
def test_selected_starts_are_what_the_records_say(arm):
    agent = FalconActionChunkWrapper(TinyPolicy(), "ddpm", 20, seed=5, **ARMS[arm])
    calls = _spy_starts(agent)
    stream = np.random.default_rng(0).normal(size=(40, 3, 3)).cumsum(0).astype(np.float32)
    for obs in stream:
        agent.act(obs)
    assert len(calls) == 5
    reused = set()
    # the first decision starts every env from its own seeded Gaussian noise
    x0, start0, _, _ = calls[0]
    assert start0.tolist() == [20] * 3
    for i in range(3):
        assert torch.equal(x0[i], torch.randn((16, 2), generator=torch.Generator().manual_seed(5 + i)))
    for x, start, records, before in calls:
        assert start.tolist() == [r.start_index for r in records]
        for j, r in enumerate(records):
            warm, buf = before[j]
            if r.source_step is None:
                assert int(start[j]) == 20
            elif arm == "warm-chain":  # the previous chain's latent at the fixed index, unchanged
                assert int(start[j]) == 6 and torch.equal(x[j], warm)
            elif arm == "warm-chunk":
                assert int(start[j]) == 6 and not torch.equal(x[j], warm)
            else:  # Falcon without shift: exactly the buffered latent of that decision and grid index
                lat, gi, step = buf
                hit = (gi == start[j]) & (step == r.source_step)
                assert int(hit.sum()) == 1 and torch.equal(x[j], lat[hit][0])
                reused.add(int(start[j]))
    if arm == "falcon-uniform":  # kappa large: the starts spread over the buffer's noise levels
        assert len(reused) > 3


def test_one_scoring_call_per_decision_for_the_batch():
    policy = GaussianChunkPolicy()
    cfg = FalconConfig(epsilon=0.05, delta=0.1, k_min=10)
    agent = FalconActionChunkWrapper(policy, "ddim", 16, falcon=cfg, seed=0, stats_window=None)
    stream = np.array(smooth_stream(64, v=0.002), dtype=np.float32)
    for obs in stream:
        calls = policy.predict_calls
        agent.act(np.stack([obs + [0.02 * i, 0.0] for i in range(4)]).astype(np.float32))
        if policy.predict_calls > calls:  # a decision of all four envs
            recs = agent.decision_records[-4:]
            scored = any(r.nfe_score for r in recs)
            assert policy.predict_calls - calls == scored + max(r.start_index for r in recs)
            assert len({r.score_call_batch for r in recs if r.nfe_score}) <= 1
    assert agent.decision_totals.nfe_score > 0
