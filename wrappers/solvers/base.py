"""What every solver shares: a descending grid of timesteps, addressed by grid index.

Grid index ``i`` counts the steps still to run: a latent at grid index ``M`` is pure noise, one at
grid index ``i`` sits at timestep ``timesteps[M - i]`` and needs ``i`` more network calls, grid index
0 is clean. Restarting at grid index ``i`` means running only those ``i`` steps. Every method is
vectorized over a batch whose members may sit at different grid indices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class SolverState:
    """Per-member memory a multistep solver carries between steps of one chain (empty for 1-step solvers)."""

    prev_x0: torch.Tensor | None = None
    has_prev: torch.Tensor | None = None


class Solver:
    """Base class: holds the timestep grid and the training schedule; subclasses implement ``step``.

    Example::

        >>> from wrappers.schedule import make_alphas_cumprod
        >>> from wrappers.solvers import make_solver
        >>> s = make_solver("ddim", make_alphas_cumprod(100), num_inference_steps=16)
        >>> int(s.timestep_at(torch.tensor([16]))[0]), s.num_steps
        (90, 16)
    """

    name = "base"
    stochastic = False

    def __init__(
        self,
        alphas_cumprod: torch.Tensor,
        timesteps: np.ndarray,
        clip_sample: bool = False,
        clip_sample_range: float = 1.0,
    ) -> None:
        self.alphas_cumprod = alphas_cumprod.detach().to(torch.float32).cpu()
        self.num_train_timesteps = len(self.alphas_cumprod)
        if np.any(np.diff(timesteps) >= 0) or timesteps[0] >= self.num_train_timesteps or timesteps[-1] < 0:
            raise ValueError(f"timesteps must descend within [0, {self.num_train_timesteps}), got {timesteps}")
        self.timesteps = torch.from_numpy(np.asarray(timesteps, dtype=np.int64))
        self.num_steps = len(self.timesteps)
        self.clip_sample = clip_sample
        self.clip_sample_range = clip_sample_range
        # grid index i -> timestep / alpha_bar of a latent there (index 0, clean, maps to -1 / 1.0)
        self.grid_timesteps = torch.cat([torch.tensor([-1]), self.timesteps.flip(0)])
        self.grid_alphas_cumprod = torch.cat([torch.ones(1), self.alphas_cumprod[self.timesteps.flip(0)]])

    def timestep_at(self, grid_index: torch.Tensor) -> torch.Tensor:
        """Train timestep [B] of latents at ``grid_index`` [B] (-1 for clean latents)."""
        return self.grid_timesteps[grid_index]

    def init_state(self, batch: int, shape: tuple[int, ...]) -> SolverState:
        """Fresh per-chain state for ``batch`` members (multistep solvers override)."""
        return SolverState()

    def noise_rows(self, grid_index: torch.Tensor) -> torch.Tensor | None:
        """Bool mask [B] of members that need fresh Gaussian noise for this step, or None if none ever do."""
        return None

    def step(
        self,
        sample: torch.Tensor,
        eps: torch.Tensor,
        grid_index: torch.Tensor,
        state: SolverState,
        rows: torch.Tensor | None = None,
        noise: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One step from ``grid_index`` to ``grid_index - 1``; returns (next sample, predicted x0).

        ``rows`` selects the members of ``state`` that ``sample`` holds (None: all of them).
        """
        raise NotImplementedError

    def _clip(self, x0: torch.Tensor) -> torch.Tensor:
        if self.clip_sample:
            return x0.clamp(-self.clip_sample_range, self.clip_sample_range)
        return x0

    def _coef(self, table: torch.Tensor, grid_index: torch.Tensor) -> torch.Tensor:
        """Gather per-member coefficients [B, C, 1, 1] from a per-step table [M, C]."""
        return table[self.num_steps - grid_index][:, :, None, None]

    def __repr__(self) -> str:
        return f"{type(self).__name__}(steps={self.num_steps}, timesteps={self.timesteps.tolist()})"
