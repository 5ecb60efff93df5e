"""Diffusion solvers that restart from any grid index, vectorized over members at different indices.

``registry`` is the one place that names them (``make_solver``, ``solver_info``, ``SOLVER_CHOICES``).
"""

from __future__ import annotations

from .._lazy import lazy_attributes
from .registry import SOLVER_CHOICES, SOLVER_REGISTRY, SolverInfo, make_solver, scheduler_options, solver_info

_LAZY = {  # imported on first use, so the names above are read without importing torch
    "Solver": "base",
    "SolverState": "base",
    "DDIMSolver": "ddim",
    "DDPMSolver": "ddpm",
    "DPMSolverPP": "dpm_solver",
}


__all__ = [
    "DDIMSolver",
    "DDPMSolver",
    "DPMSolverPP",
    "SOLVER_CHOICES",
    "SOLVER_REGISTRY",
    "Solver",
    "SolverInfo",
    "SolverState",
    "make_solver",
    "scheduler_options",
    "solver_info",
]

__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, __all__)
