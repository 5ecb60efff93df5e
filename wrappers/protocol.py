"""The small protocol a chunked diffusion policy follows so Falcon can drive it.

Falcon never looks inside a policy: it needs the horizons, the training noise schedule, the
normalizers and a noise predictor. Any object with these attributes works (structural typing).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import torch


@runtime_checkable
class ChunkedDiffusionPolicy(Protocol):
    """What Falcon needs from a chunked (action-sequence) diffusion policy.

    Required attributes: ``obs_steps`` (T_o), ``horizon`` (T_p), ``action_steps`` (T_a), ``obs_dim``,
    ``action_dim``, ``alphas_cumprod`` (tensor [K] of the training schedule), ``clip_sample`` (bool).
    Optional: ``action_start`` (default ``obs_steps - 1``, Diffusion Policy's convention), ``latent_dim``
    (default ``action_dim``; actions are ``latent[..., :action_dim]``), ``scheduler_config`` (a dict of
    diffusers-style options such as ``timestep_spacing``, ``steps_offset``, ``set_alpha_to_one``).

    Methods work on torch tensors in the policy's normalized space:
    ``normalize_obs(obs [..., D_o])``, ``unnormalize_action(a [..., D_a])`` and
    ``predict_noise(obs [B, T_o, D_o], latents [B, T_p, latent_dim], timesteps [B] long) -> [B, T_p, latent_dim]``.

    Example: wrapping your own torch noise-prediction network in about twenty lines::

        import torch
        from wrappers import FalconActionChunkWrapper, FalconConfig, make_alphas_cumprod

        class MyPolicy:
            obs_steps, horizon, action_steps = 2, 16, 8
            obs_dim, action_dim = 20, 2
            clip_sample = True

            def __init__(self, net, obs_min, obs_max, act_min, act_max):
                self.net = net.eval()  # net(latents, timesteps, global_cond) -> noise
                self.alphas_cumprod = make_alphas_cumprod(100, "squaredcos_cap_v2")
                self.o_lo, self.o_hi, self.a_lo, self.a_hi = obs_min, obs_max, act_min, act_max

            def normalize_obs(self, obs):
                return 2 * (obs - self.o_lo) / (self.o_hi - self.o_lo) - 1

            def unnormalize_action(self, a):
                return (a + 1) / 2 * (self.a_hi - self.a_lo) + self.a_lo

            def predict_noise(self, obs, latents, timesteps):
                return self.net(latents, timesteps, global_cond=obs.flatten(1))

        agent = FalconActionChunkWrapper(MyPolicy(...), solver="ddpm", falcon=FalconConfig(), seed=0)
    """

    obs_steps: int
    horizon: int
    action_steps: int
    obs_dim: int
    action_dim: int
    alphas_cumprod: torch.Tensor
    clip_sample: bool

    def normalize_obs(self, obs: torch.Tensor) -> torch.Tensor: ...

    def unnormalize_action(self, action: torch.Tensor) -> torch.Tensor: ...

    def predict_noise(self, obs: torch.Tensor, latents: torch.Tensor, timesteps: torch.Tensor) -> torch.Tensor: ...


class FalconInputError(ValueError):
    """Bad input to Falcon (shape, dtype, non-finite values): the message names expected vs got."""


@dataclass(frozen=True)
class PolicySpec:
    """The protocol's numbers read once from a policy, with defaults filled in and checked."""

    obs_steps: int
    horizon: int
    action_steps: int
    action_start: int
    obs_dim: int
    action_dim: int
    latent_dim: int
    clip_sample: bool
    scheduler_config: dict[str, Any]

    @classmethod
    def of(cls, policy: Any, action_steps: int | None = None) -> PolicySpec:
        """Read and validate the protocol attributes of ``policy``; raise one clear error if any is wrong.

        ``action_steps`` overrides the policy's T_a (a deployment choice: the network is the same).
        """
        required = ["obs_steps", "horizon", "action_steps", "obs_dim", "action_dim", "alphas_cumprod"]
        required += ["normalize_obs", "unnormalize_action", "predict_noise"]
        missing = [name for name in required if not hasattr(policy, name)]
        if missing:
            raise FalconInputError(f"policy {type(policy).__name__} lacks protocol attribute(s): {missing}")
        obs_steps, horizon = int(policy.obs_steps), int(policy.horizon)
        action_steps = int(policy.action_steps if action_steps is None else action_steps)
        action_start = int(getattr(policy, "action_start", obs_steps - 1))
        action_dim = int(policy.action_dim)
        latent_dim = int(getattr(policy, "latent_dim", action_dim))
        if min(obs_steps, horizon, action_steps, action_dim, int(policy.obs_dim)) < 1:
            raise FalconInputError("obs_steps, horizon, action_steps, obs_dim and action_dim must all be >= 1")
        if not 0 <= action_start <= horizon - action_steps:
            raise FalconInputError(
                f"executed slice [{action_start}:{action_start + action_steps}] must lie in the horizon [0:{horizon}]"
            )
        if latent_dim < action_dim:
            raise FalconInputError(f"latent_dim ({latent_dim}) must be >= action_dim ({action_dim})")
        ac = policy.alphas_cumprod
        if not isinstance(ac, torch.Tensor) or ac.ndim != 1 or len(ac) < 2:
            raise FalconInputError(f"alphas_cumprod must be a 1-D tensor [K], got {type(ac).__name__}")
        if not torch.isfinite(ac).all() or ac.min() <= 0 or ac.max() > 1:
            raise FalconInputError(
                f"alphas_cumprod must lie in (0, 1], got values from {ac.min().item():.3g} to {ac.max().item():.3g}"
            )
        if (ac[1:] > ac[:-1]).any():
            i = int(torch.nonzero(ac[1:] > ac[:-1])[0])
            raise FalconInputError(
                f"alphas_cumprod must not increase with the timestep (cumulative products): "
                f"{ac[i].item():.6g} at t={i} < {ac[i + 1].item():.6g} at t={i + 1}"
            )
        return cls(
            obs_steps=obs_steps,
            horizon=horizon,
            action_steps=action_steps,
            action_start=action_start,
            obs_dim=int(policy.obs_dim),
            action_dim=action_dim,
            latent_dim=latent_dim,
            clip_sample=bool(getattr(policy, "clip_sample", False)),
            scheduler_config=dict(getattr(policy, "scheduler_config", None) or {}),
        )
