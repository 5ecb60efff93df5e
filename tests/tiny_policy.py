"""A small random torch noise predictor that follows the policy protocol (for solver parity tests)."""

from __future__ import annotations

import math

import torch
from torch import nn

from wrappers import make_alphas_cumprod


class TinyNet(nn.Module):
    def __init__(self, latent_dim: int, horizon: int, cond_dim: int, hidden: int = 64) -> None:
        super().__init__()
        self.inp = nn.Linear(latent_dim * horizon + cond_dim + 16, hidden)
        self.out = nn.Linear(hidden, latent_dim * horizon)
        self.shape = (horizon, latent_dim)

    def forward(self, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        freqs = torch.exp(-math.log(1000) * torch.arange(8) / 8)
        emb = t.float()[:, None] * freqs[None]
        h = torch.cat([x.flatten(1), cond, emb.sin(), emb.cos()], dim=1)
        return self.out(torch.tanh(self.inp(h))).reshape(-1, *self.shape)


class TinyPolicy:
    """Protocol-following policy around TinyNet; obs and actions are already normalized."""

    def __init__(
        self,
        obs_dim: int = 3,
        action_dim: int = 2,
        obs_steps: int = 2,
        horizon: int = 16,
        action_steps: int = 8,
        num_train_timesteps: int = 100,
        beta_schedule: str = "squaredcos_cap_v2",
        clip_sample: bool = True,
        latent_dim: int | None = None,
        seed: int = 0,
    ) -> None:
        torch.manual_seed(seed)
        self.obs_dim, self.action_dim, self.obs_steps = obs_dim, action_dim, obs_steps
        self.horizon, self.action_steps = horizon, action_steps
        self.latent_dim = latent_dim or action_dim
        self.clip_sample = clip_sample
        self.alphas_cumprod = make_alphas_cumprod(num_train_timesteps, beta_schedule)
        self.net = TinyNet(self.latent_dim, horizon, obs_dim * obs_steps).eval()

    def normalize_obs(self, obs: torch.Tensor) -> torch.Tensor:
        return obs / 10.0

    def unnormalize_action(self, a: torch.Tensor) -> torch.Tensor:
        return a * 2.0

    def predict_noise(self, obs: torch.Tensor, latents: torch.Tensor, timesteps: torch.Tensor) -> torch.Tensor:
        return self.net(latents, timesteps, obs.flatten(1))
