"""Micro-benchmark of Falcon's own per-decision cost and each solver's arithmetic per step.

The network is stubbed to cost nothing (it returns a cached zero tensor), so what is timed is
Falcon's bookkeeping (buffer filter, Tweedie estimates, distances, selection, storing latents) and
the solvers' own update arithmetic. Run: ``python scripts/bench_overhead.py`` (add ``--threads N``).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from wrappers import FalconActionChunkWrapper, FalconConfig, LatentBuffer, make_alphas_cumprod, make_solver
from wrappers.solvers import SolverState


class FreeNetPolicy:
    """Protocol policy whose noise predictor costs (almost) nothing: a cached zero tensor per shape."""

    obs_steps, horizon, action_steps, obs_dim, action_dim = 2, 16, 8, 20, 7
    clip_sample = True

    def __init__(self) -> None:
        self.alphas_cumprod = make_alphas_cumprod(100, "squaredcos_cap_v2")
        self._zeros: dict[tuple, torch.Tensor] = {}

    def normalize_obs(self, obs: torch.Tensor) -> torch.Tensor:
        return obs

    def unnormalize_action(self, a: torch.Tensor) -> torch.Tensor:
        return a

    def predict_noise(self, obs, latents, timesteps):
        shape = tuple(latents.shape)
        if shape not in self._zeros:
            self._zeros[shape] = torch.zeros(shape)
        return self._zeros[shape]


def falcon_overhead(decisions: int, buffer_size: int) -> dict[str, float]:
    """Falcon's own ms per decision, with a full buffer of ``buffer_size`` scored latents every decision."""
    policy = FreeNetPolicy()
    # epsilon huge: every scored latent is a candidate, so scoring, selection and storing all run;
    # k_min 0: the whole buffer is scored (|B| latents in the one batched call); kappa huge: the start
    # is uniform over the buffer, so restarted chains (and the latents stored) vary in length
    cfg = FalconConfig(epsilon=1e9, delta=0.0, k_min=0, buffer_size=buffer_size, kappa=1e9)
    agent = FalconActionChunkWrapper(policy, "ddpm", 100, falcon=cfg, seed=0)
    obs = np.zeros(policy.obs_dim, dtype=np.float32)
    for _ in range(20 * policy.action_steps):  # warm up, fill the buffer
        agent.act(obs)
    agent.clear_decision_stats()
    for _ in range(decisions * policy.action_steps):
        agent.act(obs)
    st = agent.decision_stats
    assert all(d["score_batch"] == buffer_size for d in st), "buffer was not full"
    falcon = [d["falcon_ms"] for d in st]
    return {
        "falcon_ms_median": statistics.median(falcon),
        "falcon_ms_p95": float(np.percentile(falcon, 95)),
        "score_batch": st[-1]["score_batch"],
        "decision_ms_median": statistics.median(d["latency_ms"] for d in st),
        "steps_median": statistics.median(d["nfe_denoise"] for d in st),
    }


def insert_cost(chain: int, buffer_size: int, repeats: int = 500) -> float:
    """Median microseconds to store a chain of ``chain`` latents into a full buffer."""
    buf = LatentBuffer(buffer_size, 16, 7)
    grid = torch.arange(1, chain + 1)
    lat, tail = torch.randn(chain, 16, 7), torch.randn(chain, 7)
    times = []
    for step in range(repeats):
        t0 = time.perf_counter()
        buf.insert(lat, grid, grid, tail, step)
        times.append((time.perf_counter() - t0) * 1e6)
    return statistics.median(times)


def plain_step_cost(name: str, steps: int, decisions: int) -> float:
    """Microseconds per solver step of a whole plain decision with the free network (loop + solver)."""
    policy = FreeNetPolicy()
    agent = FalconActionChunkWrapper(policy, name, steps, seed=0)
    obs = np.zeros(policy.obs_dim, dtype=np.float32)
    for _ in range((decisions + 3) * policy.action_steps):
        agent.act(obs)
    return statistics.median(d["latency_ms"] for d in agent.decision_stats[3:]) / agent.solver.num_steps * 1e3


def solver_step_cost(name: str, steps: int, batch: int, repeats: int) -> dict[str, float]:
    """Median microseconds of one solver update (no network) on a [batch, 16, 7] latent."""
    solver = make_solver(name, make_alphas_cumprod(100), steps, clip_sample=True)
    x, eps, noise = torch.randn(batch, 16, 7), torch.randn(batch, 16, 7), torch.randn(batch, 16, 7)
    times = []
    with torch.inference_mode():
        for _ in range(repeats):
            state: SolverState = solver.init_state(batch, (16, 7))
            t0 = time.perf_counter()
            for i in range(solver.num_steps, 0, -1):
                grid = torch.full((batch,), i)
                solver.step(x, eps, grid, state, None, noise if solver.stochastic else None)
            times.append((time.perf_counter() - t0) / solver.num_steps * 1e6)
    return {"us_per_step_median": statistics.median(times)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--decisions", type=int, default=300)
    parser.add_argument("--buffer-size", type=int, default=50)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; |B|={args.buffer_size}, T_p=16, D_a=7")
    r = falcon_overhead(args.decisions, args.buffer_size)
    print(
        f"(i) Falcon's own cost per decision (scoring batch {r['score_batch']}): "
        f"median {r['falcon_ms_median']:.3f} ms, "
        f"p95 {r['falcon_ms_p95']:.3f} ms  [whole decision incl. {r['steps_median']:.0f} free-net solver steps: "
        f"{r['decision_ms_median']:.3f} ms]"
    )
    for chain in (10, 30, 100):
        print(
            f"    storing a chain of {chain:>3} latents into the full buffer: "
            f"{insert_cost(chain, args.buffer_size):.1f} us"
        )
    for name, steps in (("ddpm", 100), ("ddim", 16), ("dpmsolver++", 16)):
        s = solver_step_cost(name, steps, batch=1, repeats=200)
        loop = plain_step_cost(name, steps, decisions=30)
        print(
            f"(ii) {name:<12} solver arithmetic per step (batch 1): {s['us_per_step_median']:.1f} us; "
            f"whole plain decision per step (loop + checks + solver, free net): {loop:.1f} us"
        )


if __name__ == "__main__":
    main()
