"""Running a solver chain for a batch whose members start at different grid indices."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from .protocol import FalconInputError, PolicySpec
from .solvers import Solver, make_solver, scheduler_options

NoiseFn = Callable[[torch.Tensor], torch.Tensor]


def predict_noise_checked(
    policy: Any, obs: torch.Tensor, latents: torch.Tensor, timesteps: torch.Tensor
) -> torch.Tensor:
    """Call ``policy.predict_noise`` and refuse a wrong shape or non-finite output with a clear error."""
    eps = policy.predict_noise(obs, latents, timesteps)
    if not isinstance(eps, torch.Tensor) or eps.shape != latents.shape:
        got = tuple(eps.shape) if isinstance(eps, torch.Tensor) else type(eps).__name__
        raise FalconInputError(f"predict_noise must return noise of shape {tuple(latents.shape)}, got {got}")
    if not bool(torch.isfinite(eps).all()):
        raise FloatingPointError(
            f"predict_noise returned non-finite values (NaN/inf) at timesteps {sorted(set(timesteps.tolist()))}"
        )
    return eps


def denoise(
    policy: Any,
    solver: Solver,
    obs: torch.Tensor,
    latents: torch.Tensor,
    grid_index: torch.Tensor,
    noise_fn: NoiseFn | None = None,
    record: torch.Tensor | None = None,
    record_tail: torch.Tensor | None = None,
) -> torch.Tensor:
    """Denoise ``latents`` [B, T_p, L] from per-member ``grid_index`` [B] to clean, conditioned on ``obs``.

    Each step calls the network once on the members that still have steps left. ``noise_fn(rows)``
    returns Gaussian noise [len(rows), T_p, L] for stochastic solvers (so each member can draw from its
    own generator). If ``record`` [B, M, T_p, L] is given, the latent each member visits at grid index
    ``i >= 1`` is written to ``record[b, i - 1]`` and the last position of the x0 prediction made
    there to ``record_tail[b, i - 1]``.
    """
    x = latents.clone()
    idx = grid_index.clone()
    batch = x.shape[0]
    state = solver.init_state(batch, tuple(x.shape[1:]))
    all_rows = torch.arange(batch)
    for _ in range(int(idx.max()) if batch else 0):
        active = idx > 0
        if bool(active.all()):
            rows, xa, ia, oa = None, x, idx, obs
        else:
            rows = all_rows[active]
            xa, ia, oa = x[rows], idx[rows], obs[rows]
        eps = predict_noise_checked(policy, oa, xa, solver.timestep_at(ia))
        noise = None
        need = solver.noise_rows(ia)
        if need is not None and noise_fn is not None and bool(need.any()):
            member = all_rows if rows is None else rows
            noise = torch.zeros_like(xa)
            if bool(need.all()):
                noise = noise_fn(member)
            else:
                noise[need] = noise_fn(member[need])
        nxt, x0 = solver.step(xa, eps, ia, state, rows, noise)
        if record is not None:
            r = all_rows if rows is None else rows
            record[r, ia - 1] = xa
            record_tail[r, ia - 1] = x0[:, -1]
        if rows is None:
            x = nxt
        else:
            x[rows] = nxt
        idx = idx - active.long()
    return x


def sample_chunk(
    policy: Any,
    obs: torch.Tensor,
    solver: str | Solver = "ddpm",
    num_inference_steps: int | None = None,
    init_latents: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Sample clean latents [B, T_p, latent_dim] from normalized ``obs`` [B, T_o, D_o] without Falcon.

    A plain solver run from Gaussian noise (or ``init_latents``) over the full grid, in the policy's
    normalized space. Stochastic solvers draw per-step noise from ``generator`` with one
    ``torch.randn`` of the batch's shape per step, as diffusers' schedulers do.

    Example (the bundled PushT policy, from this project's ``checkpoints`` package)::

        >>> from checkpoints import bundled, load_policy
        >>> policy = load_policy(bundled("pusht"))
        >>> obs_history = torch.zeros(policy.obs_steps, policy.obs_dim)  # the last T_o raw observations
        >>> latents = sample_chunk(policy, policy.normalize_obs(obs_history)[None], solver="ddim",
        ...                        num_inference_steps=4, generator=torch.Generator().manual_seed(0))
        >>> actions = policy.unnormalize_action(latents[..., : policy.action_dim])
        >>> tuple(latents.shape), tuple(actions.shape)  # [B, T_p, latent_dim], [B, T_p, D_a]
        ((1, 16, 2), (1, 16, 2))
    """
    spec = PolicySpec.of(policy)
    if obs.ndim != 3 or obs.shape[1:] != (spec.obs_steps, spec.obs_dim):
        raise FalconInputError(
            f"obs must have shape [B, {spec.obs_steps}, {spec.obs_dim}] (normalized), got {tuple(obs.shape)}"
        )
    if isinstance(solver, str):
        options = {"clip_sample": spec.clip_sample, **scheduler_options(solver, spec.scheduler_config)}
        solver = make_solver(solver, policy.alphas_cumprod, num_inference_steps, **options)
    shape = (obs.shape[0], spec.horizon, spec.latent_dim)
    if init_latents is None:
        init_latents = torch.randn(shape, generator=generator)
    elif tuple(init_latents.shape) != shape:
        raise FalconInputError(f"init_latents must have shape {shape}, got {tuple(init_latents.shape)}")
    with torch.inference_mode():
        grid = torch.full((shape[0],), solver.num_steps, dtype=torch.long)
        return denoise(
            policy,
            solver,
            obs,
            init_latents,
            grid,
            lambda rows: torch.randn((len(rows), *shape[1:]), generator=generator),
        )
