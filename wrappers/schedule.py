"""Training noise schedules and inference timestep grids, following diffusers' conventions exactly.

Kept free of diffusers itself so the core depends on torch and numpy only; the tests check every
option against diffusers' schedulers.
"""

from __future__ import annotations

import math

import numpy as np
import torch

SPACINGS = ("leading", "trailing", "linspace")


def make_alphas_cumprod(
    num_train_timesteps: int = 100,
    beta_schedule: str = "squaredcos_cap_v2",
    beta_start: float = 0.0001,
    beta_end: float = 0.02,
) -> torch.Tensor:
    """Cumulative products of alphas [K] for a diffusers ``beta_schedule`` (float32, as diffusers builds them).

    Example::

        >>> make_alphas_cumprod(100, "squaredcos_cap_v2").shape
        torch.Size([100])
    """
    k = num_train_timesteps
    if beta_schedule == "linear":
        betas = torch.linspace(beta_start, beta_end, k, dtype=torch.float32)
    elif beta_schedule == "scaled_linear":
        betas = torch.linspace(beta_start**0.5, beta_end**0.5, k, dtype=torch.float32) ** 2
    elif beta_schedule == "squaredcos_cap_v2":

        def alpha_bar(t: float) -> float:
            return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

        betas = torch.tensor(
            [min(1 - alpha_bar((i + 1) / k) / alpha_bar(i / k), 0.999) for i in range(k)], dtype=torch.float32
        )
    else:
        raise ValueError(f"unknown beta_schedule {beta_schedule!r}; use linear, scaled_linear or squaredcos_cap_v2")
    return torch.cumprod(1.0 - betas, dim=0)


def _check(num_train_timesteps: int, num_inference_steps: int, spacing: str) -> None:
    if spacing not in SPACINGS:
        raise ValueError(f"timestep_spacing must be one of {SPACINGS}, got {spacing!r}")
    if not 1 <= num_inference_steps <= num_train_timesteps:
        raise ValueError(f"num_inference_steps must be in [1, {num_train_timesteps}], got {num_inference_steps}")


def ddpm_ddim_timesteps(
    num_train_timesteps: int, num_inference_steps: int, spacing: str = "leading", steps_offset: int = 0
) -> np.ndarray:
    """Descending inference timesteps of diffusers' DDPMScheduler / DDIMScheduler ``set_timesteps``."""
    _check(num_train_timesteps, num_inference_steps, spacing)
    k, m = num_train_timesteps, num_inference_steps
    if spacing == "linspace":
        return np.linspace(0, k - 1, m).round()[::-1].copy().astype(np.int64)
    if spacing == "leading":
        return (np.arange(0, m) * (k // m)).round()[::-1].copy().astype(np.int64) + steps_offset
    return np.round(np.arange(k, 0, -k / m)).astype(np.int64) - 1


def dpm_timesteps(
    num_train_timesteps: int, num_inference_steps: int, spacing: str = "linspace", steps_offset: int = 0
) -> np.ndarray:
    """Descending inference timesteps of diffusers' DPMSolverMultistepScheduler ``set_timesteps``."""
    _check(num_train_timesteps, num_inference_steps, spacing)
    k, m = num_train_timesteps, num_inference_steps
    if spacing == "linspace":
        return np.linspace(0, k - 1, m + 1).round()[::-1][:-1].copy().astype(np.int64)
    if spacing == "leading":
        return (np.arange(0, m + 1) * (k // (m + 1))).round()[::-1][:-1].copy().astype(np.int64) + steps_offset
    return np.arange(k, 0, -k / m).round().copy().astype(np.int64) - 1
