"""Policies with closed-form optimal noise predictors, to test Falcon against exact answers.

The clean chunk is Gaussian (or a two-mode Gaussian mixture) around a mean that moves with the
observation: obs = [p, v] and the chunk position q has mean ``p + v * (q - s)`` in every action dim,
with covariance ``sd_offset^2`` shared along the chunk (a random offset per dim) plus ``sd_iid^2`` per
element. For such a prior the MMSE noise predictor is exact: E[eps | x_k] = sqrt(1 - abar) C^-1 (x -
sqrt(abar) E[mu | x_k]) with C = abar Sigma + (1 - abar) I.
"""

from __future__ import annotations

import torch

from wrappers import make_alphas_cumprod


class GaussianChunkPolicy:
    """Chunk ~ sum_j w_j N(mu(obs) + c_j, Sigma); one component (c = 0) is the linear-Gaussian case."""

    obs_steps, horizon, action_steps = 2, 16, 8
    obs_dim = 2
    clip_sample = False

    def __init__(
        self,
        action_dim: int = 2,
        sd_offset: float = 0.25,
        sd_iid: float = 0.02,
        mode_offsets: tuple[float, ...] = (0.0,),
        num_train_timesteps: int = 100,
    ) -> None:
        self.action_dim = action_dim
        self.alphas_cumprod = make_alphas_cumprod(num_train_timesteps, "squaredcos_cap_v2").to(torch.float64)
        t, d = self.horizon, action_dim
        n = t * d
        # flattened [T_p, D] in row-major order: element (q, i) -> q * d + i
        same_dim = torch.tensor([[float(a % d == b % d) for b in range(n)] for a in range(n)], dtype=torch.float64)
        self.sigma = sd_offset**2 * same_dim + sd_iid**2 * torch.eye(n, dtype=torch.float64)
        self.offsets = torch.tensor(mode_offsets, dtype=torch.float64)
        ab = self.alphas_cumprod[:, None, None]
        self.c_inv = torch.linalg.inv(ab * self.sigma + (1 - ab) * torch.eye(n, dtype=torch.float64))
        self.predict_calls = 0
        self.predict_rows = 0

    def normalize_obs(self, obs: torch.Tensor) -> torch.Tensor:
        return obs

    def unnormalize_action(self, a: torch.Tensor) -> torch.Tensor:
        return a

    def mean(self, obs: torch.Tensor) -> torch.Tensor:
        """Mean chunk [B, T_p, D] of the central component, from the latest obs."""
        p, v = obs[:, -1, 0:1], obs[:, -1, 1:2]
        q = torch.arange(self.horizon, dtype=obs.dtype) - (self.obs_steps - 1)
        return (p + v * q[None, :]).unsqueeze(-1).expand(-1, -1, self.action_dim)

    def _parts(self, obs, latents, timesteps):
        b = latents.shape[0]
        x = latents.to(torch.float64).reshape(b, -1)
        ab = self.alphas_cumprod[timesteps][:, None]
        mu = self.mean(obs.to(torch.float64)).reshape(b, -1)
        mus = mu[:, None, :] + self.offsets[None, :, None]  # [B, J, n]
        c_inv = self.c_inv[timesteps]
        diff = x[:, None, :] - ab.sqrt()[:, :, None] * mus  # [B, J, n]
        maha = torch.einsum("bjn,bnm,bjm->bj", diff, c_inv, diff)
        resp = torch.softmax(-0.5 * maha, dim=1)  # equal weights
        return x, ab, mus, c_inv, resp

    def predict_noise(self, obs: torch.Tensor, latents: torch.Tensor, timesteps: torch.Tensor) -> torch.Tensor:
        self.predict_calls += 1
        self.predict_rows += latents.shape[0]
        x, ab, mus, c_inv, resp = self._parts(obs, latents, timesteps)
        mean_mu = (resp[:, :, None] * mus).sum(1)
        eps = (1 - ab).sqrt() * torch.einsum("bnm,bm->bn", c_inv, x - ab.sqrt() * mean_mu)
        return eps.reshape(latents.shape).to(latents.dtype)

    def posterior_mean(self, obs: torch.Tensor, latents: torch.Tensor, timesteps: torch.Tensor) -> torch.Tensor:
        """E[x0 | x_k] by Bayes' rule per component (a different route from Tweedie's formula)."""
        x, ab, mus, _, resp = self._parts(obs, latents, timesteps)
        n = x.shape[1]
        out = torch.zeros_like(x)
        for j in range(mus.shape[1]):
            for b in range(x.shape[0]):
                # joint Gaussian of (x0, x_k): condition x0 on x_k
                a = ab[b, 0]
                cov_xx = a * self.sigma + (1 - a) * torch.eye(n, dtype=torch.float64)
                gain = torch.linalg.solve(cov_xx, a.sqrt() * self.sigma).T
                out[b] += resp[b, j] * (mus[b, j] + gain @ (x[b] - a.sqrt() * mus[b, j]))
        return out.reshape(latents.shape)


def smooth_stream(steps: int, p0: float = -0.2, v: float = 0.0005) -> list[list[float]]:
    """A smoothly moving observation stream [p_t, v] for ``steps`` env steps."""
    return [[p0 + v * t, v] for t in range(steps)]
