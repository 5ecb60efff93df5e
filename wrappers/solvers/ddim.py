"""DDIM (eta = 0 deterministic by default), equal to diffusers' ``DDIMScheduler.step``."""

from __future__ import annotations

import torch

from ..schedule import ddpm_ddim_timesteps
from .base import Solver, SolverState


class DDIMSolver(Solver):
    """DDIM over any grid; as in diffusers the previous timestep is ``t - K // M`` and the final
    alpha is 1 (``set_alpha_to_one``) or ``alphas_cumprod[0]``.

    Example::

        >>> from wrappers.schedule import make_alphas_cumprod
        >>> DDIMSolver(make_alphas_cumprod(100), 16).timesteps[:3].tolist()
        [90, 84, 78]
    """

    name = "ddim"

    def __init__(
        self,
        alphas_cumprod: torch.Tensor,
        num_inference_steps: int = 16,
        eta: float = 0.0,
        timestep_spacing: str = "leading",
        steps_offset: int = 0,
        set_alpha_to_one: bool = True,
        clip_sample: bool = True,
        clip_sample_range: float = 1.0,
    ) -> None:
        k = len(alphas_cumprod)
        ts = ddpm_ddim_timesteps(k, num_inference_steps, timestep_spacing, steps_offset)
        super().__init__(alphas_cumprod, ts, clip_sample, clip_sample_range)
        self.eta = float(eta)
        self.stochastic = self.eta > 0
        ac = self.alphas_cumprod
        final = torch.tensor(1.0) if set_alpha_to_one else ac[0]
        rows = []
        for t in self.timesteps.tolist():
            prev_t = t - k // self.num_steps
            a_t = ac[t]
            a_prev = ac[prev_t] if prev_t >= 0 else final
            var = (1 - a_prev) / (1 - a_t) * (1 - a_t / a_prev)
            std = self.eta * var**0.5
            rows.append([(1 - a_t) ** 0.5, a_t**0.5, a_prev**0.5, (1 - a_prev - std**2) ** 0.5, std])
        self._table = torch.tensor(rows, dtype=torch.float32)

    def noise_rows(self, grid_index: torch.Tensor) -> torch.Tensor | None:
        return torch.ones_like(grid_index, dtype=torch.bool) if self.stochastic else None

    def step(self, sample, eps, grid_index, state: SolverState, rows=None, noise=None):
        c = self._coef(self._table, grid_index)
        x0 = self._clip((sample - c[:, 0] * eps) / c[:, 1])
        prev = c[:, 2] * x0 + c[:, 3] * eps
        if noise is not None:
            prev = prev + c[:, 4] * noise
        return prev, x0
