"""Diffusion solvers that restart from any grid index, vectorized over members at different indices.

``registry`` is the one place that names them (``make_solver``, ``solver_info``, ``SOLVER_CHOICES``).
"""

from __future__ import annotations

import importlib
from typing import Any

from .registry import SOLVER_CHOICES, SOLVER_REGISTRY, SolverInfo, make_solver, scheduler_options, solver_info

_LAZY = {  # imported on first use, so the names above are read without importing torch
    "Solver": "base",
    "SolverState": "base",
    "DDIMSolver": "ddim",
    "DDPMSolver": "ddpm",
    "DPMSolverPP": "dpm_solver",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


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
