"""Diffusion solvers that restart from any grid index, vectorized over members at different indices.

``registry`` is the one place that names them (``make_solver``, ``solver_info``, ``SOLVER_CHOICES``).
"""

from __future__ import annotations

from .base import Solver, SolverState
from .ddim import DDIMSolver
from .ddpm import DDPMSolver
from .dpm_solver import DPMSolverPP
from .registry import SOLVER_CHOICES, SOLVER_REGISTRY, SolverInfo, make_solver, scheduler_options, solver_info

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
