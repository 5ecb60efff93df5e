"""Diffusion solvers that restart from any grid index, vectorized over members at different indices."""

from __future__ import annotations

from typing import Any

import torch

from .base import Solver, SolverState
from .ddim import DDIMSolver
from .ddpm import DDPMSolver
from .dpm_solver import DPMSolverPP

SOLVERS: dict[str, type[Solver]] = {
    "ddpm": DDPMSolver,
    "ddim": DDIMSolver,
    "dpmsolver++": DPMSolverPP,
    "dpm": DPMSolverPP,
    "dpm-solver++": DPMSolverPP,
}
DEFAULT_STEPS = {"ddpm": None, "ddim": 16, "dpmsolver++": 16}
_COMMON = {"timestep_spacing", "steps_offset", "clip_sample", "clip_sample_range"}
_OPTIONS = {
    DDPMSolver: _COMMON,
    DDIMSolver: _COMMON | {"eta", "set_alpha_to_one"},
    DPMSolverPP: _COMMON | {"final_sigmas_type", "lower_order_final", "euler_at_final"},
}


def make_solver(
    name: str, alphas_cumprod: torch.Tensor, num_inference_steps: int | None = None, **options: Any
) -> Solver:
    """Build a solver by name (``ddpm``, ``ddim``, ``dpmsolver++``) over a training schedule.

    ``num_inference_steps=None`` means all K train steps for DDPM and 16 for DDIM / DPM-Solver++.
    Options that the solver does not know (e.g. a DDIM-only key in a checkpoint's scheduler config)
    are ignored, so one scheduler config can serve every solver.

    Example::

        >>> from wrappers.schedule import make_alphas_cumprod
        >>> make_solver("dpmsolver++", make_alphas_cumprod(100), 16).num_steps
        16
    """
    key = name.lower()
    if key not in SOLVERS:
        raise ValueError(f"unknown solver {name!r}; choose one of ddpm, ddim, dpmsolver++")
    cls = SOLVERS[key]
    steps = num_inference_steps or DEFAULT_STEPS[cls.name] or len(alphas_cumprod)
    kwargs = {k: v for k, v in options.items() if k in _OPTIONS[cls]}
    return cls(alphas_cumprod, steps, **kwargs)


__all__ = ["Solver", "SolverState", "DDPMSolver", "DDIMSolver", "DPMSolverPP", "SOLVERS", "make_solver"]
