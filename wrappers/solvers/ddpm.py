"""DDPM ancestral sampling (``fixed_small`` variance), equal to diffusers' ``DDPMScheduler.step``."""

from __future__ import annotations

import torch

from ..schedule import ddpm_ddim_timesteps
from .base import Solver, SolverState


class DDPMSolver(Solver):
    """Stochastic DDPM over any inference grid; the previous timestep is the next grid point.

    Example::

        >>> from wrappers.schedule import make_alphas_cumprod
        >>> DDPMSolver(make_alphas_cumprod(100), 100).num_steps
        100
    """

    name = "ddpm"
    stochastic = True

    def __init__(
        self,
        alphas_cumprod: torch.Tensor,
        num_inference_steps: int | None = None,
        timestep_spacing: str = "leading",
        steps_offset: int = 0,
        clip_sample: bool = True,
        clip_sample_range: float = 1.0,
    ) -> None:
        k = len(alphas_cumprod)
        ts = ddpm_ddim_timesteps(k, num_inference_steps or k, timestep_spacing, steps_offset)
        super().__init__(alphas_cumprod, ts, clip_sample, clip_sample_range)
        ac, one = self.alphas_cumprod, torch.tensor(1.0)
        rows = []
        for j, t in enumerate(self.timesteps.tolist()):
            a_t = ac[t]
            a_prev = ac[self.timesteps[j + 1]] if j + 1 < self.num_steps else one
            beta_t, beta_prev = 1 - a_t, 1 - a_prev
            cur_alpha = a_t / a_prev
            cur_beta = 1 - cur_alpha
            var = torch.clamp((1 - a_prev) / (1 - a_t) * cur_beta, min=1e-20)
            std = var**0.5 if t > 0 else torch.tensor(0.0)
            rows.append(
                [beta_t**0.5, a_t**0.5, a_prev**0.5 * cur_beta / beta_t, cur_alpha**0.5 * beta_prev / beta_t, std]
            )
        self._table = torch.tensor(rows, dtype=torch.float32)
        self._needs_noise = self.grid_timesteps > 0

    def noise_rows(self, grid_index: torch.Tensor) -> torch.Tensor:
        return self._needs_noise[grid_index]

    def step(self, sample, eps, grid_index, state: SolverState, rows=None, noise=None):
        c = self._coef(self._table, grid_index)
        x0 = self._clip((sample - c[:, 0] * eps) / c[:, 1])
        prev = c[:, 2] * x0 + c[:, 3] * sample
        if noise is not None:
            prev = prev + c[:, 4] * noise
        return prev, x0
