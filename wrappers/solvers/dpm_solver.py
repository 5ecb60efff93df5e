"""DPM-Solver++ 2M (multistep, midpoint), equal to diffusers'
``DPMSolverMultistepScheduler(algorithm_type="dpmsolver++", solver_order=2)``.
"""

from __future__ import annotations

import numpy as np
import torch

from ..schedule import dpm_timesteps
from .base import Solver, SolverState


class DPMSolverPP(Solver):
    """Second-order multistep DPM-Solver++ in data (x0) prediction.

    The first step of every chain, a restart included, is first order (no history yet); so is the
    final step when ``final_sigmas_type="zero"`` (or ``lower_order_final`` with fewer than 15 steps).
    diffusers' scheduler does not clip x0; ``clip_sample`` is off by default for parity.

    Example::

        >>> from wrappers.schedule import make_alphas_cumprod
        >>> DPMSolverPP(make_alphas_cumprod(100), 16).timesteps[:3].tolist()
        [99, 93, 87]
    """

    name = "dpmsolver++"

    def __init__(
        self,
        alphas_cumprod: torch.Tensor,
        num_inference_steps: int = 16,
        timestep_spacing: str = "linspace",
        steps_offset: int = 0,
        final_sigmas_type: str = "zero",
        lower_order_final: bool = True,
        euler_at_final: bool = False,
        clip_sample: bool = False,
        clip_sample_range: float = 1.0,
    ) -> None:
        k = len(alphas_cumprod)
        ts = dpm_timesteps(k, num_inference_steps, timestep_spacing, steps_offset)
        super().__init__(alphas_cumprod, ts, clip_sample, clip_sample_range)
        ac = self.alphas_cumprod.numpy()
        sig = np.array(((1 - ac) / ac) ** 0.5)
        sig = np.interp(ts, np.arange(0, len(sig)), sig)
        last = ((1 - ac[0]) / ac[0]) ** 0.5 if final_sigmas_type == "sigma_min" else 0.0
        sig = torch.from_numpy(np.concatenate([sig, [last]]).astype(np.float32))
        alpha = 1 / ((sig**2 + 1) ** 0.5)
        sigma = sig * alpha
        lam = torch.log(alpha) - torch.log(sigma)
        m = self.num_steps
        rows = []
        for j in range(m):
            h = lam[j + 1] - lam[j]
            h0 = lam[j] - lam[j - 1] if j > 0 else torch.tensor(float("nan"))
            phi = alpha[j + 1] * (torch.exp(-h) - 1.0)
            rows.append([sigma[j], alpha[j], sigma[j + 1] / sigma[j], phi, h0 / h])
        self._table = torch.tensor(rows, dtype=torch.float32)
        low_final = euler_at_final or (lower_order_final and m < 15) or final_sigmas_type == "zero"
        # grid index i -> may this step be second order (needs history too)
        self._second_ok = torch.ones(m + 1, dtype=torch.bool)
        self._second_ok[0] = False
        if low_final:
            self._second_ok[1] = False

    def init_state(self, batch: int, shape: tuple[int, ...]) -> SolverState:
        return SolverState(prev_x0=torch.zeros((batch, *shape)), has_prev=torch.zeros(batch, dtype=torch.bool))

    def step(self, sample, eps, grid_index, state: SolverState, rows=None, noise=None):
        c = self._coef(self._table, grid_index)
        x0 = self._clip((sample - c[:, 0] * eps) / c[:, 1])
        first = c[:, 2] * sample - c[:, 3] * x0
        prev_x0 = state.prev_x0 if rows is None else state.prev_x0[rows]
        has_prev = state.has_prev if rows is None else state.has_prev[rows]
        second_mask = has_prev & self._second_ok[grid_index]
        if bool(second_mask.any()):
            d1 = (x0 - prev_x0) / c[:, 4]
            second = first - 0.5 * c[:, 3] * d1
            out = torch.where(second_mask[:, None, None], second, first)
        else:
            out = first
        if rows is None:
            state.prev_x0 = x0
            state.has_prev = torch.ones_like(has_prev)
        else:
            state.prev_x0[rows] = x0
            state.has_prev[rows] = True
        return out, x0
