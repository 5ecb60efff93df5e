"""Falcon's core: policy protocol, solvers with restarts, latent buffer, and the action-chunk agent.

Depends on torch, numpy and gymnasium only; knows nothing of envs or the CLI.
"""

from .agent import FalconActionChunkWrapper
from .buffer import LatentBuffer
from .decision import DecisionRecord, DecisionTotals
from .falcon import FalconConfig, chunk_distance, select_start, shift_latents, tweedie
from .protocol import ChunkedDiffusionPolicy, FalconInputError, PolicySpec
from .sampling import denoise, sample_chunk
from .schedule import make_alphas_cumprod
from .solvers import DDIMSolver, DDPMSolver, DPMSolverPP, Solver, make_solver
from .warm_start import WarmStartConfig

__all__ = [
    "ChunkedDiffusionPolicy",
    "DDIMSolver",
    "DDPMSolver",
    "DPMSolverPP",
    "DecisionRecord",
    "DecisionTotals",
    "FalconActionChunkWrapper",
    "FalconConfig",
    "FalconInputError",
    "LatentBuffer",
    "PolicySpec",
    "Solver",
    "WarmStartConfig",
    "chunk_distance",
    "denoise",
    "make_alphas_cumprod",
    "make_solver",
    "sample_chunk",
    "select_start",
    "shift_latents",
    "tweedie",
]
